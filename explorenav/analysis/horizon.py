"""Where an explorer's coverage stops growing over an episode, and why (`explorenav probe horizon`).

Read from evaluation results folders (explorenav.tasks.evaluate: OUT/eta_E/runR/epNNN.json, per-step
true coverage, cumulative collisions and the true trajectory), each episode on the rooms of its house file.
Steps 1..T are cut into windows of W steps (the last one shorter when W does not divide T); window w holds
steps (a, b] with a = w·W, b = min(a + W, T), and the trajectory point of step t is the pose after it
(point 0 is the start pose). Per window, as means over the episodes:

  coverage_gain_m2     true coverage at b minus at a; coverage_share_of_final: coverage at b / at T
  distance_m           path length of the points a..b; collisions: bumps in steps a+1..b
  rooms_entered        distinct rooms the points 0..b lie in (a point's room: point in the room's polygon)
  start_room_share     share of the window's steps in the start room (the room of point 0)
  seen_room_share      ... in rooms first entered before the window (the start room included)
  new_room_share       ... in rooms first entered in the window (seen + new = 1)
  room_return_share    ... in a room the agent had entered, left and come back to
  cell_seen_share      ... whose cell_m grid cell was visited at an earlier step (standing still counts)
  cell_return_share    ... whose cell was visited before, and left since (a return to it)
  new_cells            cells first visited in the window

Per agent also: the step by which 50% and 90% of the episode's final coverage were reached (median and
quartiles over episodes), rooms entered by T and the share of the house's rooms (and of their floor area)
never entered, and per house (for pairing agents house by house) means over that house's starts.

A point in no room polygon (the polygons follow the walls' centre lines, so only a point on a wall line)
keeps the room of the point before it; `outside_rooms_share` says how many there were. An episode's
house file is HOUSE_DIR/ID.json or HOUSE_DIR/*/ID.json whose SHA-256 makes the episode's fingerprint
(explorenav.tasks.results.episode_digest): the very house it was played in; an episode without a
fingerprint takes the first such file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from explorenav.errors import ExploreNavError

WINDOW_STEPS = 100
CELL_M = 0.5
FRACTIONS = (0.5, 0.9)
EPISODE_KEYS = ("house_id", "true_coverage_m2", "collisions", "trajectory")


@dataclass(frozen=True)
class Rooms:
    """A house's room polygons: id, type and area of each, and the file they came from."""

    file: str
    polygons: tuple[np.ndarray, ...]
    areas_m2: np.ndarray
    types: tuple[str, ...]


@dataclass
class Episodes:
    """One results folder's episodes, stacked: (E, T+1) arrays and each episode's house."""

    folder: Path
    agent: str
    paths: list[str]
    house_ids: list[str]
    coverage: np.ndarray  # (E, T+1) m², true map
    collisions: np.ndarray  # (E, T+1) cumulative
    xy: np.ndarray  # (E, T+1, 2) m, true positions
    records: list[dict]  # index, start_pose, fingerprint of each episode (to find its house file)

    @property
    def steps(self) -> int:
        return self.coverage.shape[1] - 1


def episode_paths(folder: Path, eta: float = 0.0, runs: tuple[int, ...] = ()) -> list[Path]:
    """The episode files at noise `eta`, of every run or of `runs` only."""
    patterns = [f"eta_{eta:.2f}/run{r}/ep*.json" for r in runs] if runs else [f"eta_{eta:.2f}/run*/ep*.json"]
    return sorted(p for pattern in patterns for p in Path(folder).glob(pattern))


