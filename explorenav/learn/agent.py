"""Trained policy checkpoints behind the Agent protocol (explorenav.agents.base), one episode or several at once."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from explorenav.learn.checkpoint import build_policy, load_checkpoint
from explorenav.learn.policy import obs_to_tensors
from explorenav.learn.speed import small_batch_kernels


class PolicyBatch:
    """A PolicyNet checkpoint (bc/best.pt or ppo/last.pt) acting in G episodes at once on the CPU: one
    forward pass a step for all of them (evaluation plays a house's starts side by side).

    Episode g samples its actions from the policy's softmax (how the paper evaluates) with its own torch
    generator seeded with seeds[g]; `deterministic=True` takes the argmax instead. So episode g acts as a
    PolicyAgent seeded with seeds[g] would, up to the float rounding of a batched forward pass (a draw
    falls on the other side of a softmax boundary about once in 10^7 steps). The GRU states are zeroed by
    `reset`. A missing, corrupt or foreign checkpoint is a one-line ExploreNavError. `threads` sets
    torch's intra-op threads of this process (None leaves them alone).
    """

    def __init__(self, checkpoint_path: str | Path, seeds: Sequence[int], deterministic: bool = False, threads: int | None = 1):
        if threads is not None:
            # a few observations at a time gain nothing from more threads, and evaluation runs agents in
            # parallel worker processes: several torch thread pools on few cores slow everything down
            torch.set_num_threads(threads)
        self.checkpoint_path = Path(checkpoint_path)
        data = load_checkpoint(self.checkpoint_path, "policy checkpoint")
        self.net = build_policy(data, self.checkpoint_path)
        self.deterministic = deterministic
        self.seeds = [int(s) for s in seeds]
        self.name = f"policy:{self.checkpoint_path}"
        self.generators = [torch.Generator().manual_seed(s) for s in self.seeds]
        self.reset()

    def reset(self) -> None:
        """New episodes: zero GRU states (the generators run on: each is its episode's stream)."""
        self.hidden = self.net.initial_state(len(self.seeds))
        self.start = True

    def reset_batch(self, obs: Sequence[dict[str, Any]], infos: Sequence[dict[str, Any]]) -> None:
        """The BatchAgent protocol (explorenav.tasks.rollout): new episodes."""
        self.reset()

    @torch.no_grad()
    def act_batch(self, obs: Sequence[dict[str, Any]]) -> list[int]:
        """One observation per episode, in seed order -> one action each."""
        batch = {k: np.stack([np.asarray(o[k]) for o in obs]) for k in self.net.obs_keys}
        t = obs_to_tensors(batch, self.net.obs_keys)
        with small_batch_kernels():
            logits, _, self.hidden = self.net.forward_step(t, self.hidden, torch.full((len(obs),), self.start))
        self.start = False
        if self.deterministic:
            return [int(torch.argmax(row)) for row in logits]
        return [int(torch.multinomial(torch.softmax(row.double(), dim=-1), 1, generator=g)) for row, g in zip(logits, self.generators)]

    def episode_extras(self) -> list[dict]:
        """The BatchAgent protocol: a policy records nothing beyond the episode itself."""
        return [{} for _ in self.seeds]


class PolicyAgent:
    """A PolicyBatch of one episode behind the Agent protocol (see PolicyBatch for sampling and errors)."""

    def __init__(self, checkpoint_path: str | Path, seed: int = 0, deterministic: bool = False, threads: int | None = 1):
        self.batch = PolicyBatch(checkpoint_path, [seed], deterministic, threads)
        self.net, self.name, self.deterministic = self.batch.net, self.batch.name, deterministic

    def reset(self, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.batch.reset()

    def act(self, obs: dict[str, Any]) -> int:
        return self.batch.act_batch([obs])[0]
