"""The navigation task: SPL to goals with the exploration map and with no prior map (paper §4.4)."""

from __future__ import annotations

import csv
import io
import json
import time
from pathlib import Path

import numpy as np

from explorenav.agents import agent_label
from explorenav.errors import ExploreNavError
from explorenav.io import write_json_atomic, write_text_atomic
from explorenav.tasks.downstream.exploration import Exploration, explore
from explorenav.tasks.downstream.jobs import DownstreamSetup, HouseJob, check_job_paths, no_exploration_folder, result_matches, run_and_summarise


def nav_episodes(entry: dict, house, door_mode: str, prior: Exploration | None, max_steps: int, radii_m) -> list[dict]:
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


def navigate_house(job: HouseJob) -> None:
    from explorenav.houses.schema import load_house

    house = load_house(job.entry["house_file"])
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
        eps = nav_episodes(job.entry, house, job.door_mode, exp, job.max_steps, job.radii_m)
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
        eps = nav_episodes(job.entry, house, job.door_mode, None, job.max_steps, job.radii_m)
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
    from explorenav.tasks.spl import MAX_NAV_STEPS, REPORT_RADII_M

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
