"""SLAM on recorded episodes: frames format, open3d conventions, ICP, pose graph, reconstruction, agent."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import box_room, save, two_rooms
from explorenav.camera import CameraModel
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.errors import ExploreNavError
from explorenav.houses.world import World
from explorenav.sim.actions import Action
from explorenav.sim.odometry import standard_truncated_normal
from explorenav.sim.simulator import Simulator
from explorenav.slam.closures import icp_pose2, keyframe_cloud
from explorenav.slam.cloud import frame_cloud, world_to_camera
from explorenav.slam.frames import FrameRecorder, depth_to_mm, load_frames
from explorenav.slam.posegraph import PoseGraph, ate_rmse
from explorenav.slam.se2 import between, compose, integrate

OFFICE_CHAIR = {"room": 0, "category": "cabinet", "center": (3.2, 1.0), "size_m": (0.6, 0.4, 1.0), "yaw_rad": 0.3, "rgb": (0.3, 0.3, 0.6)}


def record_turning(house_path, start_pose, turns: int, eta: float = 0.0):
    """FrameRecorder over an episode that turns left `turns` times in place."""
    env = ExploreNavEnv(houses=(str(house_path),), noise_eta=eta, max_steps=turns)
    rec = FrameRecorder(noise_eta=eta, house_file=house_path)
    obs, info = env.reset(seed=0, options={"start_pose": start_pose})
    rec.add(obs, info)
    for _ in range(turns):
        obs, _, _, _, info = env.step(int(Action.TURN_LEFT))
        rec.add(obs, info)
    env.close()
    return rec


# -- open3d conventions --------------------------------------------------------------------------
def test_extrinsic_is_world_to_camera_known_point():
    """A pixel right of centre, seen from (1, 2) facing north (+y), lands east (+x) of the camera, at the
    point CameraModel.backproject puts it; and world_to_camera maps that point back into the camera frame."""
    cam = CameraModel(80)
    pose = np.array([1.0, 2.0, math.pi / 2])
    depth = np.zeros((80, 80), np.uint16)
    depth[10, 70] = 2000  # 2 m, upper right of the image
    points = np.asarray(frame_cloud(depth, None, pose, cam).points)
    assert points.shape == (1, 3)
    fwd, left, height = cam.backproject(depth / 1000.0)
    expected = (1.0 - left[10, 70], 2.0 + fwd[10, 70], height[10, 70])  # facing +y: forward = +y, left = -x
    np.testing.assert_allclose(points[0], expected, atol=1e-9)
    assert points[0, 0] > 1.0 and points[0, 1] == pytest.approx(4.0) and points[0, 2] > cam.height_m
    camera_point = world_to_camera(pose, cam.height_m) @ np.append(points[0], 1.0)
    assert camera_point[2] == pytest.approx(2.0)  # z forward = the depth
    assert camera_point[0] > 0 and camera_point[1] < 0  # x right, y down


# -- frames --------------------------------------------------------------------------------------
def test_frames_roundtrip_and_odometry(tmp_path, box_path):
    rec = record_turning(box_path, (2.0, 2.0, 0.0), turns=6, eta=0.05)
    path = rec.save(tmp_path / "run")
    assert path.name == "frames.npz"
    frames = load_frames(tmp_path / "run")
    assert frames.num_frames == 7 and frames.depth_mm.dtype == np.uint16 and frames.rgb.shape == (7, 80, 80, 3)
    assert frames.noise_eta == 0.05 and frames.house_id == "box"
    # The odometry increments integrate back to the estimated poses; the executed ones are pure turns.
    np.testing.assert_allclose(integrate(frames.est_poses[0], frames.odometry), frames.est_poses, atol=1e-5)
    np.testing.assert_allclose(frames.executed, [[0.0, 0.0, math.radians(9)]] * 6, atol=1e-9)
    assert np.all(frames.depth_m(0)[frames.depth_mm[0] == 0] == 3.0)


def test_missing_frames_say_save_frames(tmp_path):
    (tmp_path / "rollout").mkdir()
    (tmp_path / "rollout" / "summary.json").write_text("{}")
    (tmp_path / "ep003.json").write_text("{}")
    for path in (tmp_path / "rollout", tmp_path / "rollout" / "summary.json", tmp_path / "ep003.json"):
        with pytest.raises(ExploreNavError, match="re-run the episode with --save-frames") as err:
            load_frames(path)
        assert "\n" not in str(err.value)
    with pytest.raises(ExploreNavError, match="no such episode"):
        load_frames(tmp_path / "nowhere")


def test_depth_mm_marks_no_return():
    mm = depth_to_mm(np.array([[0.5, 2.9994, 3.0]], np.float32))
    assert mm.tolist() == [[500, 2999, 0]]


# -- pose graph ----------------------------------------------------------------------------------
def square_increments() -> np.ndarray:
    """A 3 m square driven as 4 x (12 forward steps, 10 left turns of 9 deg): back at the start."""
    side = [(0.25, 0.0, 0.0)] * 12 + [(0.0, 0.0, math.radians(9))] * 10
    return np.array(side * 4)


def test_square_loop_closure_restores_true_poses():
    truth_inc = square_increments()
    start = np.array([1.0, -2.0, 0.5])
    true_poses = integrate(start, truth_inc)
    np.testing.assert_allclose(true_poses[-1], start, atol=1e-9)
    eta = 0.05
    rng = np.random.default_rng(3)
    noise = standard_truncated_normal(rng, truth_inc.size).reshape(-1, 3) * eta * np.array([0.25, 0.25, math.radians(9)])
    pg = PoseGraph(start, eta)
    for d in truth_inc + noise:
        pg.add_odometry(d)
    dead = pg.dead_reckoning()
    pg.add_closure(0, len(truth_inc), between(true_poses[0], true_poses[-1]))  # back where it started
    poses = pg.solve(dead)
    assert ate_rmse(dead, true_poses) > 0.1
    assert ate_rmse(poses, true_poses) < 0.5 * ate_rmse(dead, true_poses)
    assert ate_rmse(poses, true_poses) < 0.05
    np.testing.assert_allclose(poses[-1, :2], start[:2], atol=0.01)
    assert abs(math.remainder(poses[-1, 2] - start[2], 2 * math.pi)) < math.radians(0.5)


def test_pose_graph_with_the_real_noise_model_reduces_ate_in_nearly_every_trial():
    """Four laps of the square with the env's odometry noise (eta 0.10) and a closure from every keyframe to
    the same place one lap earlier (true relative pose plus noise of closure_sigmas): the optimum beats
    dead reckoning in (nearly) every trial, by much."""
    from explorenav.slam.posegraph import closure_sigmas

    truth_inc = np.concatenate([square_increments()] * 4)
    lap = len(square_increments())
    true_poses = integrate(np.zeros(3), truth_inc)
    eta = 0.10
    sigmas = closure_sigmas(eta, span=5)
    rng = np.random.default_rng(11)
    reductions = []
    for _ in range(20):
        noise = standard_truncated_normal(rng, truth_inc.size).reshape(-1, 3) * eta * np.array([0.25, 0.25, math.radians(9)])
        pg = PoseGraph(np.zeros(3), eta)
        for d in truth_inc + noise:
            pg.add_odometry(d)
        for j in range(lap + 9, len(true_poses), 10):
            rel = between(true_poses[j - lap], true_poses[j]) + rng.normal(0.0, sigmas)
            pg.add_closure(j - lap, j, rel, sigmas)
        dead = pg.dead_reckoning()
        reductions.append(1.0 - ate_rmse(pg.solve(dead), true_poses) / ate_rmse(dead, true_poses))
    reductions = np.array(reductions)
    assert np.sum(reductions > 0) >= 19
    assert np.median(reductions) > 0.5


def test_closure_sigmas_grow_with_the_noise_and_the_span():
    from explorenav.slam.posegraph import CLOSURE_SIGMA_FLOOR, closure_sigmas

    np.testing.assert_allclose(closure_sigmas(0.0, 5), CLOSURE_SIGMA_FLOOR)
    np.testing.assert_allclose(closure_sigmas(0.10, 1), CLOSURE_SIGMA_FLOOR)  # one frame: no distortion
    assert np.all(closure_sigmas(0.10, 5) > closure_sigmas(0.04, 5))
    assert np.all(closure_sigmas(0.10, 10) > closure_sigmas(0.10, 5))
    # about the errors measured on the frontier episodes at eta 0.10: ~3 cm, ~1 deg
    assert 0.02 < closure_sigmas(0.10, 5)[0] < 0.04 and 0.8 < math.degrees(closure_sigmas(0.10, 5)[2]) < 1.3


def test_icp_recovers_the_offset_between_two_views_of_a_house():
    """Two keyframe clouds rendered from poses 0.2 m and 6 deg apart; ICP from identity finds the offset."""
    house = box_room(furniture=[OFFICE_CHAIR])
    cam = CameraModel(80)
    sim = Simulator(World(house, "open"), cam)

    def keyframe(pose):
        poses = [compose(pose, (0.0, 0.0, -math.radians(9) * k)) for k in (4, 3, 2, 1, 0)]
        depth = np.stack([depth_to_mm(sim.scene.render(*p)[1]) for p in poses])
        return keyframe_cloud(depth, between(pose, np.array(poses)), cam, 0.05)

    a = np.array([1.2, 1.0, math.radians(40)])
    b = compose(a, (0.15, 0.12, math.radians(6)))
    target, source = keyframe(a), keyframe(b)
    sim.close()
    result = icp_pose2(source, target, np.zeros(3))
    err = between(between(a, b), result.rel)
    assert math.hypot(err[0], err[1]) < 0.03
    assert abs(math.degrees(err[2])) < 1.0
    assert result.fitness > 0.6 and result.planar and result.constraint > 0.08


# -- reconstruction ------------------------------------------------------------------------------
def test_reconstruct_box_room_walls_within_a_voxel(tmp_path, box_path):
    from explorenav.slam.reconstruct import reconstruct

    record_turning(box_path, (2.0, 1.6, 0.0), turns=40).save(tmp_path / "ep")
    report = reconstruct(tmp_path / "ep", poses="true", out_dir=tmp_path / "out", voxel_m=0.05, tsdf=True)
    assert report["points"] > report["voxels"] > 1000
    assert report["mesh"]["triangles"] > 0
    for name in ("cloud_true.ply", "mesh_true.ply", "map_true.png", "reconstruct_true.json"):
        assert (tmp_path / "out" / name).is_file()
    assert json.loads((tmp_path / "out" / "reconstruct_true.json").read_text())["voxels"] == report["voxels"]
    import open3d as o3d

    pts = np.asarray(o3d.io.read_point_cloud(str(tmp_path / "out" / "cloud_true.ply")).points)
    walls = pts[(pts[:, 2] > 0.2) & (pts[:, 2] < 1.8)]
    # Inner wall faces at 0.05 m and 3.95 m on both axes.
    dist = np.min(np.abs(np.stack([walls[:, 0] - 0.05, walls[:, 0] - 3.95, walls[:, 1] - 0.05, walls[:, 1] - 3.95])), axis=0)
    assert walls.shape[0] > 500
    assert np.max(dist) < 0.05
    # Walls are one or two cells thin, and a face on a cell boundary lands in the free cell half the time.
    for kind in ("cloud", "occupancy"):
        assert report["map"][kind]["iou_free"] > 0.85 and report["map"][kind]["iou_occupied"] > 0.4
    mesh = o3d.io.read_triangle_mesh(str(tmp_path / "out" / "mesh_true.ply"))
    v = np.asarray(mesh.vertices)
    v = v[(v[:, 2] > 0.3) & (v[:, 2] < 1.7)]
    wall_dist = np.min(np.abs(np.stack([v[:, 0] - 0.05, v[:, 0] - 3.95, v[:, 1] - 0.05, v[:, 1] - 3.95])), axis=0)
    assert v.shape[0] > 500 and np.median(wall_dist) < 0.05


# -- agent ---------------------------------------------------------------------------------------
def test_posegraph_agent_runs_without_the_true_pose(tmp_path):
    from explorenav.slam.agent import PoseGraphFrontierAgent

    path = save(two_rooms(), tmp_path)
    env = ExploreNavEnv(houses=(str(path),), noise_eta=0.1, max_steps=45)
    agent = PoseGraphFrontierAgent(seed=0, every_k=20, keyframe_every=5, min_gap=10)
    obs, info = env.reset(seed=1, options={"start_pose": (1.5, 1.5, 0.0)})
    agent.reset(obs, {k: v for k, v in info.items() if k != "pose"})
    for _ in range(45):
        obs, *_ = env.step(agent.act(obs))
    env.close()
    assert agent.graph.num_poses == 45 and len(agent.graph.keyframes) == 9
    assert [s["step"] for s in agent.stats] == [20, 40]
    assert agent.cost_summary()["rounds"] == 2


def test_posegraph_agent_rebuilds_its_map_and_moves_its_plan(tmp_path):
    """A closure round that accepts (here: the true relative pose of the first and latest step) rebuilds the
    map at the optimised poses and carries the target along with the agent's corrected pose."""
    from explorenav.slam.agent import PoseGraphFrontierAgent

    path = save(two_rooms(), tmp_path)
    env = ExploreNavEnv(houses=(str(path),), noise_eta=0.1, max_steps=45)
    agent = PoseGraphFrontierAgent(seed=0, every_k=20, noise_eta=0.1)
    true_poses = []

    def accept_truth() -> int:
        g = agent.graph
        last = g.num_poses - 1
        g.add_closure(0, last, between(np.array(true_poses[0]), np.array(true_poses[last])))
        g._poses = list(g.solve(g.poses))
        return 1

    obs, info = env.reset(seed=1, options={"start_pose": (1.5, 1.5, 0.0)})
    agent.reset(obs, info)
    agent.graph.update = accept_truth
    true_poses.append(info["pose"])
    for _ in range(45):
        obs, _, _, _, info = env.step(agent.act(obs))
        true_poses.append(info["pose"])
    env.close()
    assert [s["accepted"] for s in agent.stats] == [1, 1] and all(s["rebuild_s"] > 0 for s in agent.stats)
    assert agent.map.occupancy.known_cells > 0 and agent.map.seen_box is not None
    # After the closure to the start, the agent's pose at step 40 matches the truth far better than dead reckoning.
    own, truth = agent.graph.poses[40], np.array(true_poses[40])
    assert np.hypot(*(own[:2] - truth[:2])) < 0.02


