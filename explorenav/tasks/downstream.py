"""The downstream task (paper §4.4, App. A): explore, then localise goal images and navigate to goals.

Protocol:
- Exploration phase: per test house, the exploration agent runs
  DOWNSTREAM_EXPLORE_STEPS (1500) noise-free steps from a seeded start; the
  experience set is its trajectory (true poses, with the RGB view at each)
  and the env's true-pose occupancy map. One exploration per (agent, house) is
  cached and reused by both tasks.
- Queries: per house, 50 seeded goal poses (position uniform over the
  reachable region, yaw uniform) and, for navigation, a start pose drawn the
  same way with a true geodesic distance of at least MIN_GEODESIC_M. The set
  is written once to a JSON file (like the coverage episode set, every house
  pinned by its SHA-256) and is the same for every agent.
- Localisation: explorenav.tasks.localization. Navigation/SPL:
  explorenav.tasks.spl (with the exploration map, and with no prior map).

Results layout (JSON and CSV, written atomically; a re-run skips houses whose
file exists with the same queries, so a killed run resumes):

  RESULTS/downstream_explore/AGENT/HOUSE.npz   the cached exploration (with --out OUT: OUT/explore/HOUSE.npz)
  RESULTS/localization/AGENT/FEATURES/HOUSE.json   per query: top-5 matches, errors
  RESULTS/localization/AGENT/summary.json      per feature set: top-1/top-5 curves 0-5 m
  RESULTS/localization/AGENT/curve.csv         features, threshold_m, top1, top5
  RESULTS/spl/AGENT/HOUSE.json                 per query: path, steps, arrivals (with exploration)
  RESULTS/spl/no-exploration/HOUSE.json        the same with no prior map (agent-independent, shared;
                                               with --out OUT: OUT/../no-exploration)
  RESULTS/spl/AGENT/summary.json, table.csv    SPL, success, path ratio per radius, both conditions

explorenav.figures.downstream draws the localisation curves and the SPL table
from those summaries.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import time
import zipfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from explorenav.agents import agent_label
from explorenav.config import DEFAULT_HOUSE_ROOT
from explorenav.constants import AGENT_RADIUS_M, DOWNSTREAM_EXPLORE_STEPS
from explorenav.errors import ExploreNavError
from explorenav.io import atomic_path, canonical_json, file_sha256, write_json_atomic, write_text_atomic
from explorenav.procs import pool_options
from explorenav.seeding import agent_seed

QUERIES_SCHEMA = "explorenav.downstream_queries"
QUERIES_VERSION = 1
DEFAULT_QUERIES_FILE = Path("data/episodes/test_downstream.json")
DEFAULT_TEST_HOUSES = Path(DEFAULT_HOUSE_ROOT) / "test"
QUERIES_PER_HOUSE = 50
MIN_GEODESIC_M = 1.0  # navigation starts at least this far (true geodesic) from the goal
NO_EXPLORATION = "no-exploration"  # the folder of the agent-independent no-prior-map navigation results
LOC_REPORT_M = ("0.5", "1.0", "2.0", "3.0", "5.0")
DOOR_MODE = "open"


# -- the query set ----------------------------------------------------------------------------------
def _sample_pose(rng: np.random.Generator, spec, cells: np.ndarray, collider) -> list[float]:
    for _ in range(1000):
        r, c = cells[int(rng.integers(len(cells)))]
        x, y = spec.cell_center(int(r), int(c))
        x += float(rng.uniform(-0.5, 0.5)) * spec.res_m
        y += float(rng.uniform(-0.5, 0.5)) * spec.res_m
        if collider.is_free(x, y):
            return [round(x, 6), round(y, 6), round(float(rng.uniform(-math.pi, math.pi)), 6)]
    raise ExploreNavError("found no collision-free pose in 1000 draws")


def make_house_queries(house_file: Path, house_index: int, queries: int = QUERIES_PER_HOUSE, seed: int = 0, door_mode: str = DOOR_MODE) -> dict:
    """One house's exploration start and `queries` (goal pose, start pose, true geodesic l) entries."""
    from explorenav.houses.geometry import collision_boxes
    from explorenav.houses.raster import house_raster
    from explorenav.houses.schema import load_house
    from explorenav.sim.collision import Collider
    from explorenav.tasks.spl import shortest_path_m, true_traversable

    house = load_house(house_file)
    traversable, spec = true_traversable(house, door_mode)
    # Where the body fits (largest region) and the inflated planning grid agrees, so every l is defined.
    rows, cols = np.nonzero(house_raster(house, door_mode, spec).reachable() & traversable)
    if rows.size == 0:
        raise ExploreNavError(f"{house_file}: no reachable floor")
    cells = np.stack([rows, cols], axis=1)
    collider = Collider(collision_boxes(house, door_mode), AGENT_RADIUS_M)
    rng = np.random.default_rng([seed, house_index])
    explore_start = _sample_pose(rng, spec, cells, collider)
    out = []
    for q in range(queries):
        goal = _sample_pose(rng, spec, cells, collider)
        for _ in range(200):
            start = _sample_pose(rng, spec, cells, collider)
            ell = shortest_path_m(traversable, spec, start[:2], goal[:2])
            if math.isfinite(ell) and ell >= MIN_GEODESIC_M:
                break
        else:
            raise ExploreNavError(f"{house_file}: no start {MIN_GEODESIC_M} m or more from goal {q}")
        out.append({"index": q, "goal_pose": goal, "start_pose": start, "geodesic_m": round(ell, 4)})
    return {
        "house_id": house.id,
        "house_file": str(house_file),
        "house_sha256": file_sha256(house_file),
        "explore_start": explore_start,
        "explore_seed": 100_000 * (seed + 1) + house_index,
        "queries": out,
    }


