"""`explorenav probe curiosity`: the forward-model error, by action, on held-out episodes."""

from __future__ import annotations

import numpy as np
import pytest

from explorenav.errors import ExploreNavError
from explorenav.learn.curiosity_probe import Transitions, load_rollouts, probe, save_rollouts
from explorenav.learn.recipe import CuriosityConfig


def _predictable_and_not(episodes: int = 8, steps: int = 20, size: int = 80) -> Transitions:
    """Frames from a set of 6 views: action 4 (turn_left) keeps the view; action 5 (turn_right) jumps to a
    random one of them."""
    rng = np.random.default_rng(0)
    views = rng.integers(0, 256, (6, size, size, 3), dtype=np.uint8)
    rgb = np.empty((steps + 1, episodes, size, size, 3), np.uint8)
    actions = np.tile(np.array([4, 5]), steps // 2)[:, None].repeat(episodes, axis=1)
    for e in range(episodes):
        view = rng.integers(6)
        rgb[0, e] = views[view]
        for t in range(steps):
            view = view if actions[t, e] == 4 else rng.integers(6)
            rgb[t + 1, e] = views[view]
    bumped = np.zeros((steps, episodes), bool)
    bumped[::4] = True  # every other turn_left "bumped": its frame does not change either
    return Transitions(rgb, actions, bumped)


def test_curiosity_pays_for_what_the_forward_model_cannot_predict(tmp_path):
    data = _predictable_and_not()
    report = probe(data, CuriosityConfig(epochs=5, batch_size=64, lr=1e-3), batch_episodes=2, holdout=2, passes=10)
    left, right = report["by_action"]["turn_left"], report["by_action"]["turn_right"]
    assert left["count"] == right["count"] == 20 and report["transitions"] == 40
    assert right["mean_error"] > 2 * left["mean_error"] and right["share_of_reward"] > 0.6
    assert report["by_action"]["forward"] == {"mean_error": None, "count": 0, "share_of_reward": 0.0}
    assert report["by_bump"]["bumped"]["count"] == 10
    assert sum(g["share_of_reward"] for g in report["by_action"].values()) == pytest.approx(1.0)
    path = tmp_path / "r.npz"
    save_rollouts(path, data)
    back = load_rollouts(path, episodes=8, steps=20)
    np.testing.assert_array_equal(back.rgb, data.rgb)
    with pytest.raises(ExploreNavError, match="holds 8 episodes of 20 steps, not 4 of 20"):
        load_rollouts(path, episodes=4, steps=20)
    (tmp_path / "bad.npz").write_text("not a zip")
    with pytest.raises(ExploreNavError, match="bad.npz: not a rollouts file"):
        load_rollouts(tmp_path / "bad.npz", 8, 20)
