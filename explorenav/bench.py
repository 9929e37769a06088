"""Throughput benchmarks (`explorenav bench ...`): measured, never asserted in tests.

bench_env: the env alone; bench_eval: an agent's evaluation episodes; bench_train and bench_bc:
the PPO and BC stages of a recipe, timed through the trainers' public callbacks (explorenav.learn.stage.Callback).
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from explorenav.agents.random_agent import RandomAgent
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.errors import ExploreNavError
from explorenav.learn.recipe import Recipe
from explorenav.learn.stage import Callback, StageRun
from explorenav.learn.train import preflight, resolve_recipe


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
        env.view_from(pose)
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


def _env_steps_per_s(recipe: Recipe, steps: int = 300) -> float:
    """One env, this process, random actions, on the recipe's first house: the single-core env rate the
    end-to-end rate is compared with (cf. `explorenav bench env`)."""
    import numpy as np

    from explorenav.env.explore_env import ExploreNavEnv

    env = ExploreNavEnv(**{**recipe.env.model_dump(), "max_steps": steps + 10})
    rng = np.random.default_rng(0)
    env.reset(seed=0, options={"house": 0})  # always the recipe's first house: scenes differ in render cost
    for _ in range(10):
        env.step(int(rng.integers(6)))
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(int(rng.integers(6)))
    dt = time.perf_counter() - t0
    env.close()
    return round(steps / dt, 1)


class _TrainerCpu(Callback):
    """CPU seconds of the trainer process in each phase of a PPO iteration, and each env worker's
    CPU seconds when iteration `last` ends."""

    def __init__(self, last: int):
        self.last = last
        self.phases = {"rollout": 0.0, "reward": 0.0, "update": 0.0}
        self.workers: dict[int, float] = {}
        self._c0 = 0.0

    def on_phase_start(self, trainer, phase: str) -> None:
        self._c0 = time.process_time()

    def on_phase_end(self, trainer, phase: str) -> None:
        self.phases[phase] += time.process_time() - self._c0

    def on_iteration_end(self, trainer) -> None:
        if trainer.iteration == self.last:
            self.workers.update(_workers_cpu(trainer))


def _workers_cpu(trainer) -> dict[int, float]:
    """CPU seconds (user + system) used so far by each env worker process, from /proc (Linux)."""
    out = {}
    ticks = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    for p in getattr(trainer.pool, "procs", []) if trainer.pool is not None else []:
        try:
            fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
            out[p.pid] = (int(fields[11]) + int(fields[12])) / ticks
        except (OSError, IndexError, ValueError):
            pass
    return out


def _bench_header(recipe_path: str | Path, recipe: Recipe) -> dict:
    """What every benchmark report starts with: the recipe and its model."""
    return {"recipe": str(recipe_path), "device": recipe.device, "encoder": recipe.model.encoder, "variant": recipe.model.variant}


def _ppo_bench_recipe(recipe_path: str | Path, sets, steps: int, device: str | None) -> tuple[Recipe, object]:
    """The recipe and its ppo stage, checked (preflight) for a benchmark of `steps` env steps."""
    if steps < 1:
        raise ExploreNavError(f"bench train: steps must be at least 1, got {steps}")
    recipe = resolve_recipe(recipe_path, sets, device)
    if recipe.stage("ppo") is None:
        raise ExploreNavError(f"recipe {recipe_path}: has no ppo stage to benchmark")
    preflight(recipe, need_demos=False)
    return recipe, recipe.stage("ppo")


def bench_train(recipe_path: str | Path, sets: list[str] | tuple[str, ...] = (), steps: int = 4000, device: str | None = None) -> dict:
    """End-to-end PPO env-steps/s of a recipe's ppo stage (rollout + reward + update), with a time breakdown.

    Runs whole iterations (at least one) until `steps` env steps are done, from a fresh
    model, in a temporary folder. Worker start-up is timed separately and excluded.
    Breakdown: rollout_s = env_s (waiting on the env workers: simulation, mapping, IPC)
    + policy_s (batched policy forward, sampling, buffer writes); reward_s (curiosity
    only); update_s (GAE + PPO epochs); checkpoint_s. env_alone_steps_per_s: one env stepped
    alone in this process first, to tell a busy machine from a slow trainer.
    idle_estimate_steps_per_s: what the same loop would do on otherwise idle cores, from CPU
    time instead of wall time (trainer CPU + the slowest worker's CPU per step; Linux /proc).
    """
    from explorenav.learn.ppo import PPOTrainer

    recipe, cfg = _ppo_bench_recipe(recipe_path, sets, steps, device)
    env_alone = _env_steps_per_s(recipe)
    iter_steps = recipe.env.max_steps * cfg.n_envs * cfg.rollouts_per_env
    iters = max(1, math.ceil(steps / iter_steps))
    timed = _TrainerCpu(last=iters)
    with tempfile.TemporaryDirectory(prefix="explorenav-bench-") as tmp:
        tr = PPOTrainer(recipe, Path(tmp) / "ppo", StageRun(device=recipe.device, callbacks=(timed,)))
        t0 = time.perf_counter()
        tr.open_pool()
        startup = time.perf_counter() - t0
        for k in tr.timers:
            tr.timers[k] = 0.0
        cpu, workers_cpu = timed.phases, timed.workers
        workers_cpu0 = _workers_cpu(tr)
        load_before = os.getloadavg()[0]
        t0 = time.perf_counter()
        tr.run(max_iterations=iters)
        wall = time.perf_counter() - t0
        timers = dict(tr.timers)
        done = iters * tr.iter_steps
        updates = tr.updates
    worker_cpu = max((workers_cpu.get(k, 0.0) - v for k, v in workers_cpu0.items()), default=0.0)
    # synchronous loop on otherwise idle cores: trainer CPU (policy, update) + the slowest worker's CPU
    idle_estimate = done / (sum(cpu.values()) + worker_cpu) if workers_cpu0 else None
    r = lambda x: round(x, 3)  # noqa: E731
    return {
        **_bench_header(recipe_path, recipe),
        "reward": cfg.reward.kind,
        "n_envs": cfg.n_envs,
        "workers": cfg.n_envs if cfg.workers is None else cfg.workers,
        "torch_threads": tr.threads,
        "cpus": os.cpu_count(),
        "load_avg_1m_before": round(load_before, 2),
        "env_alone_steps_per_s": env_alone,
        "load_avg_1m_after": round(os.getloadavg()[0], 2),
        "iterations": iters,
        "steps": done,
        "optimizer_steps": updates,
        "startup_s": r(startup),
        "wall_s": r(wall),
        "steps_per_s": round(done / wall, 1),
        **_train_breakdown(timers, cpu, worker_cpu, done, wall, cfg.epochs),
        "idle_estimate_steps_per_s": round(idle_estimate, 1) if idle_estimate else None,
    }


def _train_breakdown(timers: dict[str, float], cpu: dict[str, float], worker_cpu: float, done: int, wall: float, epochs: int) -> dict:
    """bench_train's rates and time breakdown, from the trainer's timers and the CPU seconds (_TrainerCpu)."""
    r = lambda x: round(x, 3)  # noqa: E731
    return {
        "rollout_steps_per_s": round(done / timers["rollout_s"], 1) if timers["rollout_s"] else None,
        "update_samples_per_s": round(done * epochs / timers["update_s"], 1) if timers["update_s"] else None,
        "breakdown_s": {k.removesuffix("_s"): r(v) for k, v in timers.items()},
        "breakdown_frac": {k.removesuffix("_s"): round(v / wall, 3) for k, v in timers.items() if k not in ("env_s", "policy_s")},
        "rollout_frac": {"env": round(timers["env_s"] / timers["rollout_s"], 3), "policy": round(timers["policy_s"] / timers["rollout_s"], 3)} if timers["rollout_s"] else {},
        "ms_per_step": {k.removesuffix("_s"): round(1000 * v / done, 3) for k, v in timers.items()},
        "cpu_ms_per_step": {**{f"trainer_{k}": round(1000 * v / done, 3) for k, v in cpu.items()},
                            "slowest_worker": round(1000 * worker_cpu / done, 3)},  # fmt: skip
    }


def _timed_bc_updates(tr, batch_windows: int, updates: int) -> tuple[float, float, int, float]:
    """(data_s, train_s, samples, wall_s) of `updates` BC optimiser steps on the first epoch's windows."""
    data_s = train_s = 0.0
    samples = 0
    stream = tr.train_windows(0)
    windows = iter(stream)
    t_start = time.perf_counter()
    try:
        while tr.updates < updates:
            t0 = time.perf_counter()
            batch = [w for _, w in zip(range(batch_windows), windows)]
            t1 = time.perf_counter()
            if not batch:
                break
            _, n, _ = tr.train_batch(batch)
            data_s, train_s = data_s + t1 - t0, train_s + time.perf_counter() - t1
            samples += n
    finally:
        stream.close()
    return data_s, train_s, samples, time.perf_counter() - t_start


def bench_bc(recipe_path: str | Path, sets: list[str] | tuple[str, ...] = (), updates: int = 40, val_windows: int = 32, device: str | None = None) -> dict:
    """Behavioural-cloning samples/s of a recipe's bc stage, with a time breakdown.

    Trains a fresh model for `updates` optimiser steps (whole batches of the first epoch's
    window order), in a temporary folder, then runs validation on `val_windows` windows.
    data_s: waiting for the next window from the stream (decoding, in the loader processes
    or here); train_s: batching and the model (forward, backward, Adam). A sample is one
    demonstrated step (padding excluded).
    """
    from explorenav.learn.bc import BCTrainer

    if updates < 1 or val_windows < 1:
        raise ExploreNavError(f"bench bc: updates and val_windows must be at least 1, got {updates} and {val_windows}")
    recipe = resolve_recipe(recipe_path, sets, device)
    cfg = recipe.stage("bc")
    if cfg is None:
        raise ExploreNavError(f"recipe {recipe_path}: has no bc stage to benchmark")
    preflight(recipe, need_demos=True)
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="explorenav-bench-") as tmp:
        tr = BCTrainer(recipe, Path(tmp) / "bc", StageRun(device=recipe.device))
        tr.cfg = cfg.model_copy(update={"max_updates": updates, "max_val_windows": val_windows})
        data_s, train_s, samples, wall = _timed_bc_updates(tr, cfg.batch_windows, updates)
        t0 = time.perf_counter()
        _, val_n = tr.evaluate()
        val_s = time.perf_counter() - t0
    r = lambda x: round(x, 3)  # noqa: E731
    return {
        **_bench_header(recipe_path, recipe),
        "batch_windows": cfg.batch_windows,
        "window_segments": cfg.window_segments,
        "seq_len": cfg.seq_len,
        "loader_workers": cfg.loader_workers,
        "torch_threads": tr.threads,
        "cpus": os.cpu_count(),
        "load_avg_1m_before": round(load_before, 2),
        "updates": tr.updates,
        "samples": samples,
        "wall_s": r(wall),
        "samples_per_s": round(samples / wall, 1),
        "breakdown_s": {"data": r(data_s), "train": r(train_s)},
        "ms_per_sample": {"data": round(1000 * data_s / max(samples, 1), 4), "train": round(1000 * train_s / max(samples, 1), 4)},
        "val_samples": val_n,
        "val_s": r(val_s),
        "val_samples_per_s": round(val_n / val_s, 1) if val_s > 0 else None,
    }
