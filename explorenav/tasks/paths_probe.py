"""Does a policy score the same through PPO's training rollout as through the evaluation loop?

`explorenav probe paths` plays one PolicyNet checkpoint (bc/best.pt or ppo/last.pt) on the same
episodes through both code paths, so a gap between the training-time coverage of metrics.csv and
`explorenav eval --split train` can be put on the policy or on the code:

  training         explorenav.learn.acting.play_rollout, PPO's rollout loop, on groups of G
                   lock-stepped envs in this process (acting.LocalGroup over envpool.EnvSlice);
                   actions by inverting the softmax's CDF with numpy, episode i's stream seeded
                   with acting.action_seeds(seed, 0, range(N))[i] (iteration 0 of a run seeded `seed`).
  training, G=1    the same with groups of one env and the same action streams: batching is exact,
                   so every per-episode number must equal the batched one (`batched_equals_single`).
  evaluation       explorenav.learn.agent.PolicyBatch (sampling, one torch generator per episode
                   seeded with explorenav.seeding.agent_seed(episode seed), as evaluate.run_group
                   seeds it) through the evaluation's episode loop explorenav.tasks.rollout.run_episodes,
                   G episodes side by side.

Episodes: episode i is the env reset with seed `seed * 100000 + i` and no options, so the env draws
the house and the start from that seed, as PPO's resets do (`same_houses` checks that both paths
played the same houses). The envs are built as training builds them: ExploreNavEnv(house_dir=...,
split=..., max_steps=T) at the checkpoint's RGB size (door open, no odometry noise: the defaults).
Per episode: the true coverage after step T (m²) and the collisions over the T steps.

The training and evaluation paths sample their actions from different random streams, so they play
different trajectories and agree only in distribution: the report gives the paired difference
(evaluation - training) per episode, its mean and a two-sided exact sign test (ties dropped). A mean
difference with a small p says the two loops do not play the same policy; a large p says nothing
was found at this many episodes.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from explorenav.learn.acting import LocalGroup, action_seeds, play_rollout
from explorenav.learn.checkpoint import build_policy, load_checkpoint
from explorenav.learn.envpool import EnvSlice
from explorenav.learn.policy import PolicyNet
from explorenav.learn.speed import small_batch_kernels
from explorenav.stats import sign_test_p
from explorenav.tasks.rollout import run_episodes

EPISODE_SEED_STRIDE = 100_000  # episode i of probe seed s resets with seed s * EPISODE_SEED_STRIDE + i
EPISODE_SEED_RULE = "episode i: env.reset(seed=seed*100000+i), no options: the env draws house and start from the seed, as PPO's resets do"


def episode_seeds(seed: int, episodes: int) -> list[int]:
    """The reset seeds of the probe's episodes."""
    return [seed * EPISODE_SEED_STRIDE + i for i in range(episodes)]


def env_settings(house_dir: str | Path, split: str, steps: int, rgb_size: int) -> dict:
    """ExploreNavEnv settings of both paths: training's (the defaults but for houses, episode length, RGB size)."""
    return {"house_dir": str(house_dir), "split": split, "max_steps": int(steps), "image_size": int(rgb_size)}


@torch.no_grad()
def play_training(net: PolicyNet, env_kwargs: dict, seeds: list[int], rng_seeds: list[int], steps: int, group: int) -> list[dict]:
    """PPO's rollout loop (acting.play_rollout) on groups of `group` in-process envs, one group after another;
    episode i resets with seeds[i] and samples from the stream rng_seeds[i]. Per episode: house_id,
    true_coverage_m2 after the last step, collisions."""
    out = []
    for start in range(0, len(seeds), group):
        cols = slice(start, start + group)
        envs = EnvSlice(env_kwargs, len(seeds[cols]), None, net.obs_keys)
        try:
            with small_batch_kernels():
                columns, _ = play_rollout(net, [LocalGroup(envs)], [list(seeds[cols])], steps, list(rng_seeds[cols]), net.obs_keys)
            houses = [env.unwrapped.house.id for env in envs.envs]  # the env's public view of its episode
        finally:
            envs.close()
        out += [{"house_id": h, "true_coverage_m2": float(s["true_coverage_m2"]), "collisions": int(round(s["collisions"]))}
                for h, s in zip(houses, columns.stats)]  # fmt: skip
    return out


