"""Replay demos in ExploreNav-v0 and store what behavioural cloning needs (the dataset of explorenav.demos.dataset).

Each demo is re-simulated from its start pose in the real environment
(odometry noise 0, the door mode the demo was made in), and for every step the
policy inputs of the observation BEFORE the action (rgb, coarse_map, fine_map,
bump) are stored with the demonstrated action, the true pose and the true
coverage. Every replayed true pose is compared with the demo's recorded pose:
a demo whose replay strays more than `tolerance_m` (position) or
`tolerance_rad` (heading) is dropped and reported with the step where it
diverged (EmbodiedQA's original pipeline never checked this). Oracle and
recorded demos replay bit-exactly; the tolerances are for imported data.

Output is atomic: everything is written into a hidden temporary folder beside
`out_dir`, index.json last, and the folder is renamed to `out_dir` only when
the replay has finished; an interrupted replay leaves no dataset (at worst a
`.NAME.partial-*` folder, never an index that names missing chunks).
"""

from __future__ import annotations

import math
import os
import shutil
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Callable

import numpy as np

from explorenav.demos.dataset import DATASET_SCHEMA, DATASET_VERSION, INDEX_FILE, split_of
from explorenav.demos.schema import house_index, pose_error, read_demo_lines
from explorenav.errors import ExploreNavError
from explorenav.io import remove_dead_partials, write_json_atomic
from explorenav.procs import gather
from explorenav.sim.actions import NUM_ACTIONS, action_from_name

CHUNK_STEPS = 100
JOB_DEMOS = 8
COVERAGE_AT = (100, 250, 500, 1000)
DEFAULT_TOLERANCE_M = 0.01
DEFAULT_TOLERANCE_RAD = math.radians(1.0)

ProgressFn = Callable[[int, int], None]

_ENV: dict = {}  # per process: the env of the house being replayed


def _env(house_file: str, door_mode: str, max_steps: int):
    from explorenav.env.explore_env import ExploreNavEnv

    key = (house_file, door_mode)
    env = _ENV.get(key)
    if env is None or env.config.max_steps < max_steps:
        for e in _ENV.values():
            e.close()
        _ENV.clear()
        env = _ENV[key] = ExploreNavEnv(houses=(house_file,), door_mode=door_mode, noise_eta=0.0, max_steps=max(max_steps, 1))
    return env


def _write_chunk(path: Path, buf: dict[str, list]) -> None:
    np.savez_compressed(
        path,
        rgb=np.stack(buf["rgb"]),
        coarse_map=np.stack(buf["coarse_map"]),
        fine_map=np.stack(buf["fine_map"]),
        bump=np.asarray(buf["bump"], np.uint8),
        action=np.asarray(buf["action"], np.uint8),
        pose=np.asarray(buf["pose"], np.float64),
        true_coverage_m2=np.asarray(buf["true_coverage_m2"], np.float32),
    )