def _replay_hint(folder: Path, eta: float) -> str:
    """For a results folder that has its summary but not its episodes (they are not shipped): the `explorenav
    eval` command that plays them again, into a folder of their own (eval counts the summary's folder done)."""
    try:
        s = json.loads((folder / "summary.json").read_text())
        task, agent, steps, runs, episodes = s["task"], s["agent"], int(s["steps"]), int(s["runs"]), int(s["episodes"])
    except (OSError, ValueError, KeyError, TypeError):
        return ""
    split = " --split train" if folder.parent.name.endswith("_train") else ""  # results/TASK_train/: eval --split train
    noise = f" --noise {eta:g}" if task == "noise" else ""
    out = Path("runs/probe_inputs") / folder.parent.name / folder.name
    return (f"; its summary is here but episode files are not shipped: play them again with `explorenav eval --task {task}"
            f" --agent {agent} --steps {steps} --runs {runs} --episodes {episodes}{noise}{split} --out {out}` (the same seeds give the same episodes)")


def load_episodes(folder: str | Path, eta: float = 0.0, runs: tuple[int, ...] = ()) -> Episodes:
    """Every episode file of `folder` at noise `eta` (of every run, or of `runs`); a one-line error on anything unreadable."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ExploreNavError(f"{folder}: no such results folder")
    paths = episode_paths(folder, eta, runs)
    if not paths:
        where = f"eta_{eta:.2f}/run{'{' + ','.join(map(str, runs)) + '}' if runs else '*'}/ep*.json"
        raise ExploreNavError(f"{folder}: no episode files ({where}; an `explorenav eval` results folder)" + _replay_hint(folder, eta))
    cov, coll, xy, houses, records, agents = [], [], [], [], [], set()
    for p in paths:
        try:
            ep = json.loads(p.read_text())
        except (OSError, ValueError) as err:
            raise ExploreNavError(f"{p}: cannot read episode file ({err.__class__.__name__})") from None
        missing = [k for k in EPISODE_KEYS if not isinstance(ep, dict) or k not in ep]
        if missing:
            raise ExploreNavError(f"{p}: not an episode file (no {', '.join(missing)})")
        try:
            c = np.asarray(ep["true_coverage_m2"], dtype=np.float64)
            b = np.asarray(ep["collisions"], dtype=np.float64)
            t = np.asarray(ep["trajectory"], dtype=np.float64)
        except (TypeError, ValueError):
            raise ExploreNavError(f"{p}: coverage, collisions and trajectory must be numbers") from None
        if c.ndim != 1 or len(c) < 2 or b.shape != c.shape or t.ndim != 2 or t.shape[0] != len(c) or t.shape[1] < 2:
            raise ExploreNavError(f"{p}: true_coverage_m2, collisions and trajectory must have one entry per step and the start ({len(c)}, {len(b)}, {len(t)})")
        if cov and len(c) != len(cov[0]):
            raise ExploreNavError(f"{p}: {len(c) - 1} steps, but {paths[0]} has {len(cov[0]) - 1}: one folder's episodes must have the same length")
        cov.append(c)
        coll.append(b)
        xy.append(t[:, :2])
        houses.append(str(ep["house_id"]))
        records.append({k: ep.get(k) for k in ("index", "start_pose", "fingerprint")})
        agents.add(str(ep.get("agent", "")))
    agent = ""
    summary = folder / "summary.json"
    if summary.is_file():
        try:
            agent = str(json.loads(summary.read_text()).get("agent", ""))
        except (OSError, ValueError, AttributeError):
            agent = ""
    if not agent:
        agent = ", ".join(sorted(a for a in agents if a))
    return Episodes(folder, agent, [str(p) for p in paths], houses, np.stack(cov), np.stack(coll), np.stack(xy), records)


def house_candidates(house_dir: Path, house_id: str) -> list[Path]:
    house_dir = Path(house_dir)
    return [p for p in [house_dir / f"{house_id}.json", *sorted(house_dir.glob(f"*/{house_id}.json"))] if p.is_file()]


def find_house_file(house_dir: Path, house_id: str, record: dict, where: str) -> Path:
    """The house file episode `record` was played in (the fingerprint's episode digest), else a one-line error."""
    from explorenav.io import file_sha256
    from explorenav.tasks.results import episode_digest

    found = house_candidates(house_dir, house_id)
    if not found:
        raise ExploreNavError(f"{where}: house {house_id} has no house file {house_dir}/{house_id}.json or {house_dir}/*/{house_id}.json (--house-dir)")
    digest = (record.get("fingerprint") or {}).get("episode") if isinstance(record.get("fingerprint"), dict) else None
    if digest is None or record.get("index") is None or record.get("start_pose") is None:
        return found[0]
    for path in found:
        ep = {"house_sha256": file_sha256(path), "start_pose": record["start_pose"], "index": record["index"]}
        if episode_digest(ep) == digest:
            return path
    raise ExploreNavError(f"{where}: none of {', '.join(map(str, found))} is the house file the episode was played in (edited or regenerated since)")


def load_rooms(path: Path) -> Rooms:
    from explorenav.houses.schema import load_house

    house = load_house(path)
    polys = tuple(np.asarray(r.polygon, dtype=np.float64) for r in house.rooms)
    areas = np.array([0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1))) for p in polys])
    return Rooms(str(path), polys, areas, tuple(str(r.type) for r in house.rooms))


