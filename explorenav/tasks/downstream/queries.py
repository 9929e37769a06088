"""The downstream query set: per test house, seeded goal poses (and navigation starts), pinned to the house files."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from explorenav.config import DEFAULT_HOUSE_ROOT
from explorenav.constants import AGENT_RADIUS_M
from explorenav.errors import ExploreNavError
from explorenav.houses.schema import house_files, load_house
from explorenav.houses.world import World
from explorenav.io import canonical_json, file_sha256, write_json_atomic
from explorenav.mapping.grid import GridSpec
from explorenav.planning.geodesic import geodesic_distance_m, inflate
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


# -- the true shortest path -----------------------------------------------------------------------
def true_traversable(world: World, radius_m: float = AGENT_RADIUS_M) -> tuple[np.ndarray, GridSpec]:
    """(traversable, spec): the world's free floor with obstacles grown by the agent's radius, 0.05 m cells."""
    raster = world.raster()
    return ~inflate(raster.occupied, raster.spec, radius_m), raster.spec


def shortest_path_m(traversable: np.ndarray, spec: GridSpec, start_xy, goal_xy) -> float:
    """l: the shared planner's geodesic distance (np.inf if unreachable)."""
    return geodesic_distance_m(traversable, spec, tuple(start_xy), tuple(goal_xy))


def _sample_pose(rng: np.random.Generator, spec, cells: np.ndarray, collider) -> list[float]:
    """The env's start sampler (sim.collision.sample_free_pose), rounded to the 6 decimals the set stores."""
    pose = sample_free_pose(rng, spec, cells, collider, tries=1000)
    if pose is None:
        raise ExploreNavError("found no collision-free pose in 1000 draws")
    return [round(v, 6) for v in pose]


def make_house_queries(house_file: Path, house_index: int, queries: int = QUERIES_PER_HOUSE, seed: int = 0, door_mode: str = DOOR_MODE) -> dict:
    """One house's exploration start and `queries` (goal pose, start pose, true geodesic l) entries."""
    from explorenav.sim.collision import Collider

    world = World.load(house_file, door_mode)
    house = world.house
    traversable, spec = true_traversable(world)
    # Where the body fits (largest region) and the inflated planning grid agrees, so every l is defined.
    rows, cols = np.nonzero(world.raster(spec).reachable() & traversable)
    if rows.size == 0:
        raise ExploreNavError(f"{house_file}: no reachable floor")
    cells = np.stack([rows, cols], axis=1)
    collider = Collider(world.collision_boxes(), AGENT_RADIUS_M)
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


def set_header(house_dir: Path, queries_per_house: int = QUERIES_PER_HOUSE, seed: int = 0, door_mode: str = DOOR_MODE) -> dict:
    """A query set's settings: with a house's file and its place in the folder, all its queries depend on."""
    return {"schema": QUERIES_SCHEMA, "version": QUERIES_VERSION, "seed": seed, "house_dir": str(house_dir), "door_mode": door_mode,
            "queries_per_house": queries_per_house, "min_geodesic_m": MIN_GEODESIC_M, "agent_radius_m": AGENT_RADIUS_M}  # fmt: skip


def _build_houses(header: dict, files: list[Path], first: int, console=None) -> list[dict]:
    """The entries of houses files[first:], each at its place in the folder (its seed stream); progress on `console`."""
    from rich.progress import track

    todo = list(enumerate(files))[first:]
    if console is not None:
        todo = track(todo, description="building the query set", console=console, transient=True)
    return [make_house_queries(p, h, header["queries_per_house"], header["seed"], header["door_mode"]) for h, p in todo]


def make_query_set(house_dir: Path, queries_per_house: int = QUERIES_PER_HOUSE, seed: int = 0, door_mode: str = DOOR_MODE, console=None) -> dict:
    """The query set of every house file in `house_dir`; the same arguments always give the same set.
    `console`: a rich console to show progress on (a house takes a few seconds)."""
    header = set_header(house_dir, queries_per_house, seed, door_mode)
    return {**header, "houses": _build_houses(header, house_files(Path(house_dir)), 0, console)}


def load_query_set(path: Path) -> dict:
    """Read and check a query set; every house must still match its recorded hash."""
    from explorenav.tasks.episodes import read_pinned_set

    return read_pinned_set(path, QUERIES_SCHEMA, QUERIES_VERSION, "downstream query set", "houses")


