"""Evaluation tasks: single rollouts, coverage, noise, affordance, downstream navigation."""


def task_folder(task: str, split: str) -> str:
    """A task's results folder name under the results root: TASK on the test houses, TASK_train on the training houses."""
    return task if split == "test" else f"{task}_train"
