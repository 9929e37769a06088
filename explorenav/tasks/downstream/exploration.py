"""The exploration phase: an agent explores a house once; its poses and true-pose map are cached and reused by both tasks."""

from __future__ import annotations

import json
import time
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from explorenav.io import atomic_path
from explorenav.seeding import agent_seed
from explorenav.tasks.downstream.queries import DOOR_MODE


@dataclass
class Exploration:
    poses: np.ndarray  # (steps + 1, 3) true x, y, yaw
    labels: np.ndarray  # (rows, cols) uint8 occupancy labels of the true-pose map
    spec: object  # GridSpec of labels
    meta: dict


def explore_key(agent: str, entry: dict, steps: int, door_mode: str) -> dict:
    """What an exploration cache was made by: the agent by name or checkpoint content (and action mode),
    the house, start, seed, steps, door mode and results format."""
    from explorenav.tasks.results import RESULTS_FORMAT, agent_identity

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

    key = explore_key(agent, entry, steps, door_mode)
    if cache.exists():
        try:
            found = load_exploration(cache)
            if isinstance(found.meta, dict) and found.meta.get("key") == key:
                return found
        except (OSError, ValueError, KeyError, IndexError, TypeError, EOFError, zipfile.BadZipFile, zlib.error):
            pass  # unreadable (truncated, bit-rotten, another file's arrays) or stale: explore again
    t0 = time.perf_counter()
    env = ExploreNavEnv(houses=(entry["house_file"],), door_mode=door_mode, noise_eta=0.0, max_steps=steps)
    try:
        the_agent = make_agent(agent, seed=agent_seed(entry["explore_seed"]), world=env.world_at(entry["house_file"]))
        record = run_episode(env, the_agent, steps, entry["explore_seed"], options={"start_pose": tuple(entry["explore_start"])})
        poses = record.poses()
        labels, spec = env.map_view("true")
        meta = {
            "key": key,
            "house_id": entry["house_id"],
            "true_coverage_m2": round(float(record.final["true_coverage_m2"]), 3),
            "collisions": int(record.collisions()),
            "seconds": round(time.perf_counter() - t0, 2),
        }
    finally:
        env.close()
    spec_arr = np.array([spec.origin_x_m, spec.origin_y_m, spec.res_m, spec.rows, spec.cols], dtype=np.float64)
    with atomic_path(cache) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, poses=poses, labels=labels, spec=spec_arr, meta=np.array(json.dumps(meta)))
    return Exploration(poses, labels, spec, meta)


def explore_cache_dir(results: Path, out: Path | None, label: str) -> Path:
    """Where an agent's explorations are cached: OUT/explore with --out, else RESULTS/downstream_explore/LABEL,
    shared by the agent's localisation and SPL runs."""
    return Path(out) / "explore" if out is not None else Path(results) / "downstream_explore" / label