def make_query_set(house_dir: Path, queries_per_house: int = QUERIES_PER_HOUSE, seed: int = 0, door_mode: str = DOOR_MODE, console=None) -> dict:
    """The query set of every house file in `house_dir`; the same arguments always give the same set.
    `console`: a rich console to show progress on (a house takes a few seconds)."""
    from rich.progress import track

    from explorenav.houses.schema import house_files

    files = house_files(Path(house_dir))
    if console is not None:
        files = list(track(files, description="building the query set (once)", console=console, transient=True))
    if not files:
        raise ExploreNavError(f"{house_dir}: no house files (run `explorenav houses generate --split test`)")
    return {
        "schema": QUERIES_SCHEMA,
        "version": QUERIES_VERSION,
        "seed": seed,
        "house_dir": str(house_dir),
        "door_mode": door_mode,
        "queries_per_house": queries_per_house,
        "min_geodesic_m": MIN_GEODESIC_M,
        "agent_radius_m": AGENT_RADIUS_M,
        "houses": [make_house_queries(p, h, queries_per_house, seed, door_mode) for h, p in enumerate(files)],
    }


def load_query_set(path: Path) -> dict:
    """Read and check a query set; every house must still match its recorded hash."""
    from explorenav.tasks.episodes import read_pinned_set

    return read_pinned_set(path, QUERIES_SCHEMA, QUERIES_VERSION, "downstream query set", "houses")


def ensure_query_set(path: Path = DEFAULT_QUERIES_FILE, house_dir: Path = DEFAULT_TEST_HOUSES, console=None) -> dict:
    """Load the set at `path`, creating it from `house_dir` the first time (with progress on `console`)."""
    if not Path(path).exists():
        write_json_atomic(path, make_query_set(Path(house_dir), console=console))
    return load_query_set(Path(path))


def select_queries(qset: dict, houses: int | None, queries: int | None) -> list[dict]:
    """The first `houses` houses with their first `queries` queries (None: all); one-line errors if out of range."""
    n_h, n_q = len(qset["houses"]), qset["queries_per_house"]
    if houses is not None and not 1 <= houses <= n_h:
        raise ExploreNavError(f"--houses must be between 1 and {n_h} (houses in the query set), got {houses}")
    if queries is not None and not 1 <= queries <= n_q:
        raise ExploreNavError(f"--queries must be between 1 and {n_q} (queries per house in the set), got {queries}")
    return [{**h, "queries": h["queries"][:queries]} for h in qset["houses"][:houses]]


def _entries(queries_file: Path, house_dir: Path, houses: int | None, queries: int | None, door_mode: str, console=None) -> list[dict]:
    qset = ensure_query_set(Path(queries_file), Path(house_dir), console)
    if qset["door_mode"] != door_mode:
        raise ExploreNavError(f"{queries_file}: the query set was made with door mode {qset['door_mode']!r}, not {door_mode!r}")
    return select_queries(qset, houses, queries)