def replay_one(demo: dict, house_file: str, root: Path, demo_id: str, tolerance_m: float, tolerance_rad: float, chunk_steps: int = CHUNK_STEPS,
               door_mode: str | None = None) -> dict:
    """Replay one demo (a JSON dict in our schema) into root/chunks/demo_id/; returns its index entry or {"dropped": reason}.
    `door_mode` replaces the demo's own (its meta's, else open): passable draws door panels the demo walked through."""
    actions = [int(action_from_name(a)) for a in demo["actions"]]
    poses = demo["poses"]
    door_mode = door_mode or str(demo.get("meta", {}).get("door_mode", "open"))
    try:
        env = _env(house_file, door_mode, len(actions))
    except ExploreNavError as err:
        return {"dropped": f"cannot set up the environment: {err}"}
    try:
        obs, info = env.reset(seed=0, options={"house": house_file, "start_pose": tuple(demo["start_pose"])})
    except ExploreNavError as err:
        return {"dropped": f"start pose not usable: {err}"}
    rel_dir = Path("chunks") / demo_id
    out_dir = root / rel_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = ("rgb", "coarse_map", "fine_map", "bump", "action", "pose", "true_coverage_m2")
    buf: dict[str, list] = {k: [] for k in keys}
    chunks: list[str] = []
    counts = np.zeros(NUM_ACTIONS, np.int64)
    coverage_at: dict[str, float] = {}
    worst_m = worst_rad = 0.0
    for t, a in enumerate(actions):
        buf["rgb"].append(obs["rgb"])
        buf["coarse_map"].append(obs["coarse_map"])
        buf["fine_map"].append(obs["fine_map"])
        buf["bump"].append(int(obs["bump"][0] > 0.5))
        buf["action"].append(a)
        buf["pose"].append(info["pose"])
        buf["true_coverage_m2"].append(info["true_coverage_m2"])
        counts[a] += 1
        obs, _, _, _, info = env.step(a)
        err_m, err_rad = pose_error(info["pose"], poses[t + 1])
        worst_m, worst_rad = max(worst_m, err_m), max(worst_rad, err_rad)
        if err_m > tolerance_m or err_rad > tolerance_rad:
            shutil.rmtree(out_dir, ignore_errors=True)
            return {"dropped": f"replay diverged at step {t + 1}: {err_m:.4f} m / {math.degrees(err_rad):.2f}° from the recorded pose (tolerance {tolerance_m} m / {math.degrees(tolerance_rad):.2f}°)"}
        if t + 1 in COVERAGE_AT:
            coverage_at[str(t + 1)] = round(float(info["true_coverage_m2"]), 4)
        if len(buf["action"]) == chunk_steps or t == len(actions) - 1:
            name = f"{len(chunks):03d}.npz"
            _write_chunk(out_dir / name, buf)
            chunks.append(str(rel_dir / name))
            buf = {k: [] for k in keys}
    return {
        "length": len(actions),
        "chunks": chunks,
        "final_pose": list(info["pose"]),
        "collisions": int(info["collisions"]),
        "true_coverage_m2": {"final": round(float(info["true_coverage_m2"]), 4), "at": coverage_at},
        "max_divergence_m": worst_m,
        "max_divergence_rad": worst_rad,
        "action_counts": counts.tolist(),
        "door_mode": door_mode,
    }


def _job(items: list[tuple[str, dict]], house_file: str, root: str, tolerance_m: float, tolerance_rad: float, chunk_steps: int,
         door_mode: str | None) -> list[tuple[str, dict]]:
    return [(demo_id, replay_one(d, house_file, Path(root), demo_id, tolerance_m, tolerance_rad, chunk_steps, door_mode)) for demo_id, d in items]


def _job_of(job: tuple) -> dict[str, dict]:
    """`_job` on one tuple of its arguments (what procs.run_each hands a worker)."""
    return _job(*job)


def _image_size(chunk: Path) -> int:
    with np.load(chunk) as z:
        return int(z["rgb"].shape[1])


def _dir_size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def _check_replay_options(out_dir: Path, tolerance_m: float, tolerance_rad: float, val_fraction: float, chunk_steps: int, door_mode: str | None,
                          overwrite: bool) -> None:  # fmt: skip
    if tolerance_m < 0 or tolerance_rad < 0:
        raise ExploreNavError(f"tolerances must be >= 0, got {tolerance_m} m / {tolerance_rad} rad")
    if not 0.0 <= val_fraction < 1.0:
        raise ExploreNavError(f"val_fraction must be in [0, 1), got {val_fraction}")
    if chunk_steps < 1:
        raise ExploreNavError(f"chunk_steps must be at least 1, got {chunk_steps}")
    if door_mode not in (None, "open", "passable", "closed"):
        raise ExploreNavError(f"door_mode must be open, passable or closed, got {door_mode!r}")
    if out_dir.exists() and not overwrite:
        raise ExploreNavError(f"{out_dir}: already exists; delete it or choose another output folder")
    if out_dir.exists() and not (out_dir / INDEX_FILE).is_file() and any(out_dir.iterdir()):
        raise ExploreNavError(f"{out_dir}: exists and is not a demo dataset; refusing to replace it")


