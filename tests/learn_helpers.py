"""Helpers for the learning tests: an in-memory DemoDataset with the lead's interface."""

from __future__ import annotations

import numpy as np


class FakeDemoDataset:
    """`windows(split, window_segments, seq_len, rng)` over a few random demos, shaped like the real one.

    Each demo's action at step t is a fixed function of its step index, so a policy can learn it.
    """

    def __init__(self, n_demos: int = 6, demo_len: int = 50, seed: int = 0, image_size: int = 80):
        rng = np.random.default_rng(seed)
        self.demos = []
        for i in range(n_demos):
            n = demo_len + 7 * i
            self.demos.append(
                {
                    "rgb": rng.integers(0, 256, (n, image_size, image_size, 3), dtype=np.uint8),
                    "coarse_map": rng.integers(0, 256, (n, 80, 80, 3), dtype=np.uint8),
                    "fine_map": rng.integers(0, 256, (n, 80, 80, 3), dtype=np.uint8),
                    "bump": (rng.random((n, 1)) < 0.1).astype(np.float32),
                    "action": (np.arange(n) % 3).astype(np.int64),
                }
            )
        self.split = {"train": list(range(n_demos - 2)), "val": [n_demos - 2, n_demos - 1]}

    def windows(self, split: str, window_segments: int, seq_len: int = 20, rng=None, image_keys=("rgb", "coarse_map", "fine_map")):
        rng = rng if rng is not None else np.random.default_rng(0)
        items = []
        for d in self.split[split]:
            n = len(self.demos[d]["action"])
            n_seg = -(-n // seq_len)
            for s0 in range(0, n_seg, window_segments):
                items.append((d, s0))
        for j in rng.permutation(len(items)):
            d, s0 = items[j]
            demo = self.demos[d]
            n = len(demo["action"])
            K = min(window_segments, -(-n // seq_len) - s0)
            out = {}
            for key in ("rgb", "coarse_map", "fine_map", "bump", "action"):
                arr = np.zeros((K * seq_len, *demo[key].shape[1:]), dtype=demo[key].dtype)
                seg = demo[key][s0 * seq_len : (s0 + K) * seq_len]
                arr[: len(seg)] = seg
                out[key] = arr.reshape(K, seq_len, *demo[key].shape[1:])
            mask = np.zeros(K * seq_len, dtype=bool)
            mask[: min(n - s0 * seq_len, K * seq_len)] = True
            out["mask"] = mask.reshape(K, seq_len)
            yield out


def tiny_sets(house, *, steps: int = 80, rollouts: int = 2, n_envs: int = 1, bc: bool = True, ppo: bool = True) -> list[str]:
    """--set overrides that shrink any shipped recipe to a few seconds on a tiny house, on the CPU."""
    sets = [
        f"env.houses=[{house}]",
        f"env.max_steps={steps}",
        "device=cpu",
        "model.encoder=small",
        "model.imagenet_weights=null",
    ]
    if bc:
        sets += ["bc.epochs=2", "bc.batch_windows=2", "bc.window_segments=2", "bc.max_updates=4", "bc.torch_threads=1"]
    if ppo:
        sets += [
            f"ppo.n_envs={n_envs}",
            f"ppo.rollouts_per_env={rollouts}",
            f"ppo.total_steps={steps * rollouts * n_envs}",
            "ppo.workers=0",
            "ppo.epochs=2",
            "ppo.torch_threads=1",
            "ppo.reward.curiosity.weights=null",
            "ppo.reward.curiosity.feature_size=64",
            "ppo.reward.curiosity.hidden=64",
        ]
    return sets
