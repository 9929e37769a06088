"""What the bc and ppo stages share: seeding helpers, the optimiser, how a stage is run (StageRun,
Callback), and the trainer's common state, checkpoint payload and restore."""

from __future__ import annotations

import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from explorenav.errors import ExploreNavError
from explorenav.learn.checkpoint import load_checkpoint, rng_state, set_rng_state
from explorenav.learn.recipe import Recipe, recipe_dict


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


class Callback:
    """Public seams of a trainer's loop, as Stable-Baselines3's callbacks: override what you need.

    A PPO iteration's phases are "rollout", "reward" and "update"; a phase's start and end bracket
    exactly its work (the benchmark times them: explorenav.bench).
    """

    def on_phase_start(self, trainer: "StageTrainer", phase: str) -> None:
        pass

    def on_phase_end(self, trainer: "StageTrainer", phase: str) -> None:
        pass

    def on_iteration_end(self, trainer: "StageTrainer") -> None:
        """PPO: after an iteration is logged and checkpointed."""


@dataclass
class StageRun:
    """How a stage runs, not what it computes; the same for every stage kind.

    resume: continue from the stage's own checkpoint when there is one.
    progress: a live progress bar (explorenav.progress).
    hooks: test seams, {"after_epoch"|"after_iteration": fn(trainer)}.
    code_version: recorded in the checkpoints.
    on_checkpoint: called with the stage's counters after each checkpoint is written
    (train.py records them in meta.json).
    callbacks: Callback objects (timing, streams).
    """

    device: str = "cpu"
    resume: bool = False
    progress: bool = False
    hooks: dict[str, Callable] | None = None
    code_version: str = ""
    on_checkpoint: Callable[[dict], None] | None = None
    callbacks: tuple[Callback, ...] = ()


class StageTrainer:
    """One stage of a recipe run in `out_dir`, run as `run` says (StageRun)."""

    stage: str  # "bc" or "ppo": the recipe section this trainer runs
    net: torch.nn.Module
    opt: torch.optim.Optimizer

    def __init__(self, recipe: Recipe, out_dir: str | Path, run: StageRun):
        self.recipe = recipe
        self.cfg: Any = recipe.stage(self.stage)
        if self.cfg is None:
            raise ExploreNavError(f"recipe has no {self.stage} stage")
        self.dir = Path(out_dir)
        self.device = torch.device(run.device)
        self.hooks = run.hooks or {}
        self.code_version = run.code_version
        self.on_checkpoint = run.on_checkpoint
        self.callbacks = tuple(run.callbacks)
        self.progress_enabled = run.progress
        self.threads = set_threads(self.cfg.torch_threads)
        # The global generators too, so a checkpoint's recorded RNG state is the seed's, not the process's.
        random.seed(recipe.seed)
        np.random.seed(recipe.seed % 2**32)
        self.elapsed_s = 0.0  # training wall time, summed over resumed sessions

    # -- checkpoints ---------------------------------------------------------------------------------
    def payload(self, counters: dict, extra: dict, with_optimizer: bool = True) -> dict:
        """A checkpoint of this stage (explorenav.learn.checkpoint for the format)."""
        return {
            "stage": self.stage,
            "model_config": self.recipe.model.model_dump(mode="json"),
            "rgb_size": self.recipe.env.image_size,
            "model": self.net.state_dict(),
            "optimizer": self.opt.state_dict() if with_optimizer else None,
            "counters": counters,
            "rng": rng_state(),
            "extra": extra,
            "recipe": recipe_dict(self.recipe),
            "code_version": self.code_version,
            "seed": self.recipe.seed,
        }

    def restore(self, path: Path) -> dict:
        """Load a checkpoint of this stage: the weights, the optimiser and the RNG states; returns it (counters, extra)."""
        data = load_checkpoint(path, f"{self.stage} checkpoint")
        if data.get("stage") != self.stage:
            raise ExploreNavError(f"{self.stage} checkpoint {path}: written by stage {data.get('stage')!r}")
        self.net.load_state_dict(data["model"])
        self.opt.load_state_dict(data["optimizer"])
        set_rng_state(data["rng"])
        return data

    # -- callbacks -----------------------------------------------------------------------------------
    def phase(self, name: str, fn: Callable, *args) -> Any:
        """fn(*args), bracketed by the callbacks' on_phase_start / on_phase_end."""
        for cb in self.callbacks:
            cb.on_phase_start(self, name)
        try:
            return fn(*args)
        finally:
            for cb in self.callbacks:
                cb.on_phase_end(self, name)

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
