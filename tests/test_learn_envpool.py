"""Lock-step env workers (learn/envpool.py): in worker processes as in this process."""

from __future__ import annotations

import numpy as np
import pytest

from explorenav.errors import ExploreNavError
from explorenav.learn.envpool import EnvPool


def test_worker_processes_match_in_process_envs(two_rooms_path):
    kwargs = {"houses": (str(two_rooms_path),), "max_steps": 15}
    keys = ("coarse_map", "fine_map", "rgb", "bump")
    runs = []
    for workers in (0, 2):
        with EnvPool(kwargs, 2, workers, keys=keys) as pool:
            obs, _, infos = pool.reset([5, 6])
            trace = [obs]
            for t in range(15):
                obs, rewards, infos = pool.step([t % 6, (t * 5) % 6])
                trace.append({**obs, "r": rewards})
            runs.append((trace, infos))
    (ta, ia), (tb, ib) = runs
    assert ia == ib
    for a, b in zip(ta, tb):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert ta[0]["rgb"].shape == (2, 80, 80, 3) and ta[0]["rgb"].dtype == np.uint8


def test_worker_failure_is_one_line_error(tmp_path):
    with pytest.raises(ExploreNavError) as err:
        EnvPool({"houses": (str(tmp_path / "missing.json"),), "max_steps": 5}, 1, 1).reset([0])
    assert "env worker failed" in str(err.value) and "\n" not in str(err.value)
