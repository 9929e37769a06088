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

import time
from dataclasses import dataclass
from typing import Callable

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


class LocalGroup:
    """A group of lock-stepped envs in this process (envpool.EnvSlice), driven like a pool's group:
    `send(cmd, arg)` runs the command, `recv()` returns its answer."""

    def __init__(self, envs):
        self.envs = envs
        self.pending = None

    def send(self, cmd: str, arg: list[int]) -> None:
        self.pending = getattr(self.envs, cmd)(arg)

    def recv(self):
        out, self.pending = self.pending, None
        return out


class PoolGroup:
    """Group `g` of an envpool.EnvPool, driven one at a time (`send`, then `recv`)."""

    def __init__(self, pool, g: int):
        self.pool, self.g = pool, g

    def send(self, cmd: str, arg: list[int]) -> None:
        self.pool.send(self.g, cmd, arg)

    def recv(self):
        return self.pool.recv(self.g)


def play_rollout(net: PolicyNet, groups: list, seeds: list[list[int]], T: int, rng_seeds: list[int], keys: tuple[str, ...],
                 device: torch.device | str = "cpu", on_step: Callable[[int], None] | None = None) -> tuple[EpisodeColumns, float]:  # fmt: skip
    """THE rollout loop: reset every group's envs with its `seeds`, then play T steps with actions
    sampled from `net`, one random stream per episode (rng_seeds, one per column, groups in order).

    groups: objects with send(cmd, arg) / recv() (LocalGroup, PoolGroup). They are pipelined: while
    the policy picks group g's next actions, the other groups' envs are still stepping.
    Returns the episodes' columns (module docstring for shapes) and the seconds spent waiting on the envs.
    on_step(t): called after every step t of all groups.
    """
    sizes = [len(s) for s in seeds]
    bounds = np.cumsum([0, *sizes])
    cols = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
    N = int(bounds[-1])
    rngs = [np.random.default_rng(s) for s in rng_seeds]
    out: EpisodeColumns | None = None
    env_s = 0.0
    t0 = time.perf_counter()
    for group, group_seeds in zip(groups, seeds):
        group.send("reset", group_seeds)
    env_s += time.perf_counter() - t0
    hidden = [net.initial_state(n, device) for n in sizes]
    infos_at_end: list[dict] = [{} for _ in range(N)]
    for t in range(T + 1):
        for g, (group, c) in enumerate(zip(groups, cols)):
            t0 = time.perf_counter()
            obs, rewards, infos = group.recv()
            env_s += time.perf_counter() - t0
            if out is None:  # shapes and dtypes as the env gives them
                out = _allocate(obs, keys, T, N)
            for k in keys:
                out.obs[k][t, c] = obs[k]
            if t > 0:
                out.rewards[t - 1, c] = rewards
            step_obs = {k: torch.from_numpy(out.obs[k][t, c]).to(device) for k in net.obs_keys}
            starts = torch.full((sizes[g],), t == 0, dtype=torch.bool, device=device)
            logits, value, hidden[g] = net.forward_step(step_obs, hidden[g], starts)
            out.values[t, c] = value.cpu().numpy()
            if t == T:
                infos_at_end[c] = infos
                continue
            actions, logp = sample_actions(logits.cpu(), rngs[c])
            out.actions[t, c], out.logp[t, c] = actions, logp
            t0 = time.perf_counter()
            group.send("step", actions.tolist())  # an in-process group steps here
            env_s += time.perf_counter() - t0
        if on_step is not None:
            on_step(t)
    returns = out.rewards.astype(np.float64).sum(0)
    out.stats = [{"env_return": float(returns[j]), **infos_at_end[j]} for j in range(N)]
    return out, env_s


def _allocate(obs: dict[str, np.ndarray], keys: tuple[str, ...], T: int, N: int) -> EpisodeColumns:
    return EpisodeColumns(
        obs={k: np.empty((T + 1, N, *obs[k].shape[1:]), dtype=obs[k].dtype) for k in keys},
        actions=np.empty((T, N), np.int64),
        logp=np.empty((T, N), np.float32),
        values=np.empty((T + 1, N), np.float32),
        rewards=np.empty((T, N), np.float32),
        stats=[],
    )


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
            return play_rollout(self.net, [LocalGroup(envs)], [list(seeds)], steps, rng_seeds, keys)[0]
