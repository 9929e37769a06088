"""`explorenav eval` as one function: the options checked, then a coverage task (explorenav.tasks.evaluate)
or a downstream one (explorenav.tasks.downstream) run. The command and `explorenav.evaluate` both call
`run_evaluation`, so they run the same episodes and return the same summary."""

from __future__ import annotations

import json
import math
from pathlib import Path

from explorenav.config import DEFAULT_HOUSE_ROOT
from explorenav.constants import DOWNSTREAM_EXPLORE_STEPS, NOISE_SWEEP_ETAS
from explorenav.errors import ExploreNavError
from explorenav.io import check_out
from explorenav.tasks import task_folder
from explorenav.tasks.episodes import DEFAULT_EPISODES_FILE, TRAIN_EPISODES_FILE

COVERAGE_TASKS = ("coverage", "noise", "affordance")
DOWNSTREAM_TASKS = ("localization", "spl")
DEFAULT_NOISE = ",".join(f"{eta:g}" for eta in NOISE_SWEEP_ETAS)
DEFAULT_STEPS, DEFAULT_RUNS = 1000, 3  # the coverage tasks' episode length and passes (the benchmark's)
TEST_HOUSE_DIR = Path(DEFAULT_HOUSE_ROOT) / "test"


def parse_noise(text: str) -> tuple[float, ...]:
    """`--noise 0,0.1`: the eta values, each in [0, 1], none repeated."""
    etas = []
    for part in text.split(","):
        try:
            eta = float(part)
        except ValueError:
            raise ExploreNavError(f"--noise: {part.strip()!r} is not a number (expected a comma-separated list such as {DEFAULT_NOISE})") from None
        if not 0.0 <= eta <= 1.0:
            raise ExploreNavError(f"--noise: {eta} is outside [0, 1] (0.1 means 10% noise)")
        etas.append(eta)
    if len(set(etas)) != len(etas):
        raise ExploreNavError(f"--noise: {text!r} repeats a value")
    return tuple(etas)


def run_evaluation(
    task: str, agent: str | None, steps: int | None = None, runs: int | None = None, noise: str | None = None, episodes: int | None = None, workers: int = 2,
    out: Path | None = None, episodes_file: Path = DEFAULT_EPISODES_FILE, house_dir: Path = TEST_HOUSE_DIR,
    houses: int | None = None, queries: int | None = None, split: str = "test", features: str | None = None, weights: Path | None = None,
    save_frames: bool = False, posegraph: bool = False, rotate_deg: float | None = None, console=None,
) -> tuple[dict, int, Path | None]:  # fmt: skip
    """What `explorenav eval` computes, its arguments as the command's options; `console` shows progress.
    Returns (the summary `eval --json` prints, how many episodes ran now, the results folder; None for
    localization/spl). Bad options are a one-line ExploreNavError, before anything runs."""
    check_out(out, "folder")
    if posegraph:
        if task != "noise":
            raise ExploreNavError("--posegraph applies to --task noise only")
        if agent not in (None, "frontier_tuned", "frontier_pg"):
            raise ExploreNavError(f"--posegraph evaluates frontier_pg (frontier_tuned + pose graph); it cannot be combined with --agent {agent}")
        agent = "frontier_pg"
    if agent is None:
        raise ExploreNavError("--agent is required (a baseline name or a checkpoint .pt; or --task noise --posegraph)")
    if save_frames and task not in COVERAGE_TASKS:
        raise ExploreNavError(f"--save-frames applies to --task {'|'.join(COVERAGE_TASKS)} only")
    if task in DOWNSTREAM_TASKS:
        ignored = [name for name, value in (("--steps", steps), ("--runs", runs), ("--episodes", episodes), ("--noise", noise), ("--rotate-deg", rotate_deg))
                   if value is not None]  # fmt: skip
        if ignored:
            raise ExploreNavError(f"{', '.join(ignored)} apply to the coverage tasks, not --task {task}: it explores each house once for {DOWNSTREAM_EXPLORE_STEPS} steps "
                                  "(use --houses and --queries)")  # fmt: skip
        summary = _run_downstream(task, agent, workers, out, houses, queries, split, features, weights, console)
        return summary, summary["houses_run_now"], None
    steps, runs = DEFAULT_STEPS if steps is None else steps, DEFAULT_RUNS if runs is None else runs
    if split not in ("test", "train"):
        raise ExploreNavError(f"--split must be test or train, got {split!r}")
    if split == "train":
        if episodes_file != DEFAULT_EPISODES_FILE or house_dir != TEST_HOUSE_DIR or rotate_deg is not None:
            raise ExploreNavError(f"--split train uses the training houses' episode set ({TRAIN_EPISODES_FILE}); drop --episodes-file, --house-dir and --rotate-deg")
        from explorenav.agents import agent_label

        episodes_file, house_dir = TRAIN_EPISODES_FILE, Path(DEFAULT_HOUSE_ROOT) / "train"
        out = out or Path("results") / task_folder(task, split) / agent_label(agent)
    etas = _coverage_etas(task, agent, steps, runs, noise, episodes, workers, houses, queries, features, weights, rotate_deg)
    return _run_coverage(task, agent, steps, runs, etas, episodes, workers, out, episodes_file, house_dir, rotate_deg, save_frames, console)


