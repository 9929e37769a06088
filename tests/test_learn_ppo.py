"""PPO (learn/ppo.py, learn/acting.py): GAE and the clipped loss against hand-computed values, the one
rollout loop in each place it runs, and the per-episode action streams."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from learn_helpers import tiny_sets

from explorenav.env.explore_env import ExploreNavEnv, observation_space
from explorenav.learn.ppo import RolloutBuffer, compute_gae, ppo_loss
from explorenav.learn.recipe import PPOStage

torch.set_num_threads(1)

ROOT = Path(__file__).resolve().parent.parent


def test_gae_by_hand():
    """Two steps, one episode, gamma 0.5, lambda 0.5:
    delta_1 = r_1 + g V_2 - V_1 = 1 + 0.5*4 - 2 = 1;  A_1 = delta_1 = 1
    delta_0 = r_0 + g V_1 - V_0 = 0 + 0.5*2 - 1 = 0;  A_0 = delta_0 + g l A_1 = 0.25
    Without the bootstrap V_2 counts as 0: delta_1 = 1 - 2 = -1, A_1 = -1, A_0 = 0 - 0.25 = -0.25."""
    rewards = torch.tensor([[0.0], [1.0]])
    values = torch.tensor([[1.0], [2.0], [4.0]])
    adv, ret = compute_gae(rewards, values, gamma=0.5, lam=0.5, bootstrap=True)
    assert adv[:, 0].tolist() == [0.25, 1.0]
    assert ret[:, 0].tolist() == [1.25, 3.0]  # returns = advantages + V(s_t)
    adv, ret = compute_gae(rewards, values, gamma=0.5, lam=0.5, bootstrap=False)
    assert adv[:, 0].tolist() == [-0.25, -1.0] and ret[:, 0].tolist() == [0.75, 1.0]


def test_gae_columns_are_independent_episodes():
    rewards = torch.tensor([[1.0, 0.0], [0.0, 2.0]])
    values = torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    adv, _ = compute_gae(rewards, values, gamma=1.0, lam=1.0, bootstrap=True)
    assert adv.tolist() == [[1.0, 2.0], [0.0, 2.0]]  # with gamma = lambda = 1: the rewards still to come


def _cfg(**kw) -> PPOStage:
    return PPOStage(kind="ppo", **{"clip": 0.2, "value_coef": 0.5, "entropy_coef": 0.01, "normalize_advantages": False, "value_loss": "mse", **kw})


def test_ppo_loss_by_hand():
    """Two actions with logits (0, 0): pi = 1/2 each, entropy ln 2, logp = -ln 2.
    Sample 1: old logp = ln(1/4), so ratio 2, advantage 1: min(2*1, 1.2*1) = 1.2 (clipped).
    Sample 2: old logp = ln(1/2), so ratio 1, advantage -1: min(-1, -1) = -1.
    pg_loss = -(1.2 - 1)/2 = -0.1; value loss (mse) = ((1-0)^2 + (0-2)^2)/2 = 2.5;
    loss = -0.1 + 0.5*2.5 - 0.01*ln 2."""
    logits = torch.zeros(2, 2)
    values = torch.tensor([1.0, 0.0])
    actions = torch.tensor([0, 1])
    old_logp = torch.log(torch.tensor([0.25, 0.5]))
    advantages = torch.tensor([1.0, -1.0])
    returns = torch.tensor([0.0, 2.0])
    loss, stats = ppo_loss(logits, values, actions, old_logp, advantages, returns, _cfg())
    assert stats["pg_loss"] == pytest.approx(-0.1)
    assert stats["value_loss"] == pytest.approx(2.5)
    assert stats["entropy"] == pytest.approx(math.log(2))
    assert float(loss) == pytest.approx(-0.1 + 0.5 * 2.5 - 0.01 * math.log(2))
    assert stats["clip_frac"] == pytest.approx(0.5)  # |ratio - 1| > clip for sample 1 only
    # approx_kl = mean((ratio - 1) - log ratio) = ((1 - ln 2) + 0) / 2
    assert stats["approx_kl"] == pytest.approx((1 - math.log(2)) / 2)
    huber = ppo_loss(logits, values, actions, old_logp, advantages, returns, _cfg(value_loss="huber"))[1]
    assert huber["value_loss"] == pytest.approx((0.5 + 1.5) / 2)  # smooth L1: 0.5 x^2 below 1, |x| - 0.5 above


def test_ppo_loss_normalises_advantages_within_the_chunk():
    """Advantages (1, 3) normalise to (-1/sqrt 2, 1/sqrt 2) (std with Bessel's correction: sqrt 2)."""
    logits, values, actions = torch.zeros(2, 2), torch.zeros(2), torch.tensor([0, 1])
    old_logp = torch.log(torch.tensor([0.5, 0.5]))  # ratio 1: pg_loss = -mean(normalised advantages) = 0
    _, stats = ppo_loss(logits, values, actions, old_logp, torch.tensor([1.0, 3.0]), torch.zeros(2), _cfg(normalize_advantages=True))
    assert stats["pg_loss"] == pytest.approx(0.0, abs=1e-6)
    _, raw = ppo_loss(logits, values, actions, old_logp, torch.tensor([1.0, 3.0]), torch.zeros(2), _cfg())
    assert raw["pg_loss"] == pytest.approx(-2.0)


def test_buffer_shapes_come_from_the_env_observation_space():
    buf = RolloutBuffer.allocate(5, 3, observation_space(64), ("bump", "coarse_map", "rgb"), "cpu")
    assert buf.obs["rgb"].shape == (6, 3, 64, 64, 3) and buf.obs["rgb"].dtype == torch.uint8
    assert buf.obs["coarse_map"].shape == (6, 3, 80, 80, 3) and buf.obs["bump"].dtype == torch.float32
    assert buf.actions.shape == (5, 3) and buf.values.shape == (6, 3) and buf.starts[0].all() and not buf.starts[1:].any()


@pytest.mark.parametrize("acting,workers", [("learner", 2), ("workers", 0), ("workers", 2)])
def test_rollout_matches_in_process_learner_rollout(two_rooms_path, tmp_path, acting, workers):
    """Pipelined learner-side acting over 2 workers, and copies of the policy playing in this process or
    in 2 workers, all fill the buffer that the learner acting for 4 in-process episodes fills."""
    from explorenav.learn.ppo import PPOTrainer, episode_seeds
    from explorenav.learn.train import resolve_recipe

    bufs = []
    for mode, w in (("learner", 0), (acting, workers)):
        sets = tiny_sets(two_rooms_path, steps=12, rollouts=2, n_envs=2, bc=False) + [f"ppo.workers={w}", "ppo.init=scratch", f"ppo.acting={mode}"]
        recipe = resolve_recipe(ROOT / "recipes/cpu/rl_map_rgb.yaml", sets)
        trainer = PPOTrainer(recipe, tmp_path / f"{mode}{w}")
        try:
            trainer.open_pool()
            assert len(trainer.pool.groups) == max(w, 1)
            trainer.collect(0)
        finally:
            trainer.close()
        bufs.append(trainer.buf)
    a, b = bufs
    for k in a.obs:
        assert torch.equal(a.obs[k], b.obs[k]), k
    assert torch.equal(a.actions, b.actions) and torch.equal(a.rewards, b.rewards)
    assert len(set(a.actions[:, 0].tolist())) > 1  # a real policy's samples, not one action
    # other batch sizes through the network: equal up to float summation order
    assert torch.allclose(a.values, b.values, atol=1e-5) and torch.allclose(a.logp, b.logp, atol=1e-5)
    assert a.episode_stats == b.episode_stats and len(a.episode_stats) == 4
    # column j = rollout j // 2, env j % 2 keeps its documented reset seed
    env = ExploreNavEnv(houses=(str(two_rooms_path),), max_steps=12)
    for j in range(4):
        obs, _ = env.reset(seed=episode_seeds(0, 0, j // 2, 2)[j % 2])
        assert np.array_equal(obs["rgb"], a.obs["rgb"][0, j].numpy())
    env.close()


def test_sampled_actions_follow_the_softmax_and_their_own_streams():
    from explorenav.learn.acting import sample_actions

    logits = torch.log(torch.tensor([[0.7, 0.1, 0.1, 0.05, 0.05, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]))
    rngs = [np.random.default_rng(1), np.random.default_rng(2)]
    draws = np.array([sample_actions(logits, rngs)[0] for _ in range(4000)])
    freq = np.bincount(draws[:, 0], minlength=6) / len(draws)
    assert np.allclose(freq, [0.7, 0.1, 0.1, 0.05, 0.05, 0.0], atol=0.025)
    assert (draws[:, 1] == 5).all()  # a zero-probability action is never drawn
    _, logp = sample_actions(logits, [np.random.default_rng(3)] * 2)
    assert logp[1] == pytest.approx(0.0)
    # column 0's draws do not depend on what column 1 draws
    again = [sample_actions(logits[:1], [r])[0][0] for r in [np.random.default_rng(1)] for _ in range(4000)]
    assert np.array_equal(np.array(again), draws[:, 0])
