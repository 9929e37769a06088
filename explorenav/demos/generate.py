"""`explorenav demos generate`: many oracle demos (explorenav.demos.demonstrator) over a house folder, in worker processes.

Measured on the 20 default train houses: docs/learning.md (`demos generate`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from explorenav.demos.demonstrator import MAX_DEMO_STEPS, HousePlan, explore, plan_house
from explorenav.demos.schema import MIN_DEMO_STEPS, Demo
from explorenav.errors import ExploreNavError
from explorenav.houses.geometry import DoorMode
from explorenav.houses.schema import house_files
from explorenav.procs import gather

DEFAULT_COUNT = 693  # the paper's number of human trajectories
JOB_DEMOS = 8  # demos per worker job

ProgressFn = Callable[[int, int], None]


_PLANS: dict[tuple[str, str], HousePlan] = {}


def _plan_cached(path: str, door_mode: str) -> HousePlan:
    key = (path, door_mode)
    if key not in _PLANS:
        _PLANS.clear()  # one house at a time per process
        _PLANS[key] = plan_house(Path(path), door_mode)
    return _PLANS[key]


def _job(path: str, door_mode: str, seed: int, indices: list[int], max_steps: int, min_steps: int, rooms_range: tuple[int, int]) -> list[tuple[int, dict]]:
    plan = _plan_cached(path, door_mode)
    return [(i, explore(plan, seed, i, max_steps, min_steps, rooms_range).to_json_dict()) for i in indices]


def _job_of(job: tuple) -> list[tuple[int, dict]]:
    """`_job` on one tuple of its arguments (what procs.run_each hands a worker)."""
    return _job(*job)


def generate_demos(
    house_dir: str | Path,
    count: int = DEFAULT_COUNT,
    seed: int = 0,
    progress: ProgressFn | None = None,
    workers: int = 2,
    max_steps: int = MAX_DEMO_STEPS,
    min_steps: int = MIN_DEMO_STEPS,
    rooms_range: tuple[int, int] = (3, 10),
    door_mode: DoorMode = "open",
) -> list[Demo]:
    """`count` oracle demos spread round-robin over the houses of `house_dir` (demo i in house i mod n).

    Deterministic in (houses, count, seed, limits): demo i always comes out the
    same, whatever `workers` is. `progress(done, total)` is called as demos finish.
    """
    if count < 1:
        raise ExploreNavError(f"demo count must be at least 1, got {count}")
    if min_steps < 1 or max_steps < min_steps:
        raise ExploreNavError(f"need 1 <= min_steps <= max_steps, got min_steps={min_steps}, max_steps={max_steps}")
    lo, hi = rooms_range
    if lo < 1 or hi < lo:
        raise ExploreNavError(f"rooms range must satisfy 1 <= low <= high, got {rooms_range}")
    files = house_files(house_dir)
    jobs = []
    for h, path in enumerate(files):
        indices = list(range(h, count, len(files)))
        for k in range(0, len(indices), JOB_DEMOS):
            jobs.append((str(path), door_mode, seed, indices[k : k + JOB_DEMOS], max_steps, min_steps, (lo, hi)))
    results = gather(_job_of, jobs, workers if len(jobs) > 1 else 1, lambda job: len(job[3]), progress, 0, count)
    return [Demo.model_validate(results[i]) for i in range(count)]
