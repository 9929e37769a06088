"""The robot-vacuum baseline: drive straight, and turn away at random after every bump."""

from __future__ import annotations

import numpy as np

from explorenav.sim.actions import Action

MAX_TURNS = 20  # 20 x 9 deg = 180 deg


class StraightAgent:
    """Forward until a bump; then n ~ Uniform{1, ..., MAX_TURNS} turns of 9 deg (9-180 deg),
    all left or all right with probability 1/2; then forward again.

    Uses only obs["bump"].
    """

    name = "straight"

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.turns_left = 0
        self.turn = Action.TURN_LEFT

    def reset(self, obs, info) -> None:
        self.turns_left = 0

    def act(self, obs) -> int:
        if self.turns_left == 0 and obs["bump"][0] == 1:
            self.turns_left = int(self.rng.integers(1, MAX_TURNS + 1))
            self.turn = Action.TURN_LEFT if self.rng.random() < 0.5 else Action.TURN_RIGHT
        if self.turns_left > 0:
            self.turns_left -= 1
            return int(self.turn)
        return int(Action.FORWARD)