def _sort_demos(lines: list, house_dir: str | Path) -> tuple[list[dict], dict[str, list[tuple[str, dict]]], dict[str, dict]]:
    """(dropped, by_house, meta_of): the demos whose house is unknown or changed since (SHA-256), the rest as
    (demo id, demo) by house file, and every demo's index entry fields by its id (d00000, ...)."""
    from explorenav.io import file_sha256

    houses = house_index(house_dir)
    sha = {hid: file_sha256(p) for hid, p in houses.items()}
    dropped: list[dict] = []
    by_house: dict[str, list[tuple[str, dict]]] = {}
    meta_of: dict[str, dict] = {}
    for i, (lineno, demo) in enumerate(lines):
        demo_id = f"d{i:05d}"
        meta_of[demo_id] = {"id": demo_id, "index": i, "line": lineno, "key": demo.key(), "house_id": demo.house_id, "source": demo.source}
        if demo.house_id not in houses:
            dropped.append({"index": i, "line": lineno, "house_id": demo.house_id, "reason": f"unknown house {demo.house_id!r} (not in {house_dir})"})
        elif sha[demo.house_id] != demo.house_sha256:
            dropped.append({"index": i, "line": lineno, "house_id": demo.house_id, "reason": f"house {demo.house_id!r} changed since the demo was made (SHA-256 differs)"})
        else:
            by_house.setdefault(str(houses[demo.house_id]), []).append((demo_id, demo.to_json_dict()))
    return dropped, by_house, meta_of


def _dataset_stats(entries: list[dict], folder: Path) -> dict:
    """The index's "stats": demos, steps, per split, the folder's size and bytes per step, the mean final coverage."""
    size = _dir_size(folder)
    steps = sum(e["length"] for e in entries)
    splits = Counter(e["split"] for e in entries)
    return {
        "demos": len(entries),
        "steps": steps,
        "splits": {s: {"demos": splits.get(s, 0), "steps": sum(e["length"] for e in entries if e["split"] == s)} for s in ("train", "val")},
        "size_bytes": size,
        "bytes_per_step": round(size / steps, 1),
        "mean_true_coverage_m2_final": round(float(np.mean([e["true_coverage_m2"]["final"] for e in entries])), 3),
    }


def _swap_in(tmp: Path, out_dir: Path) -> None:
    """Rename the finished folder to `out_dir`; over an old dataset: swap the old one out, the new one in, then delete the old."""
    if out_dir.exists():
        old = out_dir.parent / f".{out_dir.name}.old-{uuid.uuid4().hex[:8]}"
        os.rename(out_dir, old)
        os.rename(tmp, out_dir)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, out_dir)


def _replay_by_house(by_house: dict[str, list[tuple[str, dict]]], args: tuple, workers: int, progress: ProgressFn | None, done: int,
                     total: int) -> dict[str, dict]:  # fmt: skip
    """Every demo of `by_house` replayed (`_job`, its other arguments `args`), up to JOB_DEMOS a job: {demo id: its
    index entry, or {"dropped": why}}. `progress(done, total)` as jobs finish, `done` counting from the demos dropped before."""
    jobs = [(items[k : k + JOB_DEMOS], house, *args) for house, items in by_house.items() for k in range(0, len(items), JOB_DEMOS)]
    if progress:
        progress(done, total)
    return gather(_job_of, jobs, workers if len(jobs) > 1 else 1, lambda job: len(job[0]), progress, done, total)


def _kept_entries(results: dict[str, dict], meta_of: dict[str, dict], dropped: list[dict], split_seed: int, val_fraction: float) -> list[dict]:
    """The index entries of the replayed demos, in id order, each with its split; the others are added to
    `dropped` (which ends sorted by line index)."""
    entries = []
    for demo_id in sorted(results):
        r, m = results[demo_id], meta_of[demo_id]
        if "dropped" in r:
            dropped.append({"index": m["index"], "line": m["line"], "house_id": m["house_id"], "reason": r["dropped"]})
            continue
        entries.append({**m, **r, "split": split_of(m["key"], split_seed, val_fraction)})
    dropped.sort(key=lambda d: d["index"])
    return entries


