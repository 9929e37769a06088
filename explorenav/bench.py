"""Throughput benchmarks (`explorenav bench ...`): measured, never asserted in tests."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from explorenav.agents.random_agent import RandomAgent
from explorenav.env.explore_env import ExploreNavEnv


def bench_env(house: Path, steps: int = 2000, image_size: int = 80, seed: int = 0) -> dict:
    """Render-only frames/s and full env steps/s on one house, over the same random trajectory.

    Runs in this process on one core; the first 50 steps warm up and are not timed.
    """
    env = ExploreNavEnv(houses=(str(house),), max_steps=steps + 100, image_size=image_size)
    agent = RandomAgent(seed)
    obs, info = env.reset(seed=seed)
    for _ in range(50):
        obs, *_ = env.step(agent.act(obs))
    poses = []
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, _, _, _, info = env.step(agent.act(obs))
        poses.append(info["pose"])
    env_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for pose in poses:
        env.sim.scene.render(*pose)
    render_s = time.perf_counter() - t0
    env.close()
    render_fps = steps / render_s
    env_sps = steps / env_s
    return {
        "house": str(house),
        "image_size": image_size,
        "steps": steps,
        "render_fps": round(render_fps, 1),
        "env_steps_per_s": round(env_sps, 1),
        "ratio": round(env_sps / render_fps, 3),
        "non_render_ms_per_step": round(1000 * (env_s - render_s) / steps, 3),
        "final_coverage_m2": round(float(np.float64(info["true_coverage_m2"])), 2),
    }


def bench_eval(agent: str, episodes: list[dict], steps: int) -> dict:
    """An agent's evaluation episodes of one house, played as `eval` groups them (explorenav.tasks.evaluate.job_groups:
    a learned agent's side by side, one forward pass a step; any other agent one at a time) and one at a time, in this
    process on one core; episodes/s of both, and whether every episode file came out the same."""
    import tempfile

    from explorenav.tasks.evaluate import job_groups, plan_jobs, run_group

    timed = {}
    with tempfile.TemporaryDirectory(prefix="explorenav-bench-eval-") as tmp:
        for mode in ("side_by_side", "one_at_a_time"):
            jobs = plan_jobs(agent, episodes, Path(tmp) / mode, 1, steps, (0.0,), "open")
            t0 = time.perf_counter()
            for group in job_groups(jobs) if mode == "side_by_side" else [(j,) for j in jobs]:
                run_group(group)
            timed[mode] = (time.perf_counter() - t0, [Path(j.path).read_bytes() for j in jobs])
    (batch_s, batch_files), (single_s, single_files) = timed["side_by_side"], timed["one_at_a_time"]
    return {
        "agent": agent,
        "episodes": len(episodes),
        "steps": steps,
        "side_by_side_steps_per_s": round(len(episodes) * steps / batch_s, 1),
        "one_at_a_time_steps_per_s": round(len(episodes) * steps / single_s, 1),
        "speedup": round(single_s / batch_s, 3),
        "same_episode_files": batch_files == single_files,
    }