def queries_digest(entry: dict) -> str:
    """Fingerprint of one house's (selected) queries and exploration start: results are reused only if it matches."""
    keep = {k: entry[k] for k in ("house_sha256", "explore_start", "explore_seed", "queries")}
    return hashlib.sha256(canonical_json(keep).encode()).hexdigest()[:16]


# -- the exploration phase --------------------------------------------------------------------------
@dataclass
class Exploration:
    poses: np.ndarray  # (steps + 1, 3) true x, y, yaw
    labels: np.ndarray  # (rows, cols) uint8 occupancy labels of the true-pose map
    spec: object  # GridSpec of labels
    meta: dict


def _explore_key(agent: str, entry: dict, steps: int, door_mode: str) -> dict:
    """What an exploration cache was made by: the agent by name or checkpoint content (and action mode),
    the house, start, seed, steps, door mode and results format."""
    from explorenav.tasks.evaluate import RESULTS_FORMAT, agent_identity

    return {
        "format": RESULTS_FORMAT,
        "agent": agent_identity(agent),
        "house_sha256": entry["house_sha256"],
        "start_pose": entry["explore_start"],
        "seed": entry["explore_seed"],
        "steps": steps,
        "door_mode": door_mode,
    }


def load_exploration(path: Path) -> Exploration:
    from explorenav.mapping.grid import GridSpec

    with np.load(path, allow_pickle=False) as z:
        s = z["spec"]
        spec = GridSpec(float(s[0]), float(s[1]), float(s[2]), int(s[3]), int(s[4]))
        return Exploration(z["poses"].copy(), z["labels"].copy(), spec, json.loads(str(z["meta"])))


def explore(agent: str, entry: dict, steps: int, cache: Path, door_mode: str = DOOR_MODE) -> Exploration:
    """Run (or load from `cache`, if made with the same agent, house, start, seed and steps) one exploration."""
    from explorenav.tasks.agents import make_agent
    from explorenav.env.explore_env import ExploreNavEnv
    from explorenav.tasks.rollout import run_episode

    key = _explore_key(agent, entry, steps, door_mode)
    if cache.exists():
        try:
            found = load_exploration(cache)
            if found.meta.get("key") == key:
                return found
        except (OSError, ValueError, KeyError, zipfile.BadZipFile):
            pass  # unreadable or stale: explore again
    t0 = time.perf_counter()
    env = ExploreNavEnv(houses=(entry["house_file"],), door_mode=door_mode, noise_eta=0.0, max_steps=steps)
    try:
        house = env.house_layout(entry["house_file"])
        the_agent = make_agent(agent, seed=agent_seed(entry["explore_seed"]), house=house, door_mode=door_mode)
        record = run_episode(env, the_agent, steps, entry["explore_seed"], options={"start_pose": tuple(entry["explore_start"])})
        poses = np.array([r[2:5] for r in record.rows], dtype=np.float64)
        labels, spec = env.map_view("true")
        meta = {
            "key": key,
            "house_id": entry["house_id"],
            "true_coverage_m2": round(float(record.rows[-1][10]), 3),
            "collisions": int(sum(r[8] for r in record.rows)),
            "seconds": round(time.perf_counter() - t0, 2),
        }
    finally:
        env.close()
    spec_arr = np.array([spec.origin_x_m, spec.origin_y_m, spec.res_m, spec.rows, spec.cols], dtype=np.float64)
    with atomic_path(cache) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, poses=poses, labels=labels, spec=spec_arr, meta=np.array(json.dumps(meta)))
    return Exploration(poses, labels, spec, meta)


# -- per-house jobs ---------------------------------------------------------------------------------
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
    identity: dict = field(default_factory=dict, hash=False)  # evaluate.agent_identity(agent)

    @property
    def digest(self) -> str:
        return queries_digest(self.entry)

    @property
    def made_by(self) -> dict:
        """What a house result of this job records: the results format and the agent's identity."""
        from explorenav.tasks.evaluate import RESULTS_FORMAT

        return {"format": RESULTS_FORMAT, "agent": self.identity}


def _done(path: str | None, digest: str, **expect) -> bool:
    if path is None or not os.path.exists(path):
        return False
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return data.get("queries_digest") == digest and all(data.get(k) == v for k, v in expect.items())


def job_done(job: HouseJob) -> bool:
    """Whether the house's result files are this job's (queries, settings, agent identity, format)."""
    if job.task == "localization":
        return _done(job.path, job.digest, features=job.features, made_by=job.made_by)
    nav = {"max_steps": job.max_steps, "radii_m": list(job.radii_m)}
    return _done(job.path, job.digest, made_by=job.made_by, **nav) and _done(job.none_path, job.digest, **nav)


