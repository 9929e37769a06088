"""The gymnasium environment: API compliance, determinism, noise, vectorisation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import explorenav  # noqa: F401  (registers ExploreNav-v0)
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.errors import ExploreNavError


def test_env_checker_passes(two_rooms_path):
    env = gym.make("ExploreNav-v0", houses=(str(two_rooms_path),), max_steps=20)
    check_env(env.unwrapped, skip_render_check=False)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) >= {"coverage_m2", "true_coverage_m2", "collisions", "pose"}


def _rollout(path, seed, steps=40, **kw):
    env = ExploreNavEnv(houses=(str(path),), max_steps=steps, **kw)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace = [info["pose"]]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(int(rng.integers(6)))
        trace.append((*info["pose"], r, *obs["pose_estimate"]))
    return np.array(trace[1:]), obs


def test_same_seed_same_rollout(two_rooms_path):
    a, oa = _rollout(two_rooms_path, 7, noise_eta=0.05)
    b, ob = _rollout(two_rooms_path, 7, noise_eta=0.05)
    c, _ = _rollout(two_rooms_path, 8, noise_eta=0.05)
    assert np.array_equal(a, b)
    assert all(np.array_equal(oa[k], ob[k]) for k in oa)
    assert not np.array_equal(a[:, :3], c[:, :3])


def test_noise_separates_estimate_from_truth(two_rooms_path):
    exact, _ = _rollout(two_rooms_path, 3)
    assert np.allclose(exact[:, 0:3], exact[:, 4:7], atol=1e-5)  # eta = 0: estimate is the truth
    noisy, _ = _rollout(two_rooms_path, 3, noise_eta=0.1)
    assert not np.allclose(noisy[:, 0:2], noisy[:, 4:6], atol=1e-3)
    env = ExploreNavEnv(houses=(str(two_rooms_path),), noise_eta=0.1)
    env.reset(seed=0)
    assert env.agent_map is not env.true_map


def test_starts_are_seeded_and_reachable(two_rooms_path):
    env = ExploreNavEnv(houses=(str(two_rooms_path),))
    starts = [env.reset(seed=s)[1]["pose"] for s in range(20)]
    assert len({tuple(np.round(p, 6)) for p in starts}) == 20
    assert starts[3] == env.reset(seed=3)[1]["pose"]
    for x, y, _ in starts:
        assert env.sim.collider.is_free(x, y)
        assert 0.2 <= y <= 2.8 and 0.2 <= x <= 7.8
    # both rooms get starts (the largest region spans the door)
    assert min(p[0] for p in starts) < 4.0 < max(p[0] for p in starts)


@pytest.mark.parametrize("pose,message", [
    ((40.0, 1.5, 0.0), "lies outside every room of the house"),  # beyond the walls, where nothing collides
    ((-0.5, -0.5, 0.0), "lies outside every room of the house"),
    ((float("nan"), 1.5, 0.0), "is not finite"),
    ((0.02, 1.5, 0.0), "collides with the house"),  # inside the room, in the wall's thickness
])
def test_a_given_start_pose_must_be_free_floor_inside_the_house(two_rooms_path, pose, message):
    env = ExploreNavEnv(houses=(str(two_rooms_path),))
    with pytest.raises(ExploreNavError, match=message):
        env.reset(seed=0, options={"start_pose": pose})
    obs, info = env.reset(seed=0, options={"start_pose": (1.0, 1.5, 0.0)})  # the env is still usable
    assert info["pose"] == (1.0, 1.5, 0.0)


def test_async_vector_env(two_rooms_path):
    envs = gym.vector.AsyncVectorEnv(
        [lambda: gym.make("ExploreNav-v0", houses=(str(two_rooms_path),), max_steps=5) for _ in range(2)]
    )
    obs, info = envs.reset(seed=[1, 2])
    assert obs["rgb"].shape == (2, 80, 80, 3)
    truncated = []
    for _ in range(6):  # crosses the truncation: autoreset
        obs, rew, term, trunc, info = envs.step(np.array([0, 4]))
        truncated.append(trunc.tolist())
    assert truncated == [[False, False]] * 4 + [[True, True], [False, False]]  # max_steps 5 truncates, never terminates
    # the step after the truncation is the next episode's reset (gymnasium's next-step autoreset): step 0, no reward
    assert info["step"].tolist() == [0, 0] and rew.tolist() == [0.0, 0.0] and not term.any()
    assert obs["coarse_map"].shape == (2, 80, 80, 3)
    envs.close()


def test_unknown_setting_is_one_line_error(two_rooms_path):
    with pytest.raises(ExploreNavError, match="noise_eta"):
        ExploreNavEnv(houses=(str(two_rooms_path),), noise_eta=2.0)
    with pytest.raises(ExploreNavError, match="colour: unknown key"):
        ExploreNavEnv(houses=(str(two_rooms_path),), colour="red")


def test_coarse_crop_shows_explored_area_around_agent(two_rooms_path):
    env = ExploreNavEnv(houses=(str(two_rooms_path),))
    obs, _ = env.reset(seed=0, options={"start_pose": (1.0, 1.5, 0.0)})
    for _ in range(40):  # turn on the spot: a full circle
        obs, *_ = env.step(4)
    coarse = obs["coarse_map"].astype(int)
    # 0.5 m per pixel; the house is 8 m x 3 m, so all that is known lies within 16 px of the centre
    known = (coarse != 255).any(axis=2)
    rows, cols = np.nonzero(known)
    assert known.sum() > 10
    assert np.abs(rows - 39.5).max() <= 16 and np.abs(cols - 39.5).max() <= 16
    # the agent faces +x again: the second room (x in 4..8) is up in the crop
    assert (rows < 39.5).sum() > (rows > 39.5).sum()