def play_evaluation(checkpoint: str | Path, env_kwargs: dict, seeds: list[int], steps: int, group: int) -> list[dict]:
    """The evaluation's loop (rollout.run_episodes) with a sampling PolicyBatch seeded as evaluate.run_group seeds
    it, `group` episodes side by side; episode i resets with seeds[i] and no options. Per episode as play_training."""
    from explorenav.env.explore_env import ExploreNavEnv
    from explorenav.learn.agent import PolicyBatch
    from explorenav.seeding import agent_seed

    envs = [ExploreNavEnv(**env_kwargs) for _ in range(group)]
    out = []
    try:
        for start in range(0, len(seeds), group):
            batch = seeds[start : start + group]
            agent = PolicyBatch(checkpoint, [agent_seed(s) for s in batch], deterministic=False)
            records = run_episodes(envs[: len(batch)], agent, steps, batch, [None] * len(batch), [None] * len(batch))
            out += [{"house_id": r.house_id, "true_coverage_m2": float(r.final["true_coverage_m2"]), "collisions": r.collisions()}
                    for r in records]  # fmt: skip
    finally:
        for env in envs:
            env.close()
    return out


def path_summary(episodes: list[dict], group: int, wall_s: float) -> dict:
    cov = [e["true_coverage_m2"] for e in episodes]
    col = [e["collisions"] for e in episodes]
    return {
        "group": group,
        "mean_coverage_m2": round(float(np.mean(cov)), 3),
        "mean_collisions": round(float(np.mean(col)), 3),
        "coverage_m2": cov,
        "collisions": col,
        "house_ids": [e["house_id"] for e in episodes],
        "wall_s": round(wall_s, 1),
    }


def paired(a: list[float], b: list[float]) -> dict:
    """a - b per episode: mean, how many higher / lower, two-sided exact sign test."""
    d = [float(x) - float(y) for x, y in zip(a, b)]
    return {"mean": round(float(np.mean(d)), 3), "higher": sum(x > 0 for x in d), "lower": sum(x < 0 for x in d),
            "sign_test_p": sign_test_p(d), "per_episode": [round(x, 4) for x in d]}


def probe_paths(checkpoint: str | Path, house_dir: str | Path, split: str, episodes: int, steps: int, group: int, seed: int,
                on_path: Callable[[str, dict], None] | None = None) -> dict:  # fmt: skip
    """The report of `explorenav probe paths` (module docstring). on_path(name, summary): after each path.
    A missing or foreign checkpoint, no houses in the split, or `episodes` not a multiple of `group`: ExploreNavError / ValueError."""
    if episodes % group:
        raise ValueError(f"episodes {episodes} is not a multiple of group {group}")
    data = load_checkpoint(checkpoint, "policy checkpoint")
    net = build_policy(data, checkpoint)
    torch.set_num_threads(1)  # a few frames a step gain nothing from more threads (PolicyBatch sets the same)
    env_kwargs = env_settings(house_dir, split, steps, int(data.get("rgb_size", 80)))
    seeds = episode_seeds(seed, episodes)
    rng_seeds = action_seeds(seed, 0, range(episodes))
    paths: dict[str, dict] = {}
    plays = {
        "training": (group, lambda: play_training(net, env_kwargs, seeds, rng_seeds, steps, group)),
        "training_single": (1, lambda: play_training(net, env_kwargs, seeds, rng_seeds, steps, 1)),
        "evaluation": (group, lambda: play_evaluation(checkpoint, env_kwargs, seeds, steps, group)),
    }
    for name, (g, play) in plays.items():
        t0 = time.perf_counter()
        eps = play()
        paths[name] = path_summary(eps, g, time.perf_counter() - t0)
        if on_path is not None:
            on_path(name, paths[name])
    tr, single, ev = paths["training"], paths["training_single"], paths["evaluation"]
    return {
        "agent": str(checkpoint),
        "house_dir": str(house_dir),
        "split": split,
        "episodes": episodes,
        "steps": steps,
        "group": group,
        "seed": seed,
        "episode_seed_rule": EPISODE_SEED_RULE,
        "episode_seeds": seeds,
        "action_seed_rule": "training paths: episode i samples from acting.action_seeds(seed, 0, range(N))[i]; evaluation: "
                            "PolicyBatch's torch generator seeded with seeding.agent_seed(episode seed)",  # fmt: skip
        "paths": paths,
        "batched_equals_single": tr["coverage_m2"] == single["coverage_m2"] and tr["collisions"] == single["collisions"],
        "same_houses": tr["house_ids"] == single["house_ids"] == ev["house_ids"],
        "difference_evaluation_minus_training": {
            "coverage_m2": paired(ev["coverage_m2"], tr["coverage_m2"]),
            "collisions": paired(ev["collisions"], tr["collisions"]),
        },
    }
