"""What a set of figures was drawn from: the digest of every file `explorenav figures` reads.

`explorenav figures` writes OUT/inputs.json; a study counts its figures job as
done while the digests still match (explorenav.study.jobs).
"""

from __future__ import annotations

from pathlib import Path

from explorenav.io import file_sha256, read_summary
from explorenav.learn.metrics import RUN_RECIPE_FILE, read_run_recipe, stage_finished

INPUTS_FILE = "inputs.json"
FIGURES_LOCK = ".figures.lock"  # OUT/.figures.lock: held while `explorenav figures` writes OUT (explorenav.locks)
NOISE_BEYOND = "noise_high"  # results folder of the sweep past the paper's 10% (η = 15-30%), drawn with the noise figure
# the results folders the figures and the claims table read (not the SLAM tables, benchmarks or checks of docs/)
DRAWN_TASKS = ("coverage", "noise", NOISE_BEYOND, "affordance", "localization", "spl")


def figure_inputs(results: Path, houses: Path, runs: list[Path]) -> dict[str, str]:
    """{path: SHA-256} of the results summaries, the training logs (with the recipes of the PPO runs, which
    place their curves), and the house files, sorted by path. A damaged recipe is a one-line error here,
    before anything is drawn (learn.metrics.read_run_recipe)."""
    files = [p for task in DRAWN_TASKS for p in (Path(results) / task).glob("*/summary.json")]
    files += [*Path(houses).glob("train/*.json"), *Path(houses).glob("test/*.json")]
    for root in runs:
        ppo_logs = finished_stage_logs(root, "ppo")
        for log in ppo_logs:
            read_run_recipe(log.parent.parent)
        files += ppo_logs + [log.parent.parent / RUN_RECIPE_FILE for log in ppo_logs] + finished_stage_logs(root, "bc")
    return {str(p): file_sha256(p) for p in sorted(set(files))}


def finished_stage_logs(root: Path, stage: str) -> list[Path]:
    """RUN/STAGE/metrics.csv of every run under `root` (at any depth) whose meta.json says that stage is done:
    a run still training, or killed, is left out, so figures change only when a stage finishes; a damaged
    meta.json is a one-line error naming it (learn.metrics.read_run_meta)."""
    logs = []
    for metrics in sorted(Path(root).glob(f"**/{stage}/metrics.csv")):
        run = metrics.parent.parent
        if stage_finished(run, stage):
            logs.append(metrics)
    return logs


def check_summaries(results: Path) -> None:
    """Before anything is drawn: every summary the figures read is one (io.read_summary), so a damaged or
    foreign file stops `explorenav figures` with a line naming it and nothing half redrawn."""
    for task in DRAWN_TASKS:
        for path in sorted((Path(results) / task).glob("*/summary.json")):
            read_summary(path)