def _localization_job(job: HouseJob) -> None:
    from explorenav.houses.schema import load_house
    from explorenav.tasks.localization import TOP_K, localize, make_extractor, render_views

    t0 = time.perf_counter()
    exp = explore(job.agent, job.entry, job.explore_steps, Path(job.explore_path), job.door_mode)
    t1 = time.perf_counter()
    extractor = make_extractor(job.features, job.weights, job.threads)
    house = load_house(job.entry["house_file"])
    goals = np.array([q["goal_pose"] for q in job.entry["queries"]], dtype=np.float64)
    exp_images = render_views(house, job.door_mode, extractor.image_size, exp.poses)
    goal_images = render_views(house, job.door_mode, extractor.image_size, goals)
    t2 = time.perf_counter()
    res = localize(extractor, exp_images, exp.poses[:, :2], goal_images, goals[:, :2], TOP_K)
    t3 = time.perf_counter()
    queries = [
        {
            "index": q["index"],
            "goal_pose": q["goal_pose"],
            "match_index": res["index"][i].tolist(),
            "match_xy": np.round(exp.poses[res["index"][i], :2], 4).tolist(),
            "similarity": np.round(res["similarity"][i], 5).tolist(),
            "error_top1_m": round(float(res["error_top1_m"][i]), 4),
            "error_top5_m": round(float(res["error_topk_m"][i]), 4),
        }
        for i, q in enumerate(job.entry["queries"])
    ]
    write_json_atomic(
        job.path,
        {
            "task": "localization",
            "agent": job.agent,
            "made_by": job.made_by,
            "house_id": job.entry["house_id"],
            "features": job.features,
            "image_size": extractor.image_size,
            "top_k": TOP_K,
            "queries_digest": job.digest,
            "experience_frames": int(len(exp.poses)),
            "explore": {k: exp.meta[k] for k in ("true_coverage_m2", "collisions")},
            "queries": queries,
            "seconds": {"explore": round(t1 - t0, 2), "render": round(t2 - t1, 2), "embed_match": round(t3 - t2, 2)},
        },
    )


def _nav_episodes(entry: dict, house, door_mode: str, prior: Exploration | None, max_steps: int, radii_m) -> list[dict]:
    from explorenav.camera import CameraModel
    from explorenav.sim.simulator import Simulator
    from explorenav.tasks.spl import GoalNavigator, navigate

    sim = Simulator(house, door_mode, CameraModel())
    episodes = []
    try:
        for q in entry["queries"]:
            nav = GoalNavigator(
                q["goal_pose"][:2],
                None if prior is None else prior.labels,
                None if prior is None else prior.spec,
                seed=entry["explore_seed"] * 100 + q["index"],
            )
            r = navigate(sim, nav, q["start_pose"], radii_m, max_steps)
            episodes.append({"index": q["index"], "start_pose": q["start_pose"], "goal_pose": q["goal_pose"], "geodesic_m": q["geodesic_m"], **r.to_json()})
    finally:
        sim.close()
    return episodes


def _spl_job(job: HouseJob) -> None:
    from explorenav.houses.schema import load_house

    house = load_house(job.entry["house_file"])
    common = {
        "task": "spl",
        "house_id": job.entry["house_id"],
        "queries_digest": job.digest,
        "max_steps": job.max_steps,
        "radii_m": list(job.radii_m),
        "stop_radius_m": min(job.radii_m),
    }
    nav = {"max_steps": job.max_steps, "radii_m": list(job.radii_m)}
    if not _done(job.path, job.digest, made_by=job.made_by, **nav):
        t0 = time.perf_counter()
        exp = explore(job.agent, job.entry, job.explore_steps, Path(job.explore_path), job.door_mode)
        t1 = time.perf_counter()
        eps = _nav_episodes(job.entry, house, job.door_mode, exp, job.max_steps, job.radii_m)
        write_json_atomic(
            job.path,
            {
                **common,
                "agent": job.agent,
                "made_by": job.made_by,
                "condition": "with_exploration",
                "explore": {k: exp.meta[k] for k in ("true_coverage_m2", "collisions")},
                "episodes": eps,
                "seconds": {"explore": round(t1 - t0, 2), "navigate": round(time.perf_counter() - t1, 2)},
            },
        )
    if not _done(job.none_path, job.digest, **nav):
        t1 = time.perf_counter()
        eps = _nav_episodes(job.entry, house, job.door_mode, None, job.max_steps, job.radii_m)
        write_json_atomic(
            job.none_path,
            {**common, "agent": None, "condition": "no_exploration", "episodes": eps, "seconds": {"navigate": round(time.perf_counter() - t1, 2)}},
        )


