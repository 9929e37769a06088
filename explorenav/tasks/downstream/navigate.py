"""The navigation task: SPL to goals with the exploration map and with no prior map (paper §4.4, App. A).

Both navigators are the same explorenav.navigation.GoalNavigator, given the goal's true position:
- with exploration: its map starts as the map built during the exploration
  phase (the env's true-pose map of that episode);
- without exploration: its map starts empty and is built on the fly.

An episode ends when the agent is within `stop_radius_m` of the goal (it
stops: success) or after `max_steps` primitives (failure). The agent's
behaviour does not depend on the radius until it stops, so one run gives the
exact result for every success radius >= stop_radius_m: an agent with a
larger radius would have stopped at the first step it was that near. Path
length p counts executed translations (0.25 m each; refused moves and turns
count 0). The shortest-path distance l is the geodesic from start to goal on
the TRUE layout: house_raster(...).free with obstacles inflated by the agent's
radius, measured by the shared planner at 0.05 m.

SPL = (1/N) sum_i S_i * l_i / max(p_i, l_i)   (Anderson et al. 2018).
Defaults: success within STOP_RADIUS_M = 0.2 m of the goal, measured from the
agent's centre (Habitat's PointNav convention), also reported at 0.35 m (0.2 m
from the body's edge), 0.5 m and 1.0 m; the navigator is given the goal's true
position (the localisation task is separate); MAX_NAV_STEPS
= 500 primitives (Habitat's PointNav limit; the longest test-house geodesic,
~34 m, takes ~140 forward steps plus turns). The path ratio is p/l averaged
over successes (below 1 when stopping short of the goal counts).
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from explorenav.agents import agent_label
from explorenav.constants import AGENT_RADIUS_M
from explorenav.errors import ExploreNavError
from explorenav.io import write_json_atomic, write_text_atomic
from explorenav.houses.world import World
from explorenav.navigation import GoalNavigator
from explorenav.sim.pose import Pose2
from explorenav.sim.simulator import Simulator
from explorenav.tasks.downstream.exploration import Exploration, explore
from explorenav.tasks.downstream.house_jobs import DownstreamSetup, HouseJob, check_job_paths, no_exploration_folder, result_matches, run_and_summarise


STOP_RADIUS_M = 0.2  # Habitat's success distance, between the agent's centre and the goal
REPORT_RADII_M = (STOP_RADIUS_M, STOP_RADIUS_M + AGENT_RADIUS_M, 0.5, 1.0)  # 0.35: 0.2 m from the body's edge
MAX_NAV_STEPS = 500  # Habitat's PointNav episode limit; the longest test-house geodesics need ~250


# -- the metric -----------------------------------------------------------------------------------
def episode_spl(success: bool, shortest_m: float, path_m: float) -> float:
    """S * l / max(p, l) of one episode."""
    if not success:
        return 0.0
    if not shortest_m > 0:
        raise ValueError(f"shortest-path distance must be positive, got {shortest_m}")
    return float(shortest_m / max(path_m, shortest_m))


def spl(successes, shortest_m, path_m) -> float:
    """SPL over N episodes: (1/N) sum S_i l_i / max(p_i, l_i)."""
    terms = [episode_spl(bool(s), float(l), float(p)) for s, l, p in zip(successes, shortest_m, path_m, strict=True)]
    if not terms:
        raise ValueError("SPL of no episodes")
    return float(np.mean(terms))


@dataclass(frozen=True)
class NavResult:
    steps: int
    path_m: float
    final_distance_m: float
    collisions: int
    replans: int
    arrivals: dict[str, dict | None]  # radius -> {"step", "path_m"} at the first step within it, or None
    seconds: float

    def to_json(self) -> dict:
        return {
            "steps": self.steps,
            "path_m": round(self.path_m, 4),
            "final_distance_m": round(self.final_distance_m, 4),
            "collisions": self.collisions,
            "replans": self.replans,
            "arrivals": self.arrivals,
            "seconds": round(self.seconds, 3),
        }


def radius_key(r: float) -> str:
    return f"{r:.2f}"


def navigate(
    sim: Simulator,
    navigator: GoalNavigator,
    start_pose,
    radii_m=REPORT_RADII_M,
    max_steps: int = MAX_NAV_STEPS,
) -> NavResult:
    """Run one episode from `start_pose` until within min(radii_m) of the goal or `max_steps`."""
    t0 = time.perf_counter()
    radii = sorted(float(r) for r in radii_m)
    stop_m = radii[0]
    sim.reset(Pose2(*start_pose))
    bump, path_m, collisions = False, 0.0, 0
    arrivals: dict[str, dict | None] = {radius_key(r): None for r in radii}

    def observe():
        _, depth = sim.render()
        return {"pose_estimate": np.array(tuple(sim.pose), np.float32), "depth": depth[..., None], "bump": np.array([float(bump)], np.float32)}

    obs = observe()
    navigator.reset(obs, {})
    steps = 0
    while True:
        d = navigator.distance_to_goal(sim.pose.x_m, sim.pose.y_m)
        for r in radii:
            if arrivals[radius_key(r)] is None and d <= r:
                arrivals[radius_key(r)] = {"step": steps, "path_m": round(path_m, 4)}
        if d <= stop_m or steps >= max_steps:
            break
        action = navigator.act(obs)
        bump, motion = sim.step(action)
        steps += 1
        collisions += int(bump)
        path_m += math.hypot(motion[0], motion[1])
        obs = observe()
    return NavResult(steps, path_m, d, collisions, navigator.replans, arrivals, time.perf_counter() - t0)


def summarise_episodes(episodes: list[dict], radii_m=REPORT_RADII_M) -> dict:
    """Per success radius: SPL, success rate, mean path ratio p/l over successes; plus step statistics.

    `episodes`: dicts with "geodesic_m" and NavResult.to_json() fields.
    """
    out = {}
    for r in radii_m:
        key = radius_key(r)
        arr = [e["arrivals"].get(key) for e in episodes]
        succ = [a is not None for a in arr]
        ell = [e["geodesic_m"] for e in episodes]
        path = [a["path_m"] if a is not None else e["path_m"] for a, e in zip(arr, episodes)]
        ratios = [p / l for s, p, l in zip(succ, path, ell) if s]
        out[key] = {
            "spl": round(spl(succ, ell, path), 4),
            "success_rate": round(float(np.mean(succ)), 4),
            "path_ratio_mean": round(float(np.mean(ratios)), 4) if ratios else None,
            "successes": int(sum(succ)),
        }
    return {
        "episodes": len(episodes),
        "by_radius": out,
        "steps_mean": round(float(np.mean([e["steps"] for e in episodes])), 2),
        "collisions_mean": round(float(np.mean([e["collisions"] for e in episodes])), 2),
        "geodesic_m_mean": round(float(np.mean([e["geodesic_m"] for e in episodes])), 3),
        "seconds_per_episode": round(float(np.mean([e["seconds"] for e in episodes])), 3),
    }


# -- the task -------------------------------------------------------------------------------------
def nav_episodes(entry: dict, world: World, prior: Exploration | None, max_steps: int, radii_m) -> list[dict]:
    from explorenav.camera import CameraModel

    sim = Simulator(world, CameraModel())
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


def navigate_house(job: HouseJob) -> None:
    world = job.world()
    common = {
        "task": "spl",
        "house_id": job.entry["house_id"],
        "queries_digest": job.digest,
        "queries_source": job.entry["source"],
        "max_steps": job.max_steps,
        "radii_m": list(job.radii_m),
        "stop_radius_m": min(job.radii_m),
    }
    nav = {"queries_digest": job.digest, "max_steps": job.max_steps, "radii_m": list(job.radii_m)}
    if not result_matches(job.path, made_by=job.made_by, **nav):
        t0 = time.perf_counter()
        exp = explore(job.agent, job.entry, job.explore_steps, Path(job.explore_path), job.door_mode)
        t1 = time.perf_counter()
        eps = nav_episodes(job.entry, world, exp, job.max_steps, job.radii_m)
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
    if not result_matches(job.none_path, **nav):
        t1 = time.perf_counter()
        eps = nav_episodes(job.entry, world, None, job.max_steps, job.radii_m)
        write_json_atomic(
            job.none_path,
            {**common, "agent": None, "condition": "no_exploration", "episodes": eps, "seconds": {"navigate": round(time.perf_counter() - t1, 2)}},
        )


def plan_spl(
    agent: str, setup: DownstreamSetup = DownstreamSetup(), *, max_steps: int | None = None, radii_m: tuple[float, ...] | None = None, console=None
) -> tuple[Path, list[HouseJob]]:
    """The results folder and per-house jobs of `run_spl` (same arguments); runs nothing.

    The no-exploration episodes, which do not depend on the agent, go to RESULTS/spl/no-exploration
    and are shared between agents (with `setup.out` given: to OUT/../no-exploration).
    `max_steps`: step limit per episode (default 500); `radii_m`: success radii, the
    smallest being where the agent stops (default 0.2 m from the agent's centre, Habitat's;
    also reported at 0.35, 0.5 and 1.0).
    """
    from explorenav.tasks.results import agent_identity

    label = setup.check(agent)
    identity = agent_identity(agent)
    max_steps = MAX_NAV_STEPS if max_steps is None else int(max_steps)
    if max_steps < 1:
        raise ExploreNavError(f"--max-steps must be at least 1, got {max_steps}")
    radii = tuple(sorted(float(r) for r in (radii_m or REPORT_RADII_M)))
    if not radii or radii[0] <= 0:
        raise ExploreNavError(f"success radii must be positive, got {radii_m}")
    entries = setup.entries(console)
    explore_dir = setup.explore_dir(label)
    out = setup.out_dir("spl", label)
    none_dir = no_exploration_folder(out)  # with --out, beside it, not in the shared RESULTS/spl folder
    if out.resolve() == none_dir.resolve():
        raise ExploreNavError(f"--out {out}: that folder is for the no-exploration results")
    jobs = [
        HouseJob(
            task="spl",
            agent=agent,
            entry=e,
            path=str(out / f"{e['house_id']}.json"),
            explore_path=str(explore_dir / f"{e['house_id']}.npz"),
            explore_steps=setup.explore_steps,
            door_mode=setup.door_mode,
            none_path=str(none_dir / f"{e['house_id']}.json"),
            max_steps=max_steps,
            radii_m=radii,
            identity=identity,
        )
        for e in entries
    ]
    check_job_paths(jobs, out, explore_dir, none_dir)
    return out, jobs


def run_spl(
    agent: str, setup: DownstreamSetup = DownstreamSetup(), *, max_steps: int | None = None, radii_m: tuple[float, ...] | None = None, console=None
) -> dict:
    """Point-goal navigation SPL with `agent`'s exploration map and with no prior map, over the houses of
    `setup` (`max_steps`, `radii_m`: as `plan_spl`). Returns the summary (OUT/summary.json, OUT/table.csv).
    """
    out, jobs = plan_spl(agent, setup, max_steps=max_steps, radii_m=radii_m, console=console)
    return run_and_summarise(agent, out, jobs, navigate_house, summarise_spl, f"spl: {agent_label(agent)}", setup.workers, console)


def summarise_spl(out: Path, jobs: list[HouseJob], meta: dict) -> dict:
    """Aggregate both conditions over the houses of `jobs` into OUT/summary.json and OUT/table.csv."""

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
