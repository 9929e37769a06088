"""A minimal custom agent for ExploreNav's benchmark (docs/python.md).

    explorenav eval --task coverage --agent examples/agents/bump_turn.py:BumpTurnAgent --agent-arg turns=10

Forward until a bump, then `turns` turns of 9 degrees, all to one side drawn at
random. ExploreNav calls the factory once per episode, with `seed=` the episode's
agent seed because this class takes one, so the benchmark's numbers repeat.
"""

import numpy as np

FORWARD, TURN_LEFT, TURN_RIGHT = 0, 4, 5  # ExploreNav-v0's action ids


class BumpTurnAgent:
    def __init__(self, turns: int = 10, seed: int = 0):
        self.turns = turns
        self.rng = np.random.default_rng(seed)

    def reset(self, obs: dict, info: dict) -> None:
        self.turns_left, self.turn = 0, TURN_LEFT

    def act(self, obs: dict) -> int:
        if obs["bump"][0] > 0 and self.turns_left == 0:
            self.turns_left = self.turns
            self.turn = int(self.rng.choice([TURN_LEFT, TURN_RIGHT]))
        if self.turns_left > 0:
            self.turns_left -= 1
            return self.turn
        return FORWARD