def test_move_plan_keeps_the_target_where_the_agent_sees_it():
    from explorenav.navigation import PathFollower
    from explorenav.slam.agent import PoseGraphFrontierAgent

    agent = PoseGraphFrontierAgent(seed=0)
    agent.follower = PathFollower()
    agent.follower.target, agent.follower.path = (2.0, 1.0), np.array([[1.0, 0.0], [2.0, 1.0]])
    before, after = np.array([1.0, 0.0, 0.0]), np.array([1.5, -0.5, math.pi / 2])
    agent._move_plan(before, after)
    np.testing.assert_allclose(agent.follower.target, (0.5, 0.5), atol=1e-12)  # 1 m ahead, 1 m left of the agent
    np.testing.assert_allclose(agent.follower.path, [[1.5, -0.5], [0.5, 0.5]], atol=1e-12)


def test_optimize_closes_the_loop_of_two_turns_in_place(tmp_path):
    """Two full turns at 10% noise: the second revolution sees what the first saw; ICP closures pull the
    drifted position back and none of them is wrong."""
    from explorenav.slam.posegraph import optimize

    path = save(box_room(furniture=[OFFICE_CHAIR]), tmp_path)
    record_turning(path, (1.5, 2.2, 0.3), turns=80, eta=0.1).save(tmp_path / "ep001.frames.npz")
    poses, report = optimize(tmp_path / "ep001.json", min_gap=30)  # one revolution is 40 turns
    assert poses.shape == (81, 3)
    assert report["closures"]["accepted"] >= 1 and report["closures"]["accepted_wrong"] == 0
    assert report["ate_rmse_m"]["optimized"] < 0.7 * report["ate_rmse_m"]["dead_reckoning"]
    assert report["ate_rmse_exact_closures_m"] < 0.7 * report["ate_rmse_m"]["dead_reckoning"]  # same pairs, true poses
    assert report["closure_sigmas"][0] > 0.02  # eta 0.1: the submaps' distortion on top of the ICP floor


