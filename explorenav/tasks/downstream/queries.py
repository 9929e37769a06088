"""The downstream query set: per test house, seeded goal poses (and navigation starts), pinned to the house files."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from explorenav.config import DEFAULT_HOUSE_ROOT
from explorenav.constants import AGENT_RADIUS_M
from explorenav.errors import ExploreNavError
from explorenav.io import canonical_json, file_sha256, write_json_atomic
from explorenav.sim.collision import sample_free_pose


QUERIES_SCHEMA = "explorenav.downstream_queries"
QUERIES_VERSION = 1
DEFAULT_QUERIES_FILE = Path("data/episodes/test_downstream.json")
DEFAULT_TEST_HOUSES = Path(DEFAULT_HOUSE_ROOT) / "test"
# --split train: the training houses with their own query set, to choose a method without the test houses
TRAIN_QUERIES_FILE = Path("data/episodes/train_downstream.json")
TRAIN_HOUSES = Path(DEFAULT_HOUSE_ROOT) / "train"
QUERIES_PER_HOUSE = 50
MIN_GEODESIC_M = 1.0  # navigation starts at least this far (true geodesic) from the goal
DOOR_MODE = "open"


def _sample_pose(rng: np.random.Generator, spec, cells: np.ndarray, collider) -> list[float]:
    """The env's start sampler (sim.collision.sample_free_pose), rounded to the 6 decimals the set stores."""
    pose = sample_free_pose(rng, spec, cells, collider, tries=1000)
    if pose is None:
        raise ExploreNavError("found no collision-free pose in 1000 draws")
    return [round(v, 6) for v in pose]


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


def house_entries(queries_file: Path, house_dir: Path, houses: int | None, queries: int | None, door_mode: str, console=None) -> list[dict]:
    qset = ensure_query_set(Path(queries_file), Path(house_dir), console)
    if qset["door_mode"] != door_mode:
        raise ExploreNavError(f"{queries_file}: the query set was made with door mode {qset['door_mode']!r}, not {door_mode!r}")
    return select_queries(qset, houses, queries)


def queries_digest(entry: dict) -> str:
    """Fingerprint of one house's (selected) queries and exploration start: results are reused only if it matches."""
    keep = {k: entry[k] for k in ("house_sha256", "explore_start", "explore_seed", "queries")}
    return hashlib.sha256(canonical_json(keep).encode()).hexdigest()[:16]
