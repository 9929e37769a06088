"""Behavioural cloning with truncated BPTT (paper §3.4, App. C.5; exp4nav: Adam 2.5e-4, ~50-64 sequences).

Data: `explorenav.demos.dataset.DemoDataset(path)`, whose
``windows(split, window_segments, seq_len, rng)`` yields, per window of K
consecutive seq_len-step segments of one demonstration, numpy arrays

  rgb, coarse_map, fine_map  (K, T, 80, 80, 3) uint8
  bump                       (K, T, 1) float32
  action                     (K, T) int64
  mask                       (K, T) bool, False on padding past the demo's end

One epoch = one pass of `windows("train", ...)` (its order drawn from an RNG seeded
by (seed, epoch)), decoded in `loader_workers` processes (shards of the same order,
so the stream does not depend on their number). `batch_windows` windows are stacked; for k = 0..K-1 the GRU runs
over segment k of all windows, masked cross-entropy on the demonstrated actions,
one Adam step, and the hidden state is carried to segment k + 1 detached (zero at
the window's start). After each epoch: accuracy on `windows("val", ...)`;
bc/best.pt keeps the best validation accuracy (the last epoch's when there is no
validation split), bc/last.pt the latest epoch for resume. Checkpoints are
written atomically at epoch boundaries only; a resumed run redoes the epoch that
was interrupted, from the same RNG stream, so no window is lost or repeated.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import torch
import torch.nn.functional as F

from explorenav.errors import ExploreNavError
from explorenav.io import remove_stale_temps
from explorenav.learn.checkpoint import save_checkpoint
from explorenav.learn.demo_stream import WindowStream, open_demo_dataset
from explorenav.learn.metrics import STEP_KEYS, MetricsLog
from explorenav.progress import LiveProgress
from explorenav.learn.policy import PolicyNet
from explorenav.learn.stage import StageRun, StageTrainer, make_adam, stream_seed
from explorenav.learn.recipe import BCStage, Recipe

STREAM_BC_TRAIN, STREAM_BC_VAL = 11, 12


def collate(windows: list[dict], keys: Iterable[str]) -> dict[str, np.ndarray]:
    """Stack windows into (K, T, B, ...) arrays, padding shorter windows (mask False) to the longest K."""
    K = max(w["action"].shape[0] for w in windows)
    out: dict[str, np.ndarray] = {}
    for key in (*keys, "action", "mask"):
        first = windows[0][key]
        arr = np.zeros((K, first.shape[1], len(windows), *first.shape[2:]), dtype=first.dtype)
        for b, w in enumerate(windows):
            arr[: w[key].shape[0], :, b] = w[key]
        out[key] = arr
    return out


class BCTrainer(StageTrainer):
    """Runs the bc stage of a recipe in `out_dir` (bc/best.pt, bc/last.pt, bc/metrics.{csv,jsonl})."""

    stage = "bc"
    cfg: BCStage

    def __init__(self, recipe: Recipe, out_dir: str | Path, run: StageRun = StageRun(), dataset: Any = None):
        """dataset: a demo dataset to read instead of bc.demos (tests)."""
        super().__init__(recipe, out_dir, run)
        self.last_path, self.best_path = self.dir / "last.pt", self.dir / "best.pt"
        for path in (self.last_path, self.best_path):
            remove_stale_temps(path)  # a write killed half-way
        self.injected = dataset
        self.dataset = dataset if dataset is not None else open_demo_dataset(self.cfg.demos)
        resumed = run.resume and self.last_path.is_file()
        torch.manual_seed(recipe.seed)
        self.net = PolicyNet(recipe.model, rgb_size=recipe.env.image_size, load_pretrained=not resumed).to(self.device)
        self.opt = make_adam(self.net.parameters(), self.cfg.lr, self.cfg.adam_eps)
        self.epoch = 0  # epochs completed
        self.updates = 0
        self.best_val = -math.inf
        self.best_epoch = 0
        if resumed:
            c = self.restore(self.last_path)["counters"]
            self.epoch, self.updates, self.best_val, self.best_epoch, self.elapsed_s = (
                c["epoch"], c["updates"], c["best_val_accuracy"], c["best_epoch"], c["elapsed_s"]
            )
        self.metrics = MetricsLog(self.dir, STEP_KEYS["bc"], resume_upto=self.epoch if resumed else None)
        self.keys = tuple(k for k in self.net.obs_keys)

    # -- checkpoints ---------------------------------------------------------------------------------
    def _payload(self, with_optimizer: bool) -> dict:
        counters = {"epoch": self.epoch, "updates": self.updates, "best_val_accuracy": self.best_val,
                    "best_epoch": self.best_epoch, "elapsed_s": self.elapsed_s}  # fmt: skip
        extra = {"data_rule": "epoch e reads windows('train', ...) with rng = default_rng(stream_seed(seed, 11, e))"}
        return self.payload(counters, extra, with_optimizer)

    def done(self) -> bool:
        return self.epoch >= self.cfg.epochs or (self.cfg.max_updates is not None and self.updates >= self.cfg.max_updates)

    # -- one optimiser step per segment --------------------------------------------------------------
    def _tensors(self, batch: dict[str, np.ndarray], k: int) -> tuple[dict, torch.Tensor, torch.Tensor]:
        obs = {key: torch.from_numpy(np.ascontiguousarray(batch[key][k])).to(self.device) for key in self.keys}
        return obs, torch.from_numpy(batch["action"][k]).to(self.device), torch.from_numpy(batch["mask"][k]).to(self.device)

    def train_batch(self, windows: list[dict]) -> tuple[int, int, float]:
        """Truncated BPTT over the K segments of a batch of windows; returns (correct, counted, loss sum)."""
        batch = collate(windows, self.keys)
        K, T, B = batch["action"].shape[:3]
        hidden = self.net.initial_state(B, self.device)
        starts = torch.zeros(T, B, dtype=torch.bool, device=self.device)
        correct = counted = 0
        loss_sum = 0.0
        self.net.train()
        for k in range(K):
            obs, actions, mask = self._tensors(batch, k)
            n = int(mask.sum())
            if n == 0:
                continue
            logits, _, hidden = self.net.forward_sequence(obs, hidden, starts)
            ce = F.cross_entropy(logits.reshape(T * B, -1), actions.reshape(-1), reduction="none").view(T, B)
            loss = (ce * mask).sum() / n
            self.optimise(loss, f"in epoch {self.epoch + 1} (update {self.updates + 1})", f"{self.last_path} (after epoch {self.epoch})")
            hidden = hidden.detach()
            with torch.no_grad():
                correct += int(((logits.argmax(-1) == actions) & mask).sum())
            counted += n
            loss_sum += loss.item() * n
            if self.cfg.max_updates is not None and self.updates >= self.cfg.max_updates:
                break
        return correct, counted, loss_sum

    @torch.no_grad()
    def evaluate(self) -> tuple[float, int]:
        """(action accuracy, counted steps) on the validation windows; (nan, 0) when there are none."""
        self.net.eval()
        correct = counted = 0
        batch: list[dict] = []
        seen = 0

        def flush():
            nonlocal correct, counted
            b = collate(batch, self.keys)
            K, T, B = b["action"].shape[:3]
            hidden = self.net.initial_state(B, self.device)
            starts = torch.zeros(T, B, dtype=torch.bool, device=self.device)
            for k in range(K):
                obs, actions, mask = self._tensors(b, k)
                logits, _, hidden = self.net.forward_sequence(obs, hidden, starts)
                correct += int(((logits.argmax(-1) == actions) & mask).sum())
                counted += int(mask.sum())

        for w in self.window_stream("val", stream_seed(self.recipe.seed, STREAM_BC_VAL)):
            batch.append(w)
            seen += 1
            if len(batch) == self.cfg.batch_windows:
                flush()
                batch = []
            if self.cfg.max_val_windows is not None and seen >= self.cfg.max_val_windows:
                break
        if batch:
            flush()
        return (correct / counted if counted else float("nan")), counted

    # -- the loop ------------------------------------------------------------------------------------
    def _train_epoch(self) -> tuple[int, int, float, int]:
        """One pass over this epoch's training windows, in batches of batch_windows (stopping early at
        max_windows_per_epoch or the update budget): (correct, counted steps, summed loss, windows seen)."""
        cfg = self.cfg
        correct = counted = 0
        loss_sum = 0.0
        batch: list[dict] = []
        seen = 0
        for w in self.train_windows(self.epoch):
            batch.append(w)
            seen += 1
            if len(batch) == cfg.batch_windows:
                c, n, ls = self.train_batch(batch)
                correct, counted, loss_sum, batch = correct + c, counted + n, loss_sum + ls, []
            if (cfg.max_windows_per_epoch is not None and seen >= cfg.max_windows_per_epoch) or self.done_updates():
                break
        if batch and not self.done_updates():
            c, n, ls = self.train_batch(batch)
            correct, counted, loss_sum = correct + c, counted + n, loss_sum + ls
        return correct, counted, loss_sum, seen

    def run(self) -> dict:
        cfg = self.cfg
        progress = LiveProgress("bc", cfg.epochs, self.epoch, self.progress_enabled, unit="epochs") if self.progress_enabled else None
        row: dict = {}
        try:
            if self.epoch == 0 and not self.last_path.is_file():
                save_checkpoint(self.last_path, self._payload(True))
            while not self.done():
                t0 = time.perf_counter()
                correct, counted, loss_sum, seen = self._train_epoch()
                if seen == 0:
                    raise ExploreNavError(f"bc: demo dataset {cfg.demos} has no training windows")
                val_acc, val_n = self.evaluate()
                if val_n == 0 and self.epoch == 0:
                    import sys

                    print(f"warning: bc: demo dataset {cfg.demos} has no validation windows; best.pt is then the last epoch", file=sys.stderr)
                self.epoch += 1
                self.elapsed_s += time.perf_counter() - t0
                improved = (not math.isnan(val_acc) and val_acc > self.best_val) or (math.isnan(val_acc))
                if improved:
                    self.best_val = val_acc if not math.isnan(val_acc) else self.best_val
                    self.best_epoch = self.epoch
                row = {
                    "epoch": self.epoch,
                    "updates": self.updates,
                    "windows": seen,
                    "time_s": round(self.elapsed_s, 3),
                    "train_loss": round(loss_sum / counted, 6) if counted else float("nan"),
                    "train_accuracy": round(correct / counted, 6) if counted else float("nan"),
                    "val_accuracy": round(val_acc, 6) if not math.isnan(val_acc) else float("nan"),
                    "val_steps": val_n,
                    "best_val_accuracy": round(self.best_val, 6) if math.isfinite(self.best_val) else float("nan"),
                    "best_epoch": self.best_epoch,
                }
                self.metrics.append(row)
                if improved:
                    save_checkpoint(self.best_path, self._payload(False))
                save_checkpoint(self.last_path, self._payload(True))
                if self.on_checkpoint is not None:
                    self.on_checkpoint({"epoch": self.epoch, "updates": self.updates, "best_val_accuracy": row["best_val_accuracy"], "best_epoch": self.best_epoch})
                if progress is not None:
                    progress.update(self.epoch, f"loss {row['train_loss']:.3f} acc {row['train_accuracy']:.3f} val {row['val_accuracy']:.3f}")
                if "after_epoch" in self.hooks:
                    self.hooks["after_epoch"](self)
            if not self.best_path.is_file():  # resumed after the last epoch, or a zero-epoch budget
                save_checkpoint(self.best_path, self._payload(False))
        finally:
            if progress is not None:
                progress.close()
            self.metrics.close()
        return row

    def train_windows(self, epoch: int) -> WindowStream:
        """The training windows of epoch `epoch`, in that epoch's order (the module docstring)."""
        return self.window_stream("train", stream_seed(self.recipe.seed, STREAM_BC_TRAIN, epoch))

    def window_stream(self, split: str, seed: int) -> WindowStream:
        """The windows of `split` in the order drawn from `seed`, decoded in the loader processes (train)
        or here (validation: a small split read once an epoch, sparing process start-ups)."""
        workers = self.cfg.loader_workers if self.injected is None and split == "train" else 0
        return WindowStream(self.dataset, self.cfg.demos, split, self.cfg.window_segments, self.cfg.seq_len, seed, workers, self.net.image_keys)

    def done_updates(self) -> bool:
        return self.cfg.max_updates is not None and self.updates >= self.cfg.max_updates
