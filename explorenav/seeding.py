"""One episode seed, independent random streams.

An episode's seed spawns one child stream per consumer (numpy's
SeedSequence.spawn), so drawing more from one never moves another: the start
pose (house choice and start), the odometry noise, the agent (random actions,
straight's turn counts, frontier's samples, a policy's action sampling) and
the reward (the extrinsic reward's lattice offset). The env draws the start,
noise and reward streams itself; whoever runs an agent seeds it with
`agent_seed(episode_seed)`.
"""

from __future__ import annotations

import numpy as np

STREAMS = ("start", "noise", "agent", "reward")


def episode_streams(seed: int) -> dict[str, np.random.Generator]:
    """name -> Generator, one independent stream per name of STREAMS."""
    children = np.random.SeedSequence(int(seed)).spawn(len(STREAMS))
    return {name: np.random.default_rng(child) for name, child in zip(STREAMS, children)}


def agent_seed(seed: int) -> int:
    """The integer seed of an episode's agent stream (< 2**63), for agents that take an int seed."""
    child = np.random.SeedSequence(int(seed)).spawn(len(STREAMS))[STREAMS.index("agent")]
    return int(child.generate_state(2, np.uint64)[0] >> np.uint64(1))
