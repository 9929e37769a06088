"""The paper's truncated-Gaussian odometry noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from explorenav.env.explore_env import ExploreNavEnv
from explorenav.sim.odometry import NoisyOdometry, standard_truncated_normal
from explorenav.sim.pose import Pose2


def test_truncated_normal_statistics():
    z = standard_truncated_normal(np.random.default_rng(0), 200_000)
    assert np.abs(z).max() <= 1.0
    ref = stats.truncnorm(-1.0, 1.0)
    assert z.std() == pytest.approx(ref.std(), rel=0.01)  # ~0.540, not 1: truncation, not clipping
    assert abs(z.mean()) < 0.005
    # truncation leaves no pile-up at the bounds, unlike clipping would
    assert np.mean(np.abs(z) > 0.99) < 0.01


def test_noise_scales_and_clips_per_component():
    eta = 0.1
    odo = NoisyOdometry(eta, np.random.default_rng(1))
    errs = []
    for _ in range(20_000):
        est = odo.step(Pose2(0.0, 0.0, 0.0), 0.25, 0.0, 0.0)
        errs.append((est.x_m - 0.25, est.y_m, est.yaw_rad))
    errs = np.array(errs)
    scale = np.array([0.25, 0.25, math.radians(9)]) * eta
    assert (np.abs(errs) <= scale * (1 + 1e-9)).all()
    assert errs.std(axis=0) / scale == pytest.approx([stats.truncnorm(-1, 1).std()] * 3, rel=0.03)


def test_zero_noise_is_exact_and_errors_compound():
    exact = NoisyOdometry(0.0, np.random.default_rng(2))
    noisy = NoisyOdometry(0.05, np.random.default_rng(2))
    a = b = Pose2(1.0, 2.0, 0.3)
    drift = []
    for k in range(400):
        motion = (0.25, 0.0, 0.0) if k % 3 else (0.0, 0.0, math.radians(9))
        a = exact.step(a, *motion)
        b = noisy.step(b, *motion)
        drift.append(math.hypot(a.x_m - b.x_m, a.y_m - b.y_m))
    truth = Pose2(1.0, 2.0, 0.3)
    for k in range(400):
        truth = truth.moved(*((0.25, 0.0, 0.0) if k % 3 else (0.0, 0.0, math.radians(9))))
    assert a == pytest.approx(truth, abs=1e-12)
    assert np.mean(drift[300:]) > np.mean(drift[:100])  # compounding


def test_same_seed_same_noise_at_every_eta():
    p = [NoisyOdometry(eta, np.random.default_rng(5)).step(Pose2(0, 0, 0), 0.25, 0, 0) for eta in (0.02, 0.04)]
    # identical standard draws, scaled: the 4% error is exactly twice the 2% error
    assert (p[1].x_m - 0.25) == pytest.approx(2 * (p[0].x_m - 0.25))


def test_episode_streams_are_independent(box_path):
    """One seed, separate streams: drawing from the reward stream moves neither the start nor the noise,
    the noise level does not move the start, and the agent's stream is none of the env's."""
    from explorenav.seeding import STREAMS, agent_seed, episode_streams

    def estimates(eta: float, drain_reward: int) -> tuple:
        env = ExploreNavEnv(houses=(str(box_path),), noise_eta=eta, max_steps=20)
        _, info = env.reset(seed=7)
        env.reward_rng.random(drain_reward)
        est = [env.step(a)[0]["pose_estimate"].tolist() for a in [0, 4, 0, 5, 2] * 4]
        env.close()
        return info["pose"], est

    start, est = estimates(0.1, 0)
    start_drained, est_drained = estimates(0.1, 1000)
    assert start == start_drained and est == est_drained
    assert estimates(0.0, 0)[0] == start  # the start does not depend on the noise level
    draws = {name: rng.random(4).tolist() for name, rng in episode_streams(7).items()}
    assert len({tuple(v) for v in draws.values()}) == len(STREAMS)
    assert np.random.default_rng(agent_seed(7)).random(4).tolist() not in draws.values()
    assert np.random.default_rng(7).random(4).tolist() not in draws.values()  # not the bare seed's bits
