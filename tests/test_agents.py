"""The baselines: frontier and oracle explore, straight turns on bumps, all are seeded, none peeks."""

from __future__ import annotations

import numpy as np
import pytest

from explorenav.agents import BASELINES, make_agent
from explorenav.agents.frontier import FrontierAgent, OracleAgent
from explorenav.agents.straight import MAX_TURNS, StraightAgent
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.houses.raster import house_raster
from explorenav.houses.schema import load_house
from explorenav.sim.actions import Action

ROOM0_START = (1.0, 1.5, 0.0)  # two_rooms: room 0 is [0, 4] x [0, 3], the door is at (4, 1.5)


class NoTruePose(dict):
    """An info dict whose true pose may not be read."""

    def __getitem__(self, key):
        if key == "pose":
            raise AssertionError("agent read the true pose")
        return super().__getitem__(key)

    def get(self, key, default=None):
        if key == "pose":
            raise AssertionError("agent read the true pose")
        return super().get(key, default)


def _run(path, agent, steps, start=ROOM0_START, noise_eta=0.0, seed=0):
    """Run `agent` for `steps`; returns (env, actions, infos)."""
    env = ExploreNavEnv(houses=(str(path),), max_steps=steps, noise_eta=noise_eta)
    obs, info = env.reset(seed=seed, options={"start_pose": start})
    agent.reset(obs, NoTruePose(info))
    actions, infos = [], [info]
    for _ in range(steps):
        actions.append(agent.act(obs))
        obs, _, _, _, info = env.step(actions[-1])
        infos.append(info)
    return env, actions, infos


@pytest.mark.parametrize(
    "make",
    [lambda path: FrontierAgent(seed=0), lambda path: OracleAgent(load_house(path), seed=0)],
    ids=["frontier", "oracle"],
)
def test_frontier_explores_both_rooms(two_rooms_path, make):
    env, _, infos = _run(two_rooms_path, make(two_rooms_path), 300)
    coverable_m2 = house_raster(load_house(two_rooms_path)).traversable_area_m2()
    assert infos[-1]["true_coverage_m2"] >= 0.9 * coverable_m2
    assert max(i["pose"][0] for i in infos) > 4.5  # went through the door into room 1
    env.close()


def test_frontier_maps_with_estimated_poses_only(two_rooms_path):
    agent = FrontierAgent(seed=0)
    env, _, _ = _run(two_rooms_path, agent, 200, noise_eta=0.1)
    assert env.agent_map is not env.true_map
    # Both grids sit on multiples of 0.05 m: compare the agent's map with the env's two maps.
    spec = env.agent_map.spec
    dr = round((spec.origin_y_m - agent.map.spec.origin_y_m) / spec.res_m)
    dc = round((spec.origin_x_m - agent.map.spec.origin_x_m) / spec.res_m)
    mine = agent.map.labels[dr : dr + spec.rows, dc : dc + spec.cols]
    same_as_estimated = np.mean(mine == env.agent_map.labels)
    same_as_true = np.mean(mine == env.true_map.labels)
    assert same_as_estimated > 0.999 and same_as_true < same_as_estimated - 0.005
    env.close()


def test_straight_turns_after_a_bump(box_path):
    agent = StraightAgent(seed=3)
    env, actions, infos = _run(box_path, agent, 30, start=(3.0, 2.0, 0.0))  # facing the x = 4 wall
    bumps = [i for i in range(30) if infos[i + 1]["collisions"] > infos[i]["collisions"]]
    first = bumps[0]
    assert all(a == Action.FORWARD for a in actions[: first + 1])
    turns = actions[first + 1 :]
    n = next(k for k, a in enumerate(turns) if a == Action.FORWARD)
    assert 1 <= n <= MAX_TURNS and len(set(turns[:n])) == 1 and turns[0] in (Action.TURN_LEFT, Action.TURN_RIGHT)
    env.close()


@pytest.mark.parametrize("name", ["straight", "frontier", "random"])
def test_agents_are_deterministic_for_a_seed(two_rooms_path, name):
    runs = [_run(two_rooms_path, make_agent(name, seed=s), 120, noise_eta=0.05)[1] for s in (5, 5)]
    assert runs[0] == runs[1]


def test_baselines_are_registered():
    assert {"straight", "frontier", "oracle"} <= set(BASELINES)
    assert make_agent("frontier", seed=1).name == "frontier"
    assert make_agent("straight", seed=1).name == "straight"