def test_frames_paths_of_rollouts_and_eval_episodes(tmp_path):
    from explorenav.slam.frames import frames_path_for, resolve_frames_path

    assert frames_path_for(tmp_path / "run") == tmp_path / "run" / "frames.npz"
    assert frames_path_for(tmp_path / "run" / "summary.json") == tmp_path / "run" / "frames.npz"
    assert frames_path_for(tmp_path / "eta_0.10" / "run0" / "ep007.json") == tmp_path / "eta_0.10" / "run0" / "ep007.frames.npz"
    run = tmp_path / "run0"
    run.mkdir()
    (run / "ep000.frames.npz").write_bytes(b"")
    assert resolve_frames_path(run) == run / "ep000.frames.npz"
    (run / "ep001.frames.npz").write_bytes(b"")
    with pytest.raises(ExploreNavError, match="name one episode"):
        resolve_frames_path(run)
    with pytest.raises(ExploreNavError, match="unreadable frames file"):
        load_frames(run / "ep001.json")


def test_optimize_to_files_names_outputs_after_the_episode(tmp_path, box_path):
    from explorenav.slam.posegraph import optimize_to_files

    record_turning(box_path, (2.0, 2.0, 0.0), turns=12, eta=0.02).save(tmp_path / "ep004.frames.npz")
    report, paths = optimize_to_files(tmp_path / "ep004.json")
    assert [p.name for p in paths] == ["ep004.posegraph.json", "ep004.poses_optimized.csv"]
    assert all(p.is_file() for p in paths)
    assert json.loads(paths[0].read_text())["frames"] == 13 and "closure_list" not in report
    assert paths[1].read_text().count("\n") == 14