def _index(demo_file: Path, house_dir: str | Path, folder: Path, entries: list[dict], dropped: list[dict], stats: dict, chunk_steps: int,
           val_fraction: float, split_seed: int, tolerance_m: float, tolerance_rad: float, door_mode: str | None) -> dict:  # fmt: skip
    """The dataset's index.json: what was replayed from what, with which settings, each kept demo's entry and the dropped ones."""
    from explorenav.io import file_sha256

    return {
        "schema": DATASET_SCHEMA,
        "version": DATASET_VERSION,
        "chunk_steps": chunk_steps,
        "image_size": _image_size(folder / entries[0]["chunks"][0]) if entries[0]["chunks"] else None,
        "demo_file": str(demo_file),
        "demo_file_sha256": file_sha256(demo_file),
        "house_dir": str(house_dir),
        "val_fraction": val_fraction,
        "split_seed": split_seed,
        "tolerance_m": tolerance_m,
        "tolerance_rad": tolerance_rad,
        "door_mode": door_mode,
        "demos": entries,
        "dropped": dropped,
        "stats": stats,
    }


def replay_demos(
    demo_file: str | Path,
    house_dir: str | Path,
    out_dir: str | Path,
    workers: int = 2,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
    progress: ProgressFn | None = None,
    tolerance_rad: float = DEFAULT_TOLERANCE_RAD,
    val_fraction: float = 0.1,
    split_seed: int = 0,
    limit: int | None = None,
    overwrite: bool = False,
    chunk_steps: int = CHUNK_STEPS,
    door_mode: str | None = None,
) -> dict:
    """Replay every demo of `demo_file` (the first `limit` only, if given) into the dataset folder `out_dir`.

    Returns the report: {"demo_file", "out", "demos", "kept", "dropped": [{"index",
    "line", "house_id", "reason"}], "splits", "steps", "size_bytes",
    "bytes_per_step", "seconds", "workers", "max_divergence_m"}. `door_mode` (open, passable, closed)
    replays every demo with it instead of its own; the index records it.
    """
    t0 = time.perf_counter()
    demo_file, out_dir = Path(demo_file), Path(out_dir)
    _check_replay_options(out_dir, tolerance_m, tolerance_rad, val_fraction, chunk_steps, door_mode, overwrite)
    lines = read_demo_lines(demo_file)
    if limit is not None:
        lines = lines[:limit]
    dropped, by_house, meta_of = _sort_demos(lines, house_dir)
    remove_dead_partials(out_dir.parent, out_dir.name)  # a killed replay's half-written folder
    tmp = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    try:
        args = (str(tmp), tolerance_m, tolerance_rad, chunk_steps, door_mode)
        results = _replay_by_house(by_house, args, workers, progress, len(dropped), len(lines))
        entries = _kept_entries(results, meta_of, dropped, split_seed, val_fraction)
        if not entries:
            raise ExploreNavError(f"{demo_file}: no demo could be replayed ({len(dropped)} dropped; first: {dropped[0]['reason'] if dropped else 'none'})")
        stats = _dataset_stats(entries, tmp)
        index = _index(demo_file, house_dir, tmp, entries, dropped, stats, chunk_steps, val_fraction, split_seed, tolerance_m, tolerance_rad, door_mode)
        write_json_atomic(tmp / INDEX_FILE, index)
        _swap_in(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {
        "demo_file": str(demo_file),
        "out": str(out_dir),
        "demos": len(lines),
        "kept": len(entries),
        "dropped": dropped,
        "splits": stats["splits"],
        "steps": stats["steps"],
        "size_bytes": stats["size_bytes"],
        "bytes_per_step": stats["bytes_per_step"],
        "seconds": round(time.perf_counter() - t0, 2),
        "workers": workers,
        "max_divergence_m": max(e["max_divergence_m"] for e in entries),
        "mean_true_coverage_m2_final": stats["mean_true_coverage_m2_final"],
    }
