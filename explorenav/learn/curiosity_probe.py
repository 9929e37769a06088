"""What the curiosity reward pays for: forward-model error by action and by bump on a policy's rollouts.

`explorenav probe curiosity` plays a policy checkpoint (the BC stage that the curiosity agent starts from)
in the training houses, then replays those transitions through `explorenav.learn.curiosity.Curiosity`
exactly as PPO would, batch after batch: each batch's errors are measured BEFORE the forward model is
trained on it (they are the rewards PPO would get), then the model is trained on the batch with the
recipe's epochs and minibatch size. The report is the mean error of the batches after the first
`warmup` ones, split by action and by whether the move bumped, and each action's share of the reward.

A reward that pays more for an action than the others pulls the policy towards it: that is what this
measures, before any PPO run is spent on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from explorenav.env.explore_env import ExploreNavEnv
from explorenav.learn.agent import PolicyAgent
from explorenav.learn.curiosity import Curiosity
from explorenav.learn.recipe import CuriosityConfig
from explorenav.seeding import episode_streams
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


def probe(data: Transitions, cfg: CuriosityConfig, batch_episodes: int, warmup: int, seed: int = 0) -> dict:
    """Replay `data` through a fresh Curiosity, `batch_episodes` episodes a batch; errors of batches after
    `warmup` by action (name -> mean error, count, share of the summed error) and by bump."""
    torch.manual_seed(seed)
    cur = Curiosity(cfg, gamma=0.999, device=torch.device("cpu"), rgb_size=data.rgb.shape[2])
    gen = torch.Generator().manual_seed(seed)
    errors, kept = [], []
    n = data.actions.shape[1]
    for b, start in enumerate(range(0, n, batch_episodes)):
        cols = slice(start, min(n, start + batch_episodes))
        feats = cur.features(torch.as_tensor(data.rgb[:, cols]))
        actions = torch.as_tensor(data.actions[:, cols])
        with torch.no_grad():
            err = cur._error(feats, actions).numpy()
        cur.update(feats, actions, gen)
        if b >= warmup:
            errors.append(err)
            kept.append(cols)
    if not errors:
        raise ValueError("no batch after the warm-up: play more episodes or lower warmup")
    err = np.concatenate(errors, axis=1)
    acts = np.concatenate([data.actions[:, c] for c in kept], axis=1)
    bump = np.concatenate([data.bumped[:, c] for c in kept], axis=1)
    total = float(err.sum())

    def group(mask: np.ndarray) -> dict:
        return {"mean_error": float(err[mask].mean()) if mask.any() else None, "count": int(mask.sum()),
                "share_of_reward": float(err[mask].sum() / total)}  # fmt: skip

    return {
        "features": cfg.features,
        "transitions": int(err.size),
        "mean_error": float(err.mean()),
        "by_action": {ACTION_NAMES[a]: group(acts == a) for a in range(NUM_ACTIONS)},
        "by_bump": {"bumped": group(bump), "moved": group(~bump)},
        "by_action_moved": {ACTION_NAMES[a]: group((acts == a) & ~bump) for a in range(NUM_ACTIONS)},
    }