def test_aligned_ate_ignores_a_common_rigid_motion():
    from explorenav.slam.posegraph import aligned_ate_rmse

    truth = integrate(np.zeros(3), square_increments())
    moved = compose(np.array([2.0, -1.0, 0.4]), truth)  # the whole trajectory turned and shifted
    assert ate_rmse(moved, truth) > 1.0
    assert aligned_ate_rmse(moved, truth) < 1e-9


def test_posegraph_agent_without_noise_is_the_frontier_agent(tmp_path):
    from explorenav.agents.frontier_tuned import FrontierAgent
    from explorenav.slam.agent import PoseGraphFrontierAgent

    path = save(two_rooms(), tmp_path)
    actions = []
    for agent in (FrontierAgent(seed=3), PoseGraphFrontierAgent(seed=3, noise_eta=0.0, every_k=10)):
        env = ExploreNavEnv(houses=(str(path),), noise_eta=0.0, max_steps=30)
        obs, info = env.reset(seed=2, options={"start_pose": (1.5, 1.5, 0.5)})
        agent.reset(obs, info)
        taken = []
        for _ in range(30):
            taken.append(agent.act(obs))
            obs, *_ = env.step(taken[-1])
        env.close()
        actions.append(taken)
    assert actions[0] == actions[1]


def test_free_space_violation_flags_points_a_frame_saw_through():
    from explorenav.slam.closures import Keyframe, free_space_violation

    cam = CameraModel(80)
    depth = np.full((1, 80, 80), 2000, np.uint16)  # a wall 2 m ahead fills the view
    kf = Keyframe(0, None, depth, np.zeros((1, 3)), cam)
    ys = np.linspace(-0.5, 0.5, 11)
    on_wall = np.stack([np.full(11, 2.0), ys, np.full(11, 1.2)], axis=1)  # forward, left, up
    in_front = on_wall * np.array([0.5, 1.0, 1.0])  # 1 m ahead: the camera saw past them
    assert free_space_violation(on_wall, kf) == 0.0
    assert free_space_violation(in_front, kf) == 1.0
    assert free_space_violation(on_wall + np.array([1.0, 0.0, 0.0]), kf) == 0.0  # behind the wall: unseen, no conflict


