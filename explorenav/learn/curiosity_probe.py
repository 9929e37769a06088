"""What the curiosity reward pays for: forward-model error by action and by bump on a policy's rollouts.

`explorenav probe curiosity` plays a policy checkpoint (the BC stage that the curiosity agent starts from)
in the training houses, then feeds those transitions to `explorenav.learn.curiosity.Curiosity` as PPO
would, batch after batch, with the recipe's epochs and minibatch size. The forward model's error on
held-out episodes is the reward PPO would pay there: the report splits it by action and by whether the
move bumped, with each group's share of the reward.

A reward that pays more for an action than the others pulls the policy towards it: that is what this
measures, before any PPO run is spent on it.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from explorenav.env.explore_env import ExploreNavEnv
from explorenav.errors import ExploreNavError
from explorenav.learn.agent import PolicyAgent
from explorenav.learn.curiosity import Curiosity
from explorenav.learn.recipe import CuriosityConfig
from explorenav.sim.actions import ACTION_NAMES, NUM_ACTIONS


@dataclass
class Transitions:
    """Rollouts, time-major: rgb (T+1, N, H, W, 3) uint8, actions (T, N) int64, bumped (T, N) bool."""

    rgb: np.ndarray
    actions: np.ndarray
    bumped: np.ndarray


def play(checkpoint: str, house_dir: str, split: str, episodes: int, steps: int, seed: int) -> Transitions:
    """`episodes` episodes of `steps` steps of the policy, episode k in training house k mod the house count."""
    env = ExploreNavEnv(house_dir=house_dir, split=split, max_steps=steps)
    rgb, actions, bumped = [], [], []
    for k in range(episodes):
        episode_seed = int(np.random.SeedSequence([seed, k]).generate_state(1)[0])
        agent = PolicyAgent(checkpoint, seed=episode_seed)
        obs, info = env.reset(seed=episode_seed, options={"house": k % len(env.house_paths)})
        agent.reset(obs, info)
        frames, acts, bumps = [obs["rgb"]], [], []
        for _ in range(steps):
            a = agent.act(obs)
            obs, _, _, _, info = env.step(a)
            frames.append(obs["rgb"])
            acts.append(a)
            bumps.append(bool(obs["bump"][0]))
        rgb.append(np.stack(frames))
        actions.append(acts)
        bumped.append(bumps)
    env.close()
    return Transitions(np.stack(rgb, axis=1), np.array(actions, np.int64).T, np.array(bumped).T)


def save_rollouts(path: Path, data: Transitions) -> None:
    """Write `data` to `path` (.npz), atomically."""
    tmp = path.with_name(f".{path.name}.partial.npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(tmp, rgb=data.rgb, actions=data.actions, bumped=data.bumped)
    os.replace(tmp, path)


def load_rollouts(path: Path, episodes: int, steps: int) -> Transitions:
    """Rollouts saved by save_rollouts; a one-line error when unreadable or of another size."""
    try:
        with np.load(path) as f:
            data = Transitions(f["rgb"], f["actions"], f["bumped"])
    except (OSError, ValueError, KeyError) as err:
        raise ExploreNavError(f"{path}: not a rollouts file ({type(err).__name__})") from None
    if data.actions.shape != (steps, episodes):
        raise ExploreNavError(f"{path}: holds {data.actions.shape[1]} episodes of {data.actions.shape[0]} steps, not {episodes} of {steps}")
    return data


def probe(data: Transitions, cfg: CuriosityConfig, batch_episodes: int, holdout: int, passes: int = 1, seed: int = 0) -> dict:
    """Train a fresh Curiosity's forward model on all but the last `holdout` episodes, `batch_episodes` a batch
    as PPO feeds it, `passes` times over them; then its error (the reward) on the held-out episodes, by action
    (name -> mean error, count, share of the summed error) and by bump."""
    torch.manual_seed(seed)
    cur = Curiosity(cfg, gamma=0.999, device=torch.device("cpu"), rgb_size=data.rgb.shape[2])
    gen = torch.Generator().manual_seed(seed)
    n = data.actions.shape[1]
    if not 0 < holdout < n:
        raise ValueError(f"holdout must leave episodes to train on and to measure: 0 < {holdout} < {n}")
    train = n - holdout
    feature_s = 0.0
    for _ in range(passes):
        for start in range(0, train, batch_episodes):
            cols = slice(start, min(train, start + batch_episodes))
            t0 = time.perf_counter()
            feats = cur.features(torch.as_tensor(data.rgb[:, cols]))
            feature_s += time.perf_counter() - t0
            cur.update(feats, torch.as_tensor(data.actions[:, cols]), gen)
    kept = slice(train, n)
    return {"features": cfg.features, **error_by_group(cur, data, kept),
            "feature_ms_per_frame": round(1000 * feature_s / (passes * train * data.rgb.shape[0]), 3)}


def error_by_group(cur: Curiosity, data: Transitions, kept: slice) -> dict:
    """The forward model's error (the reward before normalisation) on the episodes `kept`: its mean, and by
    action (name -> mean error, count, share of the summed error), by bump, and by action among moves and bumps."""
    with torch.no_grad():
        err = cur.prediction_error(cur.features(torch.as_tensor(data.rgb[:, kept])), torch.as_tensor(data.actions[:, kept])).numpy()
    acts, bump = data.actions[:, kept], data.bumped[:, kept]
    total = float(err.sum())

    def group(mask: np.ndarray) -> dict:
        return {"mean_error": float(err[mask].mean()) if mask.any() else None, "count": int(mask.sum()),
                "share_of_reward": float(err[mask].sum() / total)}  # fmt: skip

    return {
        "transitions": int(err.size),
        "mean_error": float(err.mean()),
        "by_action": {ACTION_NAMES[a]: group(acts == a) for a in range(NUM_ACTIONS)},
        "by_bump": {"bumped": group(bump), "moved": group(~bump)},
        "by_action_moved": {ACTION_NAMES[a]: group((acts == a) & ~bump) for a in range(NUM_ACTIONS)},
        "by_action_bumped": {ACTION_NAMES[a]: group((acts == a) & bump) for a in range(NUM_ACTIONS)},
    }


def own_reward_model(checkpoint: str | Path) -> Curiosity | None:
    """The curiosity reward model a PPO checkpoint was trained with (its frozen features, forward model and
    return statistics, kept by `card --ship`), or None when the checkpoint holds none (a BC stage, another
    reward). A one-line error when the checkpoint cannot be read."""
    from explorenav.learn.checkpoint import load_checkpoint

    data = load_checkpoint(checkpoint, "policy checkpoint")
    state = (data.get("extra") or {}).get("curiosity")
    if not state:
        return None
    from pydantic import ValidationError

    try:
        ppo = next(st for st in data["recipe"]["stages"] if st["kind"] == "ppo")
        cfg = CuriosityConfig.model_validate(ppo["reward"]["curiosity"])
        cur = Curiosity(cfg, gamma=float(ppo["gamma"]), device=torch.device("cpu"), rgb_size=int(data["rgb_size"]))
        cur.load_reward_model(state)
    except (KeyError, TypeError, ValueError, StopIteration, RuntimeError, ValidationError) as err:
        raise ExploreNavError(f"{checkpoint}: its curiosity reward model does not load ({type(err).__name__}: {str(err).splitlines()[0][:120]})") from None
    return cur