def room_of_points(rooms: Rooms, xy: np.ndarray) -> np.ndarray:
    """(E, T+1) room index of each point (first polygon that holds it), -1 in none."""
    from matplotlib.path import Path as MplPath

    flat = xy.reshape(-1, 2)
    out = np.full(len(flat), -1, dtype=np.int64)
    for i, poly in enumerate(rooms.polygons):
        inside = MplPath(poly).contains_points(flat)
        out[(out < 0) & inside] = i
    return out.reshape(xy.shape[:2])


def fill_rooms(room: np.ndarray) -> np.ndarray:
    """A point in no room takes the room of the point before it (the first assigned one at the start)."""
    E, n = room.shape
    idx = np.where(room >= 0, np.arange(n), 0)
    idx = np.maximum.accumulate(idx, axis=1)
    filled = room[np.arange(E)[:, None], idx]
    first = np.argmax(room >= 0, axis=1)  # episodes whose start is outside every room: back-fill to the first
    lead = (np.arange(n)[None, :] < first[:, None]) & (filled < 0)
    return np.where(lead, room[np.arange(E), first][:, None], filled)


def first_seen(keys: np.ndarray) -> np.ndarray:
    """(E, n) for each step: the step at which its key (room, cell) first occurred in the episode."""
    E, n = keys.shape
    flat = (np.arange(E)[:, None] * (keys.max() + 1) + keys).ravel()
    _, index, inverse = np.unique(flat, return_index=True, return_inverse=True)
    return (index[inverse].reshape(E, n) - np.arange(E)[:, None] * n).astype(np.int64)


def runs(keys: np.ndarray) -> np.ndarray:
    """(E, n) the number of the stay each step belongs to (a new stay whenever the key changes)."""
    change = np.concatenate([np.zeros((keys.shape[0], 1), dtype=np.int64), (keys[:, 1:] != keys[:, :-1]).astype(np.int64)], axis=1)
    return np.cumsum(change, axis=1)


def cells(xy: np.ndarray, cell_m: float) -> np.ndarray:
    ij = np.floor(xy / cell_m).astype(np.int64)
    ij -= ij.reshape(-1, 2).min(axis=0)
    return ij[..., 0] * (ij[..., 1].max() + 1) + ij[..., 1]


def window_edges(steps: int, window: int) -> list[tuple[int, int]]:
    return [(a, min(a + window, steps)) for a in range(0, steps, window)]


def quartiles(values: np.ndarray) -> dict:
    q = np.percentile(values, [25, 50, 75])
    return {"median": round(float(q[1]), 3), "q25": round(float(q[0]), 3), "q75": round(float(q[2]), 3)}


def step_reaching(coverage: np.ndarray, fraction: float) -> np.ndarray:
    """(E,) the first step whose coverage is at least `fraction` of the episode's final coverage."""
    return np.argmax(coverage >= fraction * coverage[:, -1:] - 1e-9, axis=1)


def _r(x, nd: int = 4) -> float:
    return round(float(x), nd)