def test_the_pose_graph_of_an_episode_with_loop_closures_is_the_same_bytes_every_run(tmp_path):
    """open3d summed ICP's normal equations over its threads in a varying order: a closure's registration changed
    in its last bits from run to run, and over the rounds and gates the files did (issue: four hashes in four runs)."""
    from explorenav.slam.closures import PoseGraphParams
    from explorenav.slam.posegraph import episode_keyframe, optimize_to_files

    path = save(box_room(furniture=[OFFICE_CHAIR]), tmp_path)
    record_turning(path, (1.5, 2.2, 0.3), turns=80, eta=0.1).save(tmp_path / "ep001.frames.npz")
    frames, params = load_frames(tmp_path / "ep001.frames.npz"), PoseGraphParams()
    earlier, later = episode_keyframe(frames, 19, params), episode_keyframe(frames, 59, params)  # one revolution apart
    init = between(frames.est_poses[19], frames.est_poses[59])
    assert len({icp_pose2(later.cloud, earlier.cloud, init).rel.tobytes() for _ in range(8)}) == 1
    runs = []
    for k in range(3):
        report, paths = optimize_to_files(tmp_path / "ep001.json", tmp_path / f"run{k}", min_gap=30)
        assert report["closures"]["accepted"] >= 1 and report["seconds"]["total"] > 0
        runs.append([p.read_bytes() for p in paths])
    assert runs[0] == runs[1] == runs[2]
