"""The baselines: both frontiers and the oracle explore, straight turns on bumps, all are seeded, none peeks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorenav.agents import BASELINES
from explorenav.tasks.agents import make_agent
from explorenav.agents.frontier import REACH_M, PaperFrontierAgent
from explorenav.agents.frontier_tuned import FrontierAgent
from explorenav.agents.oracle import OracleAgent
from explorenav.agents.straight import MAX_TURNS, StraightAgent
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.houses.geometry import rotated_house, rotated_pose
from explorenav.houses.raster import house_raster
from explorenav.houses.schema import load_house
from explorenav.houses.world import World
from explorenav.mapping.occupancy import OCCUPIED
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
    [lambda path: PaperFrontierAgent(seed=0), lambda path: FrontierAgent(seed=0), lambda path: OracleAgent(World(load_house(path)), seed=0)],
    ids=["frontier", "frontier_tuned", "oracle"],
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
    # The agent maps in its own frame: the start estimate (1.0, 1.5), facing +x as the env's frame
    # does, so its grid is the env's shifted by a whole number of 0.05 m cells.
    spec = env.agent_map.spec
    own = agent.map.occupancy
    assert agent.map.frame == pytest.approx(ROOM0_START)
    dr = round((spec.origin_y_m - own.spec.origin_y_m - agent.map.frame[1]) / spec.res_m)
    dc = round((spec.origin_x_m - own.spec.origin_x_m - agent.map.frame[0]) / spec.res_m)
    mine = own.labels[dr : dr + spec.rows, dc : dc + spec.cols]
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


@pytest.mark.parametrize("name", ["straight", "frontier", "frontier_tuned", "random"])
def test_agents_are_deterministic_for_a_seed(two_rooms_path, name):
    runs = [_run(two_rooms_path, make_agent(name, seed=s), 120, noise_eta=0.05)[1] for s in (5, 5)]
    assert runs[0] == runs[1]


def test_baselines_are_registered():
    assert {"straight", "frontier", "frontier_tuned", "oracle"} <= set(BASELINES)
    assert make_agent("frontier", seed=1).name == "frontier" and isinstance(make_agent("frontier"), PaperFrontierAgent)
    assert make_agent("frontier_tuned", seed=1).name == "frontier_tuned"
    assert make_agent("straight", seed=1).name == "straight"


# -- the paper's frontier ---------------------------------------------------------------------------
def test_paper_frontier_reaches_its_sampled_points(box_path):
    agent = PaperFrontierAgent(seed=2)
    env, _, infos = _run(box_path, agent, 150, start=(1.0, 1.0, 0.0))
    assert agent.points_reached >= 2  # sampled, walked to, reached, sampled again
    # most of the box; the last corners wait for a draw to land on them, as the paper's rule makes it
    assert infos[-1]["true_coverage_m2"] >= 0.75 * house_raster(load_house(box_path)).traversable_area_m2()
    env.close()


def _paper_frontier_after_one_step(box_path):
    """(agent, env, obs): the paper's frontier in the box after its first step from (1, 1), facing +x."""
    agent = PaperFrontierAgent(seed=0)
    env = ExploreNavEnv(houses=(str(box_path),), max_steps=5)
    obs, info = env.reset(seed=0, options={"start_pose": (1.0, 1.0, 0.0)})
    agent.reset(obs, NoTruePose(info))
    agent.act(obs)
    return agent, env, obs


def test_paper_frontier_resamples_an_unreachable_point(box_path):
    agent, env, obs = _paper_frontier_after_one_step(box_path)
    first = agent.follower.target
    assert first is not None and agent.samples_drawn >= 1
    # Wall the target in on the agent's map: the next replan finds it unreachable and samples anew.
    r, c = (int(v) for v in agent.map.spec.world_to_cell(*first))
    agent.map.pooled[r - 3 : r + 4, c - 3 : c + 4] = OCCUPIED
    agent.steps_since_plan = 8
    drawn = agent.samples_drawn
    agent.act(obs)
    target = agent.follower.target
    assert agent.samples_drawn > drawn and target != first
    assert target is None or math.dist(target, first) > 0.1
    env.close()


def test_paper_frontier_counts_a_point_reached_within_reach(box_path):
    agent, env, obs = _paper_frontier_after_one_step(box_path)
    agent.follower.target = (0.5 * REACH_M, 0.0)  # in the agent's frame: just ahead of it
    agent.act(obs)
    assert agent.points_reached == 1
    env.close()


# -- a house turned on the floor is the same house ----------------------------------------------------
@pytest.mark.parametrize("name", ["frontier", "frontier_tuned", "frontier_pg"])
def test_map_based_agents_explore_a_rotated_house_as_the_upright_one(two_rooms_path, tmp_path, name):
    """The house and the start turned by 17 deg: an agent that maps in its own frame sees the same views,
    so it takes the same actions and covers the same floor (up to the raster of the turned walls)."""
    house = load_house(two_rooms_path)
    angle = math.radians(17)
    turned = tmp_path / "turned.json"
    turned.write_text(rotated_house(house, angle).model_dump_json(by_alias=True))
    start = (1.0, 1.5, 0.3)
    runs = []
    for path, pose in ((two_rooms_path, start), (turned, rotated_pose(start, house, angle))):
        _, actions, infos = _run(path, make_agent(name, seed=4), 150, start=pose)
        runs.append((actions, infos[-1]["true_coverage_m2"]))
    (a_up, cov_up), (a_turned, cov_turned) = runs
    same = next((k for k, (x, y) in enumerate(zip(a_up, a_turned)) if x != y), len(a_up))
    assert same >= 100, f"actions differ from step {same}"
    assert cov_turned == pytest.approx(cov_up, rel=0.03)