def _step_arrays(eps: Episodes, rooms_of: dict[str, Rooms], cell_m: float) -> dict[str, np.ndarray]:
    """Per-step (E, T + 1) arrays of the episodes: the room and 0.5 m cell of each step, whether it is new,
    seen before or a return after leaving, the start room, and the distance of each step (m)."""
    E, T = eps.coverage.shape[0], eps.steps
    raw = np.full((E, T + 1), -1, dtype=np.int64)
    for hid in sorted(set(eps.house_ids)):
        sel = np.array([h == hid for h in eps.house_ids])
        raw[sel] = room_of_points(rooms_of[hid], eps.xy[sel])
    never_in = np.flatnonzero((raw < 0).all(axis=1))
    if len(never_in):
        i = int(never_in[0])
        raise ExploreNavError(f"{eps.paths[i]}: the trajectory lies in no room of {rooms_of[eps.house_ids[i]].file} (the wrong house file?)")
    room = fill_rooms(raw)
    steps_t = np.arange(T + 1)[None, :]
    room_first = first_seen(room)  # step each step's room was first entered
    cell = cells(eps.xy, cell_m)
    cell_first = first_seen(cell)
    return {
        "raw": raw, "room": room, "room_first": room_first,
        "room_return": runs(room) != np.take_along_axis(runs(room), room_first, axis=1),
        "start_room": room == room[:, :1],
        "cell_seen": cell_first < steps_t,
        "cell_return": runs(cell) != np.take_along_axis(runs(cell), cell_first, axis=1),
        "new_cell": cell_first == steps_t,
        "new_room_step": room_first == steps_t,  # the step a room is first entered
        "seg_m": np.concatenate([np.zeros((E, 1)), np.linalg.norm(np.diff(eps.xy, axis=1), axis=2)], axis=1),
    }  # fmt: skip


def _window_rows(eps: Episodes, a: dict[str, np.ndarray], window: int) -> list[dict]:
    """One row per window of `window` steps: means over episodes of what happened in it."""
    final = eps.coverage[:, -1]
    rows = []
    for lo, hi in window_edges(eps.steps, window):
        s = slice(lo + 1, hi + 1)
        rows.append({
            "start": lo, "end": hi,
            "coverage_gain_m2": _r(np.mean(eps.coverage[:, hi] - eps.coverage[:, lo]), 3),
            "coverage_m2": _r(np.mean(eps.coverage[:, hi]), 3),
            "coverage_share_of_final": _r(np.mean(eps.coverage[:, hi] / np.maximum(final, 1e-9))),
            "distance_m": _r(np.mean(a["seg_m"][:, s].sum(axis=1)), 3),
            "collisions": _r(np.mean(eps.collisions[:, hi] - eps.collisions[:, lo]), 3),
            "rooms_entered": _r(np.mean(a["new_room_step"][:, : hi + 1].sum(axis=1)), 3),
            "start_room_share": _r(np.mean(a["start_room"][:, s])),
            "seen_room_share": _r(np.mean(a["room_first"][:, s] <= lo)),
            "new_room_share": _r(np.mean(a["room_first"][:, s] > lo)),
            "room_return_share": _r(np.mean(a["room_return"][:, s])),
            "cell_seen_share": _r(np.mean(a["cell_seen"][:, s])),
            "cell_return_share": _r(np.mean(a["cell_return"][:, s])),
            "new_cells": _r(np.mean(a["new_cell"][:, s].sum(axis=1)), 2),
        })  # fmt: skip
    return rows


