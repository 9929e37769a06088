"""The PPO stage's rewards: extrinsic locations (learn/rewards.py) and curiosity (learn/curiosity.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from explorenav.env.explore_env import ExploreNavEnv
from explorenav.houses.raster import house_raster
from explorenav.houses.schema import load_house
from explorenav.learn.rewards import ExtrinsicReward

torch.set_num_threads(1)


def test_extrinsic_locations_spread_evenly_and_pay_once(two_rooms_path):
    house = load_house(two_rooms_path)
    free_m2 = house_raster(house).traversable_area_m2()
    for density in (1.0, 4.0):
        env = ExtrinsicReward(ExploreNavEnv(houses=(str(two_rooms_path),), max_steps=200), density, 0.5, None, bump_penalty=True)
        obs, info = env.reset(seed=1)
        n = info["extrinsic_locations"]
        assert abs(n - density * free_m2) <= 0.25 * density * free_m2 + 2
        rng = np.random.default_rng(0)
        total, collected0 = 0.0, info["extrinsic_collected"]
        for _ in range(200):
            obs, r, _, _, info = env.step(int(rng.choice([0, 0, 0, 4, 5, 2, 3])))
            total += r
        gained = info["extrinsic_collected"] - collected0
        assert gained > 0 and info["extrinsic_collected"] <= n
        assert total == pytest.approx(gained * 0.2 / density - 0.006 * info["collisions"], abs=1e-6)


def test_curiosity_rewards_and_forward_model_learns():
    from explorenav.learn.curiosity import Curiosity
    from explorenav.learn.recipe import CuriosityConfig

    torch.manual_seed(0)
    cur = Curiosity(CuriosityConfig(feature_size=32, hidden=64, lr=1e-3, batch_size=64), 0.99, torch.device("cpu"), 80)
    rgb = torch.randint(0, 256, (21, 2, 80, 80, 3), dtype=torch.uint8)
    actions = torch.randint(0, 6, (20, 2))
    r, feats = cur.rewards(rgb, actions)
    assert r.shape == (20, 2) and torch.isfinite(r).all() and (r >= 0).all()
    frozen = [p.clone() for p in cur.phi.parameters()]
    losses = [cur.update(feats, actions, torch.Generator().manual_seed(i)) for i in range(30)]
    assert losses[-1] < losses[0]
    assert all(torch.equal(a, b) for a, b in zip(frozen, cur.phi.parameters()))  # the feature space is fixed
    r2, _ = cur.rewards(rgb, actions)
    assert float(r2.mean()) < float(r.mean())  # seen transitions become less surprising
