"""What the bc and ppo stages share: seeding helpers, the optimiser, and the trainer's common state."""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from explorenav.errors import ExploreNavError
from explorenav.learn.recipe import Recipe


class TrainingDiverged(ExploreNavError):
    """The loss became NaN or infinite."""


def stream_seed(*entropy: int) -> int:
    """A 63-bit seed derived from integers (seed, stream tag, iteration, ...)."""
    return int(np.random.SeedSequence([int(e) for e in entropy]).generate_state(2, np.uint64)[0] >> np.uint64(1))


def make_adam(params, lr: float, eps: float) -> torch.optim.Adam:
    """Adam with the fused kernel (one op for all parameters; same maths, ~3x cheaper steps on a CPU)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, eps=eps, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, lr=lr, eps=eps)


def set_threads(n: int | None) -> int:
    """Torch intra-op threads; None = every core. Returns the count set."""
    n = n or os.cpu_count() or 1
    torch.set_num_threads(n)
    return n


class StageTrainer:
    """One stage of a recipe run in `out_dir`.

    hooks: test seams, {"after_epoch"|"after_iteration": fn(trainer)}.
    on_checkpoint: called with the stage's counters after each checkpoint is written
    (train.py records them in meta.json).
    """

    stage: str  # "bc" or "ppo": the recipe section this trainer runs

    def __init__(
        self,
        recipe: Recipe,
        out_dir: str | Path,
        device: str,
        progress: bool,
        hooks: dict[str, Callable] | None,
        code_version: str,
        on_checkpoint: Callable[[dict], None] | None,
    ):
        self.recipe = recipe
        self.cfg: Any = recipe.stage(self.stage)
        if self.cfg is None:
            raise ExploreNavError(f"recipe has no {self.stage} stage")
        self.dir = Path(out_dir)
        self.device = torch.device(device)
        self.hooks = hooks or {}
        self.code_version = code_version
        self.on_checkpoint = on_checkpoint
        self.progress_enabled = progress
        self.threads = set_threads(self.cfg.torch_threads)
        # The global generators too, so a checkpoint's recorded RNG state is the seed's, not the process's.
        random.seed(recipe.seed)
        np.random.seed(recipe.seed % 2**32)
        self.elapsed_s = 0.0  # training wall time, summed over resumed sessions

    def optimise(self, loss: torch.Tensor, where: str, last_good: str) -> None:
        """One Adam step on `loss` (self.net, self.opt); a non-finite loss stops the run first.

        where: e.g. "in epoch 3 (update 120)"; last_good: the kept checkpoint, for the message.
        """
        if not torch.isfinite(loss):
            raise TrainingDiverged(f"{self.stage}: the loss became {loss.item()} {where}; stopped; the last good checkpoint {last_good} is kept")
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        if self.cfg.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), self.cfg.max_grad_norm)
        self.opt.step()
        self.updates += 1
