"""A trained policy checkpoint behind the Agent protocol (explorenav.agents.base)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from explorenav.learn.checkpoint import build_policy, load_checkpoint
from explorenav.learn.policy import obs_to_tensors
from explorenav.learn.speed import small_batch_kernels


class PolicyAgent:
    """Runs a PolicyNet checkpoint (bc/best.pt or ppo/last.pt) on the CPU, one observation at a time.

    Actions are sampled from the policy's softmax (how the paper evaluates) from a
    torch generator seeded with `seed`; `deterministic=True` takes the argmax instead.
    The GRU state is zeroed by `reset`. A missing, corrupt or foreign checkpoint is a
    one-line ExploreNavError. `threads` sets torch's intra-op threads of this process
    (None leaves them alone).
    """

    def __init__(self, checkpoint_path: str | Path, seed: int = 0, deterministic: bool = False, threads: int | None = 1):
        if threads is not None:
            # one observation at a time gains nothing from more threads, and evaluation runs agents in
            # parallel worker processes: several torch thread pools on few cores slow everything down
            torch.set_num_threads(threads)
        self.checkpoint_path = Path(checkpoint_path)
        data = load_checkpoint(self.checkpoint_path, "policy checkpoint")
        self.net = build_policy(data, self.checkpoint_path)
        self.deterministic = deterministic
        self.seed = seed
        self.name = f"policy:{self.checkpoint_path}"
        self.generator = torch.Generator().manual_seed(int(seed))
        self.hidden = self.net.initial_state(1)
        self.start = True

    def reset(self, obs: dict[str, Any], info: dict[str, Any]) -> None:
        self.hidden = self.net.initial_state(1)
        self.start = True

    @torch.no_grad()
    def act(self, obs: dict[str, Any]) -> int:
        batch = {k: np.asarray(obs[k])[None] for k in self.net.obs_keys}
        t = obs_to_tensors(batch, self.net.obs_keys)
        with small_batch_kernels():
            logits, _, self.hidden = self.net.forward_step(t, self.hidden, torch.tensor([self.start]))
        self.start = False
        if self.deterministic:
            return int(torch.argmax(logits[0]))
        probs = torch.softmax(logits[0].double(), dim=-1)
        return int(torch.multinomial(probs, 1, generator=self.generator))
