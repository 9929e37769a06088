"""Benchmarks (explorenav/bench.py) report what they name; their numbers are never asserted."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from learn_helpers import tiny_sets

from explorenav.bench import bench_train
from explorenav.errors import ExploreNavError

torch.set_num_threads(1)

ROOT = Path(__file__).resolve().parent.parent


def test_bench_train_reports_throughput_and_breakdown(two_rooms_path):
    sets = tiny_sets(two_rooms_path, steps=40, rollouts=1, bc=False)
    out = bench_train(ROOT / "recipes/cpu/il_rl_map_rgb.yaml", sets, steps=40)
    assert out["steps"] == 40 and out["steps_per_s"] > 0
    b = out["breakdown_s"]
    assert b["rollout"] > 0 and b["update"] > 0 and b["env"] > 0 and b["policy"] > 0
    assert abs(b["env"] + b["policy"] - b["rollout"]) < 1e-2
    assert set(out["rollout_frac"]) == {"env", "policy"}
    with pytest.raises(ExploreNavError, match="no ppo stage"):
        bench_train(ROOT / "recipes/cpu/il_map_rgb.yaml", [], steps=10)