def run_house_job(job: HouseJob) -> str:
    """Run one house's job in this process (pool entry point)."""
    (_localization_job if job.task == "localization" else _spl_job)(job)
    return job.path


def run_house_jobs(jobs: list[HouseJob], workers: int, label: str, console=None) -> int:
    """Run the jobs not yet done, in `workers` spawned processes; returns how many ran."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    todo = [j for j in jobs if not job_done(j)]
    if not todo:
        return 0
    console = console or Console(quiet=True)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        bar = progress.add_task(label, total=len(jobs), completed=len(jobs) - len(todo))
        if workers <= 1 or len(todo) == 1:
            for job in todo:
                run_house_job(job)
                progress.advance(bar)
        else:
            with ProcessPoolExecutor(max_workers=min(workers, len(todo)), **pool_options()) as pool:
                for f in as_completed([pool.submit(run_house_job, j) for j in todo]):
                    f.result()
                    progress.advance(bar)
    return len(todo)


# -- orchestration (the CLI's entry points) -----------------------------------------------------------
def _check_common(agent: str, workers: int, explore_steps: int, door_mode: str) -> str:
    from explorenav.tasks.agents import check_agent_spec
    from explorenav.houses.geometry import DOOR_MODES

    check_agent_spec(agent)
    label = agent_label(agent)
    if label == NO_EXPLORATION:
        raise ExploreNavError(f"agent label {NO_EXPLORATION!r} is reserved for the no-exploration navigation results")
    if workers < 1:
        raise ExploreNavError(f"--workers must be at least 1, got {workers}")
    if explore_steps < 1:
        raise ExploreNavError(f"--explore-steps must be at least 1, got {explore_steps}")
    if door_mode not in DOOR_MODES:
        raise ExploreNavError(f"door mode must be one of {', '.join(DOOR_MODES)}, got {door_mode!r}")
    return label


def _threads(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // workers)


def plan_localization(
    agent: str,
    *,
    results: Path = Path("results"),
    out: Path | None = None,
    workers: int = 2,
    houses: int | None = None,
    queries: int | None = None,
    features: str | None = None,
    weights: str | Path | None = None,
    queries_file: Path = DEFAULT_QUERIES_FILE,
    house_dir: Path = DEFAULT_TEST_HOUSES,
    explore_steps: int = DOWNSTREAM_EXPLORE_STEPS,
    door_mode: str = DOOR_MODE,
    console=None,
) -> tuple[Path, list[HouseJob]]:
    """The results folder and per-house jobs of `run_localization` (same arguments); runs nothing.

    `features`: one of explorenav.tasks.localization.FEATURES (default colour-layout);
    resnet18-imagenet needs `weights`, a torchvision resnet18 state dict file.
    `houses` / `queries` limit the run to the first N houses and K queries per house.
    """
    from explorenav.tasks.evaluate import agent_identity
    from explorenav.tasks.localization import DEFAULT_FEATURES, check_features

    label = _check_common(agent, workers, explore_steps, door_mode)
    identity = agent_identity(agent)
    features = features or DEFAULT_FEATURES
    check_features(features, weights)
    entries = _entries(queries_file, house_dir, houses, queries, door_mode, console)
    explore_dir = explore_cache_dir(results, out, label)
    out = Path(out) if out is not None else Path(results) / "localization" / label
    jobs = [
        HouseJob(
            task="localization",
            agent=agent,
            entry=e,
            path=str(out / features / f"{e['house_id']}.json"),
            explore_path=str(explore_dir / f"{e['house_id']}.npz"),
            explore_steps=explore_steps,
            door_mode=door_mode,
            features=features,
            weights=None if weights is None else str(weights),
            threads=_threads(workers),
            identity=identity,
        )
        for e in entries
    ]
    return out, jobs


def explore_cache_dir(results: Path, out: Path | None, label: str) -> Path:
    """Where an agent's explorations are cached: OUT/explore with --out, else RESULTS/downstream_explore/LABEL,
    shared by the agent's localisation and SPL runs."""
    return Path(out) / "explore" if out is not None else Path(results) / "downstream_explore" / label


