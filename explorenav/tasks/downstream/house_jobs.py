"""Per-house jobs of the downstream tasks: what each writes, when it is done, running them in processes, shared checks."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from explorenav.agents import agent_label
from explorenav.errors import ExploreNavError
from explorenav.houses.world import World
from explorenav.io import check_inside, read_json_object
from explorenav.procs import run_each, sigterm_interrupts
from explorenav.tasks import task_folder
from explorenav.progress import LiveProgress
from explorenav.constants import DOWNSTREAM_EXPLORE_STEPS
from explorenav.tasks.downstream.exploration import explore_cache_dir
from explorenav.tasks.downstream.queries import (DEFAULT_QUERIES_FILE, DEFAULT_TEST_HOUSES, DOOR_MODE, TRAIN_HOUSES, TRAIN_QUERIES_FILE, house_entries,
                                                  queries_digest)  # fmt: skip


NO_EXPLORATION = "no-exploration"  # the folder of the agent-independent no-prior-map navigation results


def result_folder(out: Path, task: str, features: str) -> Path:
    """The folder of one house file each (HOUSE_ID.json) in a task's results folder `out`: localisation keeps one
    per descriptor (`features`), SPL writes them in `out` itself."""
    return Path(out) / features if task == "localization" else Path(out)


def no_exploration_folder(spl_out: Path) -> Path:
    """The folder of the no-exploration SPL episodes (HOUSE_ID.json): beside an agent's SPL results folder `spl_out`,
    shared by every agent whose results sit in the same parent."""
    return Path(spl_out).parent / NO_EXPLORATION


@dataclass(frozen=True)
class HouseJob:
    task: str  # "localization" or "spl"
    agent: str
    entry: dict = field(hash=False)
    path: str  # the result file
    explore_path: str
    explore_steps: int
    door_mode: str = DOOR_MODE
    features: str | None = None
    weights: str | None = None
    threads: int | None = None
    none_path: str | None = None  # spl: the shared no-exploration result file
    max_steps: int = 0
    radii_m: tuple[float, ...] = ()
    identity: dict = field(default_factory=dict, hash=False)  # results.agent_identity(agent)

    @property
    def digest(self) -> str:
        return queries_digest(self.entry)

    def world(self) -> World:
        """The entry's house, loaded from its file, with the job's door mode."""
        return World.load(self.entry["house_file"], self.door_mode)

    @property
    def queries_match(self) -> dict:
        """What a house result must record to be on this job's queries: their digest, or, for an entry planned without
        the query set (a study's plan on a fresh clone), where they come from (queries.queries_source)."""
        return {"queries_digest": self.digest} if "queries" in self.entry else {"queries_source": self.entry["source"]}

    @property
    def made_by(self) -> dict:
        """What a house result of this job records: the results format and the agent's identity."""
        from explorenav.tasks.results import RESULTS_FORMAT

        return {"format": RESULTS_FORMAT, "agent": self.identity}


def result_matches(path: str | None, **expect) -> bool:
    """Whether the JSON file at `path` exists and records each of `expect`'s values under its key."""
    data = read_json_object(path) if path is not None else None
    return data is not None and all(data.get(k) == v for k, v in expect.items())


def job_done(job: HouseJob) -> bool:
    """Whether the house's result files are this job's (queries, settings, agent identity, format)."""
    if job.task == "localization":
        return result_matches(job.path, **job.queries_match, features=job.features, made_by=job.made_by)
    nav = {**job.queries_match, "max_steps": job.max_steps, "radii_m": list(job.radii_m)}
    return result_matches(job.path, made_by=job.made_by, **nav) and result_matches(job.none_path, **nav)


def check_job_paths(jobs: list[HouseJob], out: Path, explore_dir: Path, none_dir: Path | None = None) -> None:
    """A one-line error when a job would write outside its folders: its file names come from house ids."""
    for j in jobs:
        check_inside(j.path, out)
        check_inside(j.explore_path, explore_dir)
        if j.none_path is not None:
            check_inside(j.none_path, none_dir)


def run_house_jobs(jobs: list[HouseJob], work: Callable[[HouseJob], None], workers: int, label: str, console=None) -> int:
    """Run `work` on the jobs not yet done, in `workers` spawned processes; returns how many ran.
    `work`: a module-level function (the pool pickles it by name) that writes one house's results.
    Ctrl-C or SIGTERM ends the workers at once (worker_pool); the finished houses' files stay."""
    todo = [j for j in jobs if not job_done(j)]
    if not todo:
        return 0
    progress = LiveProgress(label, len(jobs), len(jobs) - len(todo), unit="houses", console=console, enabled=console is not None)
    finished = len(jobs) - len(todo)

    def done(job: HouseJob, result: None) -> None:
        nonlocal finished
        finished += 1
        progress.update(finished)

    try:
        with sigterm_interrupts():
            run_each(work, todo, workers if len(todo) > 1 else 1, done)
    finally:
        progress.close()
    return len(todo)


def run_and_summarise(
    agent: str,
    out: Path,
    jobs: list[HouseJob],
    work: Callable[[HouseJob], None],
    summarise: Callable[[Path, list[HouseJob], dict], dict],
    title: str,
    workers: int,
    console=None,
) -> dict:
    """Run the jobs not yet done (`run_house_jobs`), then return `summarise(out, jobs, meta)`, where meta holds
    the agent, its label, and how many houses the last run that ran any ran, in how many wall seconds (a
    re-run that runs nothing keeps the summary's, so it rewrites the same file and the study keeps its rate)."""
    from explorenav.tasks.results import results_folder_lock

    with results_folder_lock(out):  # as the coverage tasks: one run at a time writes `out`
        t0 = time.perf_counter()
        ran = run_house_jobs(jobs, work, workers, title, console)
        meta = {"agent": agent, "label": agent_label(agent), "houses_run_now": ran, "wall_seconds": round(time.perf_counter() - t0, 1)}
        if ran == 0:
            previous = read_json_object(Path(out) / "summary.json") or {}
            meta.update({k: previous[k] for k in ("houses_run_now", "wall_seconds") if k in previous})
        return summarise(out, jobs, meta)


@dataclass(frozen=True)
class DownstreamSetup:
    """What a localisation or SPL run covers, the same for both tasks: where results go, which houses and
    queries, how each house is explored, and in how many processes."""

    results: Path = Path("results")  # results root
    out: Path | None = None  # the task's results folder instead of RESULTS/TASK/LABEL
    workers: int = 2
    houses: int | None = None  # the first N houses of the query set
    queries: int | None = None  # the first K queries of each house
    queries_file: Path = DEFAULT_QUERIES_FILE
    house_dir: Path = DEFAULT_TEST_HOUSES
    explore_steps: int = DOWNSTREAM_EXPLORE_STEPS
    door_mode: str = DOOR_MODE
    build_queries: bool = True  # False (a study's plan): houses the query set lacks are planned from their files (queries.house_entries)

    @classmethod
    def on_split(cls, split: str, task: str, agent: str, **settings) -> "DownstreamSetup":
        """The benchmark's test houses (split test), or the training houses with their own query set and
        results under RESULTS/TASK_train/LABEL (split train), so that a method is chosen without the test houses."""
        if split == "test":
            return cls(**settings)
        if split != "train":
            raise ExploreNavError(f"--split must be test or train, got {split!r}")
        if settings.get("out") is None:
            settings["out"] = Path(settings.get("results", cls.results)) / task_folder(task, split) / agent_label(agent)
        return cls(house_dir=TRAIN_HOUSES, queries_file=TRAIN_QUERIES_FILE, **settings)

    def check(self, agent: str) -> str:
        """The agent's results label, after one-line errors for an unknown agent or impossible settings."""
        from explorenav.houses.geometry import DOOR_MODES
        from explorenav.tasks.agents import check_agent_spec

        check_agent_spec(agent)
        label = agent_label(agent)
        if label == NO_EXPLORATION:
            raise ExploreNavError(f"agent label {NO_EXPLORATION!r} is reserved for the no-exploration navigation results")
        if self.workers < 1:
            raise ExploreNavError(f"--workers must be at least 1, got {self.workers}")
        if self.explore_steps < 1:
            raise ExploreNavError(f"--explore-steps must be at least 1, got {self.explore_steps}")
        if self.door_mode not in DOOR_MODES:
            raise ExploreNavError(f"door mode must be one of {', '.join(DOOR_MODES)}, got {self.door_mode!r}")
        return label

    def entries(self, console=None) -> list[dict]:
        """The selected houses of the query set (what it lacks of them built first), each with its selected queries."""
        return house_entries(self.queries_file, self.house_dir, self.houses, self.queries, self.door_mode, console, build=self.build_queries)

    def out_dir(self, task: str, label: str) -> Path:
        return Path(self.out) if self.out is not None else Path(self.results) / task / label

    def explore_dir(self, label: str) -> Path:
        return explore_cache_dir(self.results, self.out, label)


def threads_per_worker(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // workers)