def analyse(eps: Episodes, rooms_of: dict[str, Rooms], window: int = WINDOW_STEPS, cell_m: float = CELL_M) -> dict:
    """The report of one results folder (the module docstring says what each number is)."""
    E, T = eps.coverage.shape[0], eps.steps
    a = _step_arrays(eps, rooms_of, cell_m)
    room, start_room = a["room"], a["start_room"]
    n_rooms = np.array([len(rooms_of[h].polygons) for h in eps.house_ids])
    final = eps.coverage[:, -1]
    entered = a["new_room_step"].sum(axis=1)
    entered_mask = np.zeros((E, n_rooms.max()), dtype=bool)
    entered_mask[np.repeat(np.arange(E), T + 1), room.ravel()] = True
    area = np.zeros_like(entered_mask, dtype=np.float64)
    for i, h in enumerate(eps.house_ids):
        area[i, : n_rooms[i]] = rooms_of[h].areas_m2
    never_area = (area * ~entered_mask).sum(axis=1) / area.sum(axis=1)
    never = 1.0 - entered / n_rooms
    reach = {f"{int(f * 100)}": step_reaching(eps.coverage, f) for f in FRACTIONS}
    half = T // 2

    per_house = {}
    for hid in sorted(set(eps.house_ids)):
        sel = np.array([h == hid for h in eps.house_ids])
        per_house[hid] = {
            "episodes": int(sel.sum()),
            "rooms": int(n_rooms[sel][0]),
            "final_coverage_m2": _r(final[sel].mean(), 3),
            f"coverage_gain_after_{half}_m2": _r((final[sel] - eps.coverage[sel, half]).mean(), 3),
            "rooms_entered": _r(entered[sel].mean(), 3),
            "rooms_never_entered_share": _r(never[sel].mean()),
            "start_room_share": _r(start_room[sel, 1:].mean()),
            "step_to_90": _r(np.median(reach["90"][sel]), 1),
        }
    return {
        "results": str(eps.folder),
        "agent": eps.agent,
        "episodes": E,
        "houses": len(per_house),
        "steps": T,
        "final_coverage_m2": {"mean": _r(final.mean(), 3), **quartiles(final)},
        "step_to_share_of_final": {k: quartiles(v) for k, v in reach.items()},
        "rooms_in_house_mean": _r(n_rooms.mean(), 3),
        "rooms_entered": {"mean": _r(entered.mean(), 3), **quartiles(entered)},
        "rooms_never_entered_share": {"mean": _r(never.mean()), **quartiles(never)},
        "rooms_never_entered_area_share": {"mean": _r(never_area.mean()), **quartiles(never_area)},
        "episodes_every_room_entered": int((entered == n_rooms).sum()),
        "start_room_share": _r(start_room[:, 1:].mean()),
        "outside_rooms_share": _r((a["raw"][:, 1:] < 0).mean()),
        "windows": _window_rows(eps, a, window),
        "per_house": per_house,
    }


def horizon_report(folders: list[str | Path], house_dir: str | Path = "data/houses", window: int = WINDOW_STEPS,
                   cell_m: float = CELL_M, eta: float = 0.0, runs: tuple[int, ...] = ()) -> dict:  # fmt: skip
    """The report of every folder, on the episodes of `runs` (empty: every run); every folder is read and checked
    first, so bad input fails before anything is computed."""
    if window < 1:
        raise ExploreNavError(f"window must be at least 1 step, got {window}")
    if not cell_m > 0:
        raise ExploreNavError(f"cell size must be positive, got {cell_m}")
    all_eps = [load_episodes(f, eta, runs) for f in folders]
    house_dir = Path(house_dir)
    cache: dict[Path, Rooms] = {}
    rooms_per_folder = []
    for eps in all_eps:
        rooms_of: dict[str, Rooms] = {}
        for hid, rec, path in zip(eps.house_ids, eps.records, eps.paths):
            file = find_house_file(house_dir, hid, rec, path)
            if file not in cache:
                cache[file] = load_rooms(file)
            if hid in rooms_of and rooms_of[hid].file != str(file):
                raise ExploreNavError(f"{path}: house {hid} was played from two house files in one folder ({rooms_of[hid].file}, {file})")
            rooms_of[hid] = cache[file]
        rooms_per_folder.append(rooms_of)
    return {
        "window_steps": window,
        "cell_m": cell_m,
        "noise_eta": eta,
        "runs": list(runs),  # empty: every run
        "house_dir": str(house_dir),
        "agents": [analyse(eps, rooms_of, window, cell_m) for eps, rooms_of in zip(all_eps, rooms_per_folder)],
    }
