"""Acting: the policy plays a rollout's episodes on a group of lock-stepped envs.

PPO's rollout (explorenav.learn.ppo, step 1) runs here when the policy acts in
the env workers: each worker holds a copy of the network, receives the
iteration's weights, plays its envs' whole episodes and sends back the buffer
columns in one message. On a CPU this beats a learner that acts for every
worker (one process per core instead of three, and no per-step round trip).

Action sampling is per episode: column j of iteration i draws its actions from
its own numpy Generator seeded by SeedSequence([seed, 2, i, j]), by inverting
the softmax's CDF with one uniform draw a step. So the actions depend neither
on the worker count nor on where the policy runs (`sample_actions` serves the
learner-side rollout too).

Shapes, for a group of G envs and T-step episodes:
  obs[k]   (T+1, G, ...) as the env gives it (uint8 images, float32 bump)
  actions  (T, G) int64      logp (T, G) float32    rewards (T, G) float32
  values   (T+1, G) float32 (row T: V(s_T), the bootstrap value)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from explorenav.learn.policy import PolicyNet
from explorenav.learn.speed import small_batch_kernels
from explorenav.learn.recipe import ModelConfig
from explorenav.learn.stage import stream_seed

STREAM_ACTIONS = 2  # the stream tag of action sampling (see explorenav.learn.ppo)


def action_seeds(seed: int, iteration: int, columns: range) -> list[int]:
    """Seeds of the per-episode action streams of `columns` in iteration `iteration`."""
    return [stream_seed(seed, STREAM_ACTIONS, iteration, j) for j in columns]


def sample_actions(logits: torch.Tensor, rngs: list[np.random.Generator]) -> tuple[np.ndarray, np.ndarray]:
    """(G, A) logits -> actions (G,) int64 drawn from their softmax, one uniform draw of rngs[g] each,
    and their log-probabilities (G,) float32."""
    probs = torch.softmax(logits.float(), dim=-1).double().numpy()
    cdf = np.cumsum(probs, axis=1)
    u = np.array([r.random() for r in rngs]) * cdf[:, -1]
    actions = np.minimum((cdf <= u[:, None]).sum(1), probs.shape[1] - 1)
    logp = np.log(np.maximum(probs[np.arange(len(actions)), actions], 1e-12)).astype(np.float32)
    return actions.astype(np.int64), logp


@dataclass
class EpisodeColumns:
    """A group's share of the rollout buffer (module docstring for shapes) and its episode stats."""

    obs: dict[str, np.ndarray]
    actions: np.ndarray
    logp: np.ndarray
    values: np.ndarray
    rewards: np.ndarray
    stats: list[dict]


def state_arrays(net: torch.nn.Module) -> dict[str, np.ndarray]:
    """The network's weights as numpy arrays: pickled by value through a pipe (torch tensors would
    travel as shared-memory handles)."""
    return {k: v.detach().cpu().numpy() for k, v in net.state_dict().items()}


class Actor:
    """A copy of the policy that plays whole episodes on an env group (`reset(seeds)`, `step(actions)`)."""

    def __init__(self, model: dict, rgb_size: int):
        self.net = PolicyNet(ModelConfig(**model), rgb_size=rgb_size, load_pretrained=False).eval()

    def load(self, state: dict[str, np.ndarray]) -> None:
        """Weights as `state_arrays` gives them."""
        self.net.load_state_dict({k: torch.from_numpy(v) for k, v in state.items()})

    @torch.no_grad()
    def play(self, envs, seeds: list[int], steps: int, rng_seeds: list[int], keys: tuple[str, ...]) -> EpisodeColumns:
        """Reset the G envs with `seeds`, play `steps` steps with actions sampled from the policy."""
        with small_batch_kernels():
            return self._play(envs, seeds, steps, rng_seeds, keys)

    def _play(self, envs, seeds, T, rng_seeds, keys) -> EpisodeColumns:
        G = len(seeds)
        rngs = [np.random.default_rng(s) for s in rng_seeds]
        obs, rewards, infos = envs.reset(seeds)
        out = EpisodeColumns(
            obs={k: np.empty((T + 1, *obs[k].shape), dtype=obs[k].dtype) for k in keys},
            actions=np.empty((T, G), np.int64),
            logp=np.empty((T, G), np.float32),
            values=np.empty((T + 1, G), np.float32),
            rewards=np.empty((T, G), np.float32),
            stats=[],
        )
        hidden = self.net.initial_state(G)
        starts = torch.ones(G, dtype=torch.bool)
        for t in range(T + 1):
            for k in keys:
                out.obs[k][t] = obs[k]
            if t > 0:
                out.rewards[t - 1] = rewards
            step_obs = {k: torch.from_numpy(out.obs[k][t]) for k in self.net.obs_keys}
            logits, value, hidden = self.net.forward_step(step_obs, hidden, starts)
            starts = torch.zeros(G, dtype=torch.bool)
            out.values[t] = value.numpy()
            if t == T:
                break
            actions, logp = sample_actions(logits, rngs)
            out.actions[t], out.logp[t] = actions, logp
            obs, rewards, infos = envs.step(actions.tolist())
        returns = out.rewards.astype(np.float64).sum(0)
        out.stats = [{"env_return": float(returns[g]), **infos[g]} for g in range(G)]
        return out
