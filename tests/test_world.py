"""Geometry, physics and mapping of the simulated world, on tiny houses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import box_room, save, two_rooms

from explorenav.camera import CameraModel
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.houses.world import World
from explorenav.mapping.egocentric import fine_crop, label_crop
from explorenav.mapping.grid import GridSpec
from explorenav.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from explorenav.sim.actions import Action
from explorenav.sim.pose import Pose2
from explorenav.sim.simulator import Simulator

STEP = 0.25


def test_render_depth_of_wall_ahead():
    sim = Simulator(World(box_room()))
    sim.reset(Pose2(2.0, 2.0, 0.0))  # inner face of the east wall is at x = 3.95
    rgb, depth = sim.render()
    assert rgb.shape == (80, 80, 3) and rgb.dtype == np.uint8
    assert depth[40, 40] == pytest.approx(1.95, abs=0.01)
    # z-depth of a plane facing the camera is the same in every column
    assert np.allclose(depth[35:45, :], 1.95, atol=0.01)


def test_wall_two_metres_ahead_lands_in_expected_cells():
    house = box_room(6.0, 6.0)
    sim = Simulator(World(house))
    sim.reset(Pose2(3.95, 3.0, 0.0))  # east wall's inner face at x = 5.95, 2 m ahead
    _, depth = sim.render()
    occ = OccupancyMap(GridSpec.covering(house.meta.bounds, 0.05, 1.0), sim.camera)
    occ.update(depth, *sim.pose)
    row, col = occ.spec.world_to_cell(np.array([5.97]), np.array([3.0]))
    assert occ.labels[row[0], col[0]] == OCCUPIED
    # within the 60 deg view the wall spans y in 3 -/+ 2 tan(30 deg) = [1.85, 4.15]
    ys = np.arange(2.0, 4.0, 0.05)
    rows, cols = occ.spec.world_to_cell(np.full_like(ys, 5.97), ys)
    assert np.all(occ.labels[rows, cols] == OCCUPIED)
    # the floor is first visible 1.73 m ahead: nothing is known right in front of the agent
    r, c = occ.spec.world_to_cell(np.array([4.5]), np.array([3.0]))
    assert occ.labels[r[0], c[0]] == UNKNOWN
    r, c = occ.spec.world_to_cell(np.array([5.8]), np.array([3.0]))
    assert occ.labels[r[0], c[0]] == FREE
    # nothing beyond the wall
    r, c = occ.spec.world_to_cell(np.array([6.3]), np.array([3.0]))
    assert occ.labels[r[0], c[0]] == UNKNOWN


def test_coverage_never_decreases(box_path):
    env = ExploreNavEnv(houses=(str(box_path),), max_steps=60)
    obs, info = env.reset(seed=3, options={"start_pose": (1.0, 2.0, 0.0)})  # the far wall 3 m ahead
    last = info["true_coverage_m2"]
    rng = np.random.default_rng(0)
    for _ in range(60):
        obs, reward, term, trunc, info = env.step(int(rng.integers(6)))
        assert info["true_coverage_m2"] >= last
        last = info["true_coverage_m2"]
    assert trunc and not term
    assert last > 2.0


def test_fine_crop_places_obstacle_and_follows_turns():
    # A pillar 1.0 m ahead of the agent, seen once and mapped.
    pillar = {"room": 0, "category": "pillar", "center": (4.0, 3.0), "size_m": (0.4, 0.4, 1.5), "yaw_rad": 0.0, "rgb": (0.2, 0.2, 0.8)}
    house = box_room(7.0, 6.0, [pillar])
    occ = OccupancyMap(GridSpec.covering(house.meta.bounds, 0.05, 1.0), CameraModel())
    sim = Simulator(World(house))
    sim.reset(Pose2(2.3, 3.0, 0.0))  # pillar's near face 1.5 m ahead
    occ.update(sim.render()[1], *sim.pose)
    labels = label_crop(occ, *sim.pose)  # 4 m crop: agent at centre (39.5, 39.5), 0.05 m/px
    assert (labels[30:50, 30:50] == UNKNOWN).all()  # nothing seen under the agent
    # 1.5 m straight ahead = 30 px up from the centre, in the middle columns
    assert (labels[8:12, 36:44] == OCCUPIED).any(axis=0).all()  # the pillar's face, every column
    assert not (labels[:, :30] == OCCUPIED).any() and not (labels[:, 50:] == OCCUPIED).any()
    # after turning left 90 deg the pillar is on the agent's right
    for _ in range(10):
        sim.step(Action.TURN_LEFT)
    assert sim.pose.yaw_rad == pytest.approx(math.pi / 2)
    labels = label_crop(occ, *sim.pose)
    assert (labels[36:44, 68:72] == OCCUPIED).any(axis=1).all()
    assert not (labels[:, :50] == OCCUPIED).any()
    rgb = fine_crop(occ, *sim.pose)
    col = 68 + int(np.argmax(labels[40, 68:72] == OCCUPIED))
    assert tuple(rgb[40, col]) == (0, 0, 255)  # occupied is blue
    assert tuple(rgb[40, 40]) == (255, 255, 255)  # unknown is white


def test_walking_into_wall_bumps_and_keeps_pose():
    sim = Simulator(World(box_room()))
    sim.reset(Pose2(3.7, 2.0, 0.0))  # 0.25 m from the wall face; radius 0.15 -> forward must fail
    bump, motion = sim.step(Action.FORWARD)
    assert bump and motion == (0.0, 0.0, 0.0)
    assert sim.pose == Pose2(3.7, 2.0, 0.0)
    bump, _ = sim.step(Action.TURN_LEFT)  # turns never collide
    assert not bump


@pytest.mark.parametrize(
    "action,dx,dy",
    [(Action.FORWARD, STEP, 0), (Action.BACKWARD, -STEP, 0), (Action.STRAFE_LEFT, 0, STEP), (Action.STRAFE_RIGHT, 0, -STEP)],
)
def test_translations_move_in_the_robot_frame(action, dx, dy):
    sim = Simulator(World(box_room()))
    yaw = math.pi / 2  # facing +y: forward is +y, left is -x
    sim.reset(Pose2(2.0, 2.0, yaw))
    bump, _ = sim.step(action)
    assert not bump
    # rotate the expected robot-frame offset into the world
    ex, ey = dx * math.cos(yaw) - dy * math.sin(yaw), dx * math.sin(yaw) + dy * math.cos(yaw)
    assert sim.pose.x_m == pytest.approx(2.0 + ex, abs=1e-9)
    assert sim.pose.y_m == pytest.approx(2.0 + ey, abs=1e-9)
    assert sim.pose.yaw_rad == pytest.approx(yaw)


def test_agent_passes_door_but_not_wall():
    sim = Simulator(World(two_rooms()))
    sim.reset(Pose2(3.5, 1.5, 0.0))
    for _ in range(4):
        bump, _ = sim.step(Action.FORWARD)
        assert not bump
    assert sim.pose.x_m == pytest.approx(4.5)
    sim.reset(Pose2(3.5, 0.4, 0.0))  # beside the door: the wall face is at x = 3.95
    assert not sim.step(Action.FORWARD)[0]  # to 3.75, 0.2 m from the face
    assert sim.step(Action.FORWARD)[0]
    assert sim.pose.x_m == pytest.approx(3.75)


def test_door_modes_change_collision_not_layout(tmp_path):
    house = two_rooms()
    closed = Simulator(World(house, "closed"))
    closed.reset(Pose2(3.5, 1.5, 0.0))
    assert closed.step(Action.FORWARD)[0] is False  # 3.75: still 0.2 m from the panel plane
    assert closed.step(Action.FORWARD)[0] is True
    passable = Simulator(World(house, "passable"))
    passable.reset(Pose2(3.5, 1.5, 0.0))
    assert not any(passable.step(Action.FORWARD)[0] for _ in range(4))
    # a passable door is drawn: depth through the doorway stops at the panel
    _, depth = passable.scene.render(3.0, 1.5, 0.0)
    _, depth_open = Simulator(World(house, "open")).scene.render(3.0, 1.5, 0.0)
    assert depth[40, 40] == pytest.approx(0.98, abs=0.03)
    assert depth_open[40, 40] > 2.5
    assert World(house, "closed").raster().free.sum() < World(house, "open").raster().free.sum()


def test_reward_is_alpha_coverage_minus_beta_bump(box_path):
    env = ExploreNavEnv(houses=(str(box_path),))
    env.reset(seed=0, options={"start_pose": (3.7, 2.0, 0.0)})
    before = env.agent_map.known_cells
    obs, reward, *_ , info = env.step(int(Action.FORWARD))
    gained = env.agent_map.known_cells - before
    assert obs["bump"][0] == 1.0 and info["collisions"] == 1
    assert reward == pytest.approx(0.0005 * gained - 0.006)


def test_intrinsic_matrix_projects_backprojected_pixels_to_their_indices():
    from explorenav.camera import CameraModel

    cam = CameraModel(size_px=8)
    depth = np.full((8, 8), 2.0)
    forward, left, height = cam.backproject(depth)
    cam_xyz = np.stack([-left, cam.height_m - height, forward], -1).reshape(-1, 3)  # OpenCV camera axes
    uvw = cam_xyz @ cam.intrinsic_matrix().T
    uv = uvw[:, :2] / uvw[:, 2:]
    rows, cols = np.mgrid[0:8, 0:8]
    assert np.allclose(uv, np.stack([cols, rows], -1).reshape(-1, 2))


def test_paste_writes_the_overlap_of_another_map_on_the_same_lattice():
    occ = OccupancyMap(GridSpec(0.0, 0.0, 0.05, 20, 20), CameraModel())
    prior = np.full((4, 6), FREE, dtype=np.uint8)
    prior[0, 0] = OCCUPIED
    # origin one cell left of and two rows below the map's: the prior's row 0 col 1 lands on the map's cell (2, 0)
    box = occ.paste(prior, GridSpec(-0.05, 0.1, 0.05, 4, 6))
    assert box == (2, 0, 6, 5)
    assert (occ.labels[2:6, 0:5] == FREE).all() and occ.labels[:2].max() == UNKNOWN
    assert occ.known_cells == 20
    assert occ.coarse_rgb[0, 0, 0] < 255  # the 0.5 m colour block is refreshed too (less white: some cells known)
    assert occ.paste(prior, GridSpec(5.0, 5.0, 0.05, 4, 6)) is None  # no overlap: nothing written
    with pytest.raises(ValueError):
        occ.paste(prior, GridSpec(0.0, 0.0, 0.1, 4, 6))


def test_world_carries_the_door_mode_to_its_boxes_and_raster():
    house = two_rooms()
    opened, passable, closed = World(house), World(house, "passable"), World(house, "closed")
    assert len(closed.collision_boxes()) == len(opened.collision_boxes()) + len(house.doors)  # closed panels block
    assert len(passable.collision_boxes()) == len(opened.collision_boxes())
    assert len(passable.object_boxes()) == len(opened.object_boxes()) + len(house.doors)  # passable panels are drawn
    assert opened.raster().spec == closed.raster().spec