def run_localization(agent: str, *, workers: int = 2, console=None, **options) -> dict:
    """Localisation of goal images after `agent` explored each house; writes OUT (default RESULTS/localization/AGENT).

    `options`: those of `plan_localization`. Returns the summary (also written to OUT/summary.json,
    curves to OUT/curve.csv).
    """
    out, jobs = plan_localization(agent, workers=workers, console=console, **options)
    label = agent_label(agent)
    t0 = time.perf_counter()
    ran = run_house_jobs(jobs, workers, f"localization: {label} ({jobs[0].features})", console)
    return summarise_localization(out, jobs, {"agent": agent, "label": label, "houses_run_now": ran, "wall_seconds": round(time.perf_counter() - t0, 1)})


def summarise_localization(out: Path, jobs: list[HouseJob], meta: dict) -> dict:
    """Merge the house files of `jobs` into OUT/summary.json (by feature set) and OUT/curve.csv."""
    from explorenav.tasks.localization import THRESHOLDS_M, success_curve

    files = [json.loads(Path(j.path).read_text()) for j in jobs]
    top1 = [q["error_top1_m"] for f in files for q in f["queries"]]
    top5 = [q["error_top5_m"] for f in files for q in f["queries"]]
    c1, c5 = success_curve(top1), success_curve(top5)
    at = {t: {"top1": round(c1[THRESHOLDS_M.index(float(t))], 4), "top5": round(c5[THRESHOLDS_M.index(float(t))], 4)} for t in LOC_REPORT_M}
    entry = {
        "houses": len(files),
        "queries": len(top1),
        "image_size": files[0]["image_size"],
        "experience_frames_mean": round(float(np.mean([f["experience_frames"] for f in files])), 1),
        "explore_coverage_m2_mean": round(float(np.mean([f["explore"]["true_coverage_m2"] for f in files])), 2),
        "median_error_top1_m": round(float(np.median(top1)), 3),
        "at": at,
        "curve": {"thresholds_m": list(THRESHOLDS_M), "top1": [round(v, 4) for v in c1], "top5": [round(v, 4) for v in c5]},
        "per_house": {
            f["house_id"]: {
                "coverage_m2": f["explore"]["true_coverage_m2"],
                "top1_1m": round(float(np.mean([q["error_top1_m"] <= 1.0 for q in f["queries"]])), 3),
                "top5_1m": round(float(np.mean([q["error_top5_m"] <= 1.0 for q in f["queries"]])), 3),
                "seconds": f["seconds"],
            }
            for f in files
        },
    }
    summary_path = out / "summary.json"
    old = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    by_features = {**old.get("by_features", {}), jobs[0].features: entry}
    summary = {"task": "localization", **{k: v for k, v in meta.items()}, "by_features": dict(sorted(by_features.items()))}
    write_json_atomic(summary_path, summary)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("features", "threshold_m", "top1", "top5"))
    for name, e in summary["by_features"].items():
        c = e["curve"]
        w.writerows((name, t, a, b) for t, a, b in zip(c["thresholds_m"], c["top1"], c["top5"]))
    write_text_atomic(out / "curve.csv", buf.getvalue())
    return summary


