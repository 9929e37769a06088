"""The paper's random baseline: a uniform random primitive every step."""

from __future__ import annotations

import numpy as np

from explorenav.sim.actions import NUM_ACTIONS


class RandomAgent:
    name = "random"

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def reset(self, obs, info) -> None:
        pass

    def act(self, obs) -> int:
        return int(self.rng.integers(NUM_ACTIONS))
