"""The Python API: `explorenav.evaluate(...)`, the benchmark as `explorenav eval` runs it (docs/python.md).

It calls the command's own function (explorenav.tasks.evaluation.run_evaluation), so
the same episodes, seeds, results folders, fingerprints and resumption apply, and
it returns exactly the summary that `eval --json` prints.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from explorenav.agents.spec import outside_spec_with
from explorenav.config import DEFAULT_HOUSE_ROOT
from explorenav.errors import ExploreNavError
from explorenav.tasks.episodes import DEFAULT_EPISODES_FILE


def factory_spec(factory: Callable[..., Any]) -> str:
    """The spec naming a top-level class or function: `package.module:Name`, or `path/file.py:Name` for one
    defined in the script being run, so that spawned workers import the very same factory."""
    module, name = getattr(factory, "__module__", None), getattr(factory, "__qualname__", "")
    if not module or not name.isidentifier():
        raise ExploreNavError(f"{factory!r}: define the agent's class or function at the top level of a module or .py file")
    if module == "__main__":
        path = getattr(sys.modules["__main__"], "__file__", None)
        if path is None:
            raise ExploreNavError(f"{name} is defined in an interactive session: save it in a .py file and pass 'path/file.py:{name}'")
        rel = os.path.relpath(path)
        return f"{path if rel.startswith('..') else rel}:{name}"
    if getattr(importlib.import_module(module), name, None) is not factory:
        raise ExploreNavError(f"{module}.{name} does not import as the object given: define it at the top level of its module")
    return f"{module}:{name}"


def evaluate(
    agent: str | Callable[..., Any],
    task: str = "coverage",
    *,
    episodes: int | None = None,
    steps: int | None = None,
    runs: int | None = None,
    out: str | Path | None = None,
    workers: int = 1,
    agent_args: dict[str, Any] | None = None,
    label: str | None = None,
    noise: Sequence[float] | None = None,
    episodes_file: str | Path = DEFAULT_EPISODES_FILE,
    house_dir: str | Path = Path(DEFAULT_HOUSE_ROOT) / "test",
    houses: int | None = None,
    queries: int | None = None,
    split: str = "test",
    features: str | None = None,
    weights: str | Path | None = None,
    save_frames: bool = False,
    rotate_deg: float | None = None,
) -> dict:
    """`explorenav eval --task TASK --agent AGENT ... --json`, returning the printed summary (a dict).

    agent: any `--agent` spec (a baseline name, `PATH.pt[#argmax]`, `package.module:factory`,
    `path/file.py:factory`, `sb3:PATH.zip[#argmax]`), or the factory itself (a top-level class or function,
    named by `factory_spec`). agent_args and label: `--agent-arg` (as values, not YAML text) and `--label`.
    noise: the noise task's eta values (0.1 = 10%). Every other argument is the option of the same name, with
    the command's defaults (None: the command's own, e.g. steps and runs of the coverage tasks), except workers = 1 (more spawn processes, which re-import a script that has no
    `if __name__ == "__main__":` guard). Bad input raises ExploreNavError with the command's one-line message.
    """
    from explorenav.cli.common import progress_console
    from explorenav.tasks.evaluation import run_evaluation

    spec = agent if isinstance(agent, str) else factory_spec(agent)
    spec = outside_spec_with(spec, agent_args, label)
    noise_text = None if noise is None else ",".join(repr(float(eta)) for eta in noise)
    summary, _, _ = run_evaluation(task, spec, steps, runs, noise_text, episodes, workers, None if out is None else Path(out), Path(episodes_file),
                                   Path(house_dir), houses, queries, split, features, None if weights is None else Path(weights), save_frames,
                                   False, rotate_deg, console=progress_console)  # fmt: skip
    return summary