def plan_spl(
    agent: str,
    *,
    results: Path = Path("results"),
    out: Path | None = None,
    workers: int = 2,
    houses: int | None = None,
    queries: int | None = None,
    max_steps: int | None = None,
    radii_m: tuple[float, ...] | None = None,
    queries_file: Path = DEFAULT_QUERIES_FILE,
    house_dir: Path = DEFAULT_TEST_HOUSES,
    explore_steps: int = DOWNSTREAM_EXPLORE_STEPS,
    door_mode: str = DOOR_MODE,
    console=None,
) -> tuple[Path, list[HouseJob]]:
    """The results folder and per-house jobs of `run_spl` (same arguments); runs nothing.

    The no-exploration episodes, which do not depend on the agent, go to RESULTS/spl/no-exploration
    and are shared between agents (with `out` given: to OUT/../no-exploration).
    `max_steps`: step limit per episode (default 500); `radii_m`: success radii, the
    smallest being where the agent stops (default 0.2 m from the agent's centre, Habitat's;
    also reported at 0.35, 0.5 and 1.0).
    """
    from explorenav.tasks.evaluate import agent_identity
    from explorenav.tasks.spl import MAX_NAV_STEPS, REPORT_RADII_M

    label = _check_common(agent, workers, explore_steps, door_mode)
    identity = agent_identity(agent)
    max_steps = MAX_NAV_STEPS if max_steps is None else int(max_steps)
    if max_steps < 1:
        raise ExploreNavError(f"--max-steps must be at least 1, got {max_steps}")
    radii = tuple(sorted(float(r) for r in (radii_m or REPORT_RADII_M)))
    if not radii or radii[0] <= 0:
        raise ExploreNavError(f"success radii must be positive, got {radii_m}")
    entries = _entries(queries_file, house_dir, houses, queries, door_mode, console)
    # With --out, the no-exploration episodes go beside it, not into the shared RESULTS/spl folder.
    none_dir = (Path(out).parent if out is not None else Path(results) / "spl") / NO_EXPLORATION
    explore_dir = explore_cache_dir(results, out, label)
    out = Path(out) if out is not None else Path(results) / "spl" / label
    if out.resolve() == none_dir.resolve():
        raise ExploreNavError(f"--out {out}: that folder is for the no-exploration results")
    jobs = [
        HouseJob(
            task="spl",
            agent=agent,
            entry=e,
            path=str(out / f"{e['house_id']}.json"),
            explore_path=str(explore_dir / f"{e['house_id']}.npz"),
            explore_steps=explore_steps,
            door_mode=door_mode,
            none_path=str(none_dir / f"{e['house_id']}.json"),
            max_steps=max_steps,
            radii_m=radii,
            identity=identity,
        )
        for e in entries
    ]
    return out, jobs


def run_spl(agent: str, *, workers: int = 2, console=None, **options) -> dict:
    """Point-goal navigation SPL with `agent`'s exploration map and with no prior map.

    `options`: those of `plan_spl`. Returns the summary (OUT/summary.json, OUT/table.csv).
    """
    out, jobs = plan_spl(agent, workers=workers, console=console, **options)
    label = agent_label(agent)
    t0 = time.perf_counter()
    ran = run_house_jobs(jobs, workers, f"spl: {label}", console)
    return summarise_spl(out, jobs, {"agent": agent, "label": label, "houses_run_now": ran, "wall_seconds": round(time.perf_counter() - t0, 1)})


def summarise_spl(out: Path, jobs: list[HouseJob], meta: dict) -> dict:
    """Aggregate both conditions over the houses of `jobs` into OUT/summary.json and OUT/table.csv."""
    from explorenav.tasks.spl import radius_key, summarise_episodes

    radii = jobs[0].radii_m
    with_files = [json.loads(Path(j.path).read_text()) for j in jobs]
    none_files = [json.loads(Path(j.none_path).read_text()) for j in jobs]
    with_eps = [e for f in with_files for e in f["episodes"]]
    none_eps = [e for f in none_files for e in f["episodes"]]
    summary = {
        "task": "spl",
        **meta,
        "houses": len(jobs),
        "queries": len(with_eps),
        "max_steps": jobs[0].max_steps,
        "radii_m": list(radii),
        "stop_radius_m": min(radii),
        "default_radius": radius_key(min(radii)),
        "explore_coverage_m2_mean": round(float(np.mean([f["explore"]["true_coverage_m2"] for f in with_files])), 2),
        "with_exploration": summarise_episodes(with_eps, radii),
        "no_exploration": summarise_episodes(none_eps, radii),
        "per_house": {
            f["house_id"]: {
                "coverage_m2": f["explore"]["true_coverage_m2"],
                "with_spl": summarise_episodes(f["episodes"], radii[:1])["by_radius"][radius_key(radii[0])]["spl"],
                "none_spl": summarise_episodes(g["episodes"], radii[:1])["by_radius"][radius_key(radii[0])]["spl"],
                "seconds": {**f["seconds"], "navigate_none": g["seconds"]["navigate"]},
            }
            for f, g in zip(with_files, none_files)
        },
    }
    write_json_atomic(out / "summary.json", summary)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("condition", "radius_m", "spl", "success_rate", "path_ratio_mean", "episodes"))
    for cond in ("no_exploration", "with_exploration"):
        s = summary[cond]
        for key, v in s["by_radius"].items():
            w.writerow((cond, key, v["spl"], v["success_rate"], v["path_ratio_mean"], s["episodes"]))
    write_text_atomic(out / "table.csv", buf.getvalue())
    return summary