def ensure_query_set(path: Path = DEFAULT_QUERIES_FILE, house_dir: Path = DEFAULT_TEST_HOUSES, console=None, houses: int | None = None) -> dict:
    """Load the set at `path`, first building what it lacks of the first `houses` houses of `house_dir` (None: all),
    saying so on `console`. A house's queries depend only on the house and its place in the folder, so a set built
    for a few houses grows to more without changing the ones it has."""
    files, want = house_files(Path(house_dir)), len(_first_houses(house_dir, houses))
    qset = load_query_set(Path(path)) if Path(path).exists() else {**set_header(house_dir), "houses": []}
    have = len(qset["houses"])
    if [e["house_file"] for e in qset["houses"]] != [str(f) for f in files[:have]]:
        raise ExploreNavError(f"{path}: its houses are not the first {have} of {house_dir}; delete the set to rebuild it")
    if have < want:
        if console is not None:
            console.print(f"building the query set {path} for houses {have + 1}-{want} of {house_dir} (once, a few seconds a house)", highlight=False)
        write_json_atomic(path, {**qset, "houses": qset["houses"] + _build_houses(qset, files[:want], have, console)})
        qset = load_query_set(Path(path))
    return qset


def _first_houses(house_dir: Path, houses: int | None) -> list[Path]:
    """The first `houses` house files of `house_dir` (None: all); a one-line error if there are not that many."""
    files = house_files(Path(house_dir))
    if houses is not None and not 1 <= houses <= len(files):
        raise ExploreNavError(f"--houses must be between 1 and {len(files)} (the houses in {house_dir}), got {houses}")
    return files[:houses]


def _check_queries(queries: int | None, per_house: int) -> int:
    """How many queries per house a selection takes; a one-line error if out of range."""
    if queries is not None and not 1 <= queries <= per_house:
        raise ExploreNavError(f"--queries must be between 1 and {per_house} (queries per house in the set), got {queries}")
    return per_house if queries is None else queries


def select_queries(qset: dict, houses: int | None, queries: int | None) -> list[dict]:
    """The first `houses` houses with their first `queries` queries (None: all), each with its `source`
    (queries_source); one-line errors if out of range."""
    n_h, n_q = len(qset["houses"]), _check_queries(queries, qset["queries_per_house"])
    if houses is not None and not 1 <= houses <= n_h:
        raise ExploreNavError(f"--houses must be between 1 and {n_h} (houses in the query set), got {houses}")
    return [{**h, "queries": h["queries"][:n_q], "source": queries_source(qset, i, h["house_sha256"], n_q)} for i, h in enumerate(qset["houses"][:houses])]


def house_entries(queries_file: Path, house_dir: Path, houses: int | None, queries: int | None, door_mode: str, console=None, build: bool = True) -> list[dict]:
    """The selected houses of the query set, built first where it lacks them. build=False (a study's plan) builds
    nothing: where the set lacks a house, every entry comes without queries, with its house and `source` only."""
    if not build and not _holds(queries_file, house_dir, houses):
        return planned_entries(house_dir, houses, queries, door_mode)
    qset = ensure_query_set(Path(queries_file), Path(house_dir), console, houses)
    if qset["door_mode"] != door_mode:
        raise ExploreNavError(f"{queries_file}: the query set was made with door mode {qset['door_mode']!r}, not {door_mode!r}")
    return select_queries(qset, houses, queries)


def _holds(queries_file: Path, house_dir: Path, houses: int | None) -> bool:
    """Whether the set at `queries_file` exists and holds the first `houses` houses of `house_dir` (None: all)."""
    if not Path(queries_file).is_file():
        return False
    held = len(load_query_set(Path(queries_file))["houses"])
    return held >= (len(house_files(Path(house_dir))) if houses is None else houses)


def planned_entries(house_dir: Path, houses: int | None, queries: int | None, door_mode: str) -> list[dict]:
    """The first `houses` houses of `house_dir` as the default query set would hold them, without building it: house
    id, file, hash and `source`, but no queries (they take seconds a house to draw)."""
    header = set_header(house_dir, door_mode=door_mode)
    n_q = _check_queries(queries, header["queries_per_house"])
    entries = []
    for i, f in enumerate(_first_houses(house_dir, houses)):
        sha = file_sha256(f)
        entries.append({"house_id": load_house(f).id, "house_file": str(f), "house_sha256": sha, "source": queries_source(header, i, sha, n_q)})
    return entries


SOURCE_KEYS = ("schema", "version", "seed", "door_mode", "queries_per_house", "min_geodesic_m", "agent_radius_m")


def queries_source(header: dict, index: int, house_sha256: str, queries: int) -> str:
    """Where a house's selected queries come from: the set's settings, the house file's hash, its place in the folder
    and how many are taken. make_house_queries draws the same queries from the same source, so a result recording
    its source can be checked without the set (a fresh clone has none: it takes seconds a house to build)."""
    keep = {"set": {k: header[k] for k in SOURCE_KEYS}, "index": index, "house_sha256": house_sha256, "queries": queries}
    return hashlib.sha256(canonical_json(keep).encode()).hexdigest()[:16]


def queries_digest(entry: dict) -> str:
    """Fingerprint of one house's (selected) queries and exploration start: results are reused only if it matches."""
    keep = {k: entry[k] for k in ("house_sha256", "explore_start", "explore_seed", "queries")}
    return hashlib.sha256(canonical_json(keep).encode()).hexdigest()[:16]