def _run_downstream(task: str, agent: str, workers: int, out: Path | None, houses: int | None, queries: int | None, split: str,
                    features: str | None, weights: Path | None, console) -> dict:  # fmt: skip
    from explorenav.tasks.agents import check_agent_spec
    from explorenav.tasks.downstream import DownstreamSetup, run_localization, run_spl

    check_agent_spec(agent)
    setup = DownstreamSetup.on_split(split, task, agent, out=out, workers=workers, houses=houses, queries=queries)
    if task == "localization":
        return run_localization(agent, setup, features=features, weights=weights, console=console)
    if features or weights:
        raise ExploreNavError("--features and --weights apply to --task localization only")
    return run_spl(agent, setup, console=console)


def _coverage_etas(task: str, agent: str, steps: int, runs: int, noise: str | None, episodes: int | None, workers: int, houses: int | None,
                   queries: int | None, features: str | None, weights: Path | None, rotate_deg: float | None) -> tuple[float, ...]:  # fmt: skip
    """The coverage task's options checked; its noise levels."""
    from explorenav.tasks.agents import check_agent_spec
    from explorenav.tasks.evaluate import task_etas

    if houses is not None or queries is not None or features or weights:
        raise ExploreNavError("--houses, --queries, --features and --weights apply to --task localization|spl only")
    if task not in COVERAGE_TASKS:
        raise ExploreNavError(f"--task must be one of {', '.join((*COVERAGE_TASKS, *DOWNSTREAM_TASKS))}, got {task!r}")
    if noise is not None and task != "noise":
        raise ExploreNavError("--noise applies to --task noise only")
    if rotate_deg is not None and (task != "coverage" or not math.isfinite(rotate_deg)):
        raise ExploreNavError("--rotate-deg applies to --task coverage only, with a finite angle")
    for name, value in (("--steps", steps), ("--runs", runs), ("--workers", workers), ("--episodes", episodes if episodes is not None else 1)):
        if value < 1:
            raise ExploreNavError(f"{name} must be at least 1, got {value}")
    check_agent_spec(agent)
    if noise is not None and not noise.strip():
        raise ExploreNavError(f"--noise is empty (give comma-separated eta values such as {DEFAULT_NOISE}, or leave it out for that default)")
    return task_etas(task, None if noise is None else parse_noise(noise))


def _run_coverage(task: str, agent: str, steps: int, runs: int, etas: tuple[float, ...], episodes: int | None, workers: int, out: Path | None,
                  episodes_file: Path, house_dir: Path, rotate_deg: float | None, save_frames: bool, console) -> tuple[dict, int, Path]:  # fmt: skip
    """Run what is left of the coverage task's episodes (explorenav.tasks.results.evaluation_status) and summarise them."""
    from explorenav.tasks.evaluate import TASK_DOORS, TIMING_FILE, plan_evaluation, repair_episodes, run_jobs, summarise
    from explorenav.tasks.results import evaluation_status, results_folder_lock, with_episodes_digest

    out, jobs = plan_evaluation(task, agent, steps, runs, etas, episodes, out, episodes_file, house_dir, rotate_deg, save_frames)
    check_out(out, "folder")
    label = f"{task}: {agent}"
    with results_folder_lock(out):  # the whole run: a second evaluation into `out` is refused
        status = evaluation_status(task, agent, out, jobs, frames=save_frames)
        if status.current:  # made from these very jobs (a fresh clone ships no episode files)
            ran = repair_episodes(jobs, workers, label, console)
            summary = with_episodes_digest(out, json.loads((out / "summary.json").read_text()), jobs)
            done = f"{ran} damaged episode file(s) rerun" if ran else "nothing to run"
            console.print(f"{out}/summary.json is up to date (made by these {len(jobs)} episode jobs); {done}", highlight=False)
        else:
            for eta, row in status.shared.items():
                console.print(f"η = {eta}: the coverage task's episodes, taken from {row['source']}", highlight=False)
            ran = sum(run_jobs(status.todo, workers, label, console, timing=out / TIMING_FILE).values()) if status.todo else 0
            summary = summarise(out, jobs, {"task": task, "agent": agent, "door_mode": TASK_DOORS[task]}, status.shared)
    slim = {**summary, "by_eta": {k: {kk: vv for kk, vv in v.items() if kk != "curve"} for k, v in summary["by_eta"].items()}}
    return slim, ran, out
