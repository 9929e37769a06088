"""The episode the map-snapshot figures draw (explorenav.figures.paper.map_snapshots draws it).

One episode on SNAPSHOT_HOUSE, recording the true map at four times (steps/10, /4, /2, steps)
and the policy inputs at steps/10 and 10 steps later. The agent is the shipped learned one
(IL+RL Map+RGB), as in the paper; without its checkpoint, frontier.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from explorenav.houses.schema import House
from explorenav.mapping.grid import GridSpec

SNAPSHOT_CHECKPOINT = Path("checkpoints/cpu/il_rl_map_rgb/ppo/last.pt")
SNAPSHOT_FALLBACK = "frontier"
SNAPSHOT_STEPS = 1000
SNAPSHOT_HOUSE = Path("test/test_000.json")  # under the house root
POLICY_INPUT_KEYS = ("rgb", "coarse_map", "fine_map")


@dataclass
class SnapshotEpisode:
    """What the figures draw. poses: trajectory rows as dicts (explorenav.tasks.rollout.TRAJECTORY_FIELDS),
    step 0 first; maps: step -> the true map; inputs: step -> the policy's observation crops."""

    spec: str  # the agent played
    missing: Path | None  # the learned agent's checkpoint, when it was not found (the fallback played)
    house: House
    grid: GridSpec
    steps: int
    poses: list[dict]
    maps: dict[int, np.ndarray]
    inputs: dict[int, dict[str, np.ndarray]]


class _Recorder:
    """A run_episode recorder: the true map at `map_steps`, the policy inputs at `input_steps`."""

    def __init__(self, env, map_steps: set[int], input_steps: set[int]):
        self.env, self.map_steps, self.input_steps = env, map_steps, input_steps
        self.maps: dict[int, np.ndarray] = {}
        self.inputs: dict[int, dict[str, np.ndarray]] = {}

    def add(self, obs: dict, info: dict) -> None:
        t = info["step"]
        if t in self.map_steps:
            self.maps[t] = self.env.map_view("true")[0]
        if t in self.input_steps:
            self.inputs[t] = {k: obs[k].copy() for k in POLICY_INPUT_KEYS}


def snapshot_episode(houses: Path, agent: str | None = None, steps: int | None = None) -> SnapshotEpisode | str:
    """Play the snapshot episode on HOUSES/SNAPSHOT_HOUSE; a string says why it cannot be played.

    `agent`: a baseline name or checkpoint (default: SNAPSHOT_CHECKPOINT if it exists, else frontier);
    `steps` (at least 10; default SNAPSHOT_STEPS): the episode length.
    """
    from explorenav.env.explore_env import ExploreNavEnv
    from explorenav.houses.schema import load_house
    from explorenav.houses.world import World
    from explorenav.seeding import agent_seed
    from explorenav.tasks.agents import make_agent
    from explorenav.tasks.rollout import run_episode

    path = houses / SNAPSHOT_HOUSE
    if not path.is_file():
        return f"{path} missing (run `explorenav houses generate --split test`)"
    steps = SNAPSHOT_STEPS if steps is None else steps
    missing = agent is None and not SNAPSHOT_CHECKPOINT.is_file()
    spec = agent or (SNAPSHOT_FALLBACK if missing else str(SNAPSHOT_CHECKPOINT))
    house = load_house(path)
    env = ExploreNavEnv(houses=(str(path),), max_steps=steps)
    recorder = _Recorder(env, {steps // 10, steps // 4, steps // 2, steps}, {steps // 10, steps // 10 + 10})
    try:
        record = run_episode(env, make_agent(spec, seed=agent_seed(0), world=World(house)), steps, seed=0, recorder=recorder)
        grid = env.map_view("true")[1]
    finally:
        env.close()
    poses = [r._asdict() for r in record.rows]
    return SnapshotEpisode(spec, SNAPSHOT_CHECKPOINT if missing else None, house, grid, steps, poses, recorder.maps, recorder.inputs)
