"""Keyframes and the loop-closure search of the pose graph (explorenav.slam.posegraph).

Keyframes: every `keyframe_every` steps; a keyframe's cloud is the submap of
its last `span` frames, fused with the odometry into the keyframe's robot
frame (forward, left, up), voxel-down-sampled, kept in the obstacle band
[0.2, 1.8) m, with normals. One 60-degree frame of a wall pins too little.

Loop closures: candidate pairs are keyframes at least `min_gap` steps apart
whose current pose estimates lie within `radius_m` and `max_dyaw_deg` of each
other (the nearest `max_per_keyframe` per keyframe and round,
`max_total_per_keyframe` per keyframe in all). Each is registered with
open3d point-to-plane ICP (coarse to fine correspondence distances
ICP_SCALES_M, initial guess from the current estimate), and accepted when
  fitness >= min_fitness (share of source points with a match within the finest distance),
  inlier RMSE <= max_rmse_m,
  the result is planar (tilt <= MAX_TILT_DEG; the height shift is left
  free, as walls do not pin it) and the match
  constrains both horizontal directions: the smallest eigenvalue of
  mean(n_xy n_xy^T) over the matched target normals >= min_constraint
  (a single wall, which lets ICP slide along it, gives ~0; two
  perpendicular walls, 0.5 at best), and
  the correction ICP makes to the initial guess is within GATE_SIGMAS of
  the odometry's drift between the two keyframes (ClosureSearch.drift_bounds)
  plus small margins: rectilinear houses alias, and ICP from a coarse
  start can snap a submap onto walls turned by 90 degrees or onto the
  neighbouring room, with good fitness; and
  neither keyframe saw through the other's points: at most max_free_space
  of a cloud's points, moved by the closure into the other keyframe's
  frames, lie more than FREE_SPACE_MARGIN_M in front of what those frames
  measured (free_space_violation). This catches most of what the gate
  cannot: a U of walls slid along a long wall, a room matched onto its
  neighbour.
A pair is registered again (max_tries in all) only when its initial guess
has moved by retry_m / retry_deg since its last try.

ClosureSearch sees only a pose estimate and the odometry sigmas; the graph
that turns accepted closures into factors, and re-solves, is PoseGraph's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d

from explorenav.camera import CameraModel
from explorenav.constants import DEPTH_CLIP_M, OBSTACLE_MAX_HEIGHT_M, OBSTACLE_MIN_HEIGHT_M
from explorenav.slam.cloud import frames_cloud, height_band, world_to_camera
from explorenav.slam.se2 import between

# ICP's own error on exact submaps (m, m, rad), fitted with closure_sigmas of explorenav.slam.posegraph.
CLOSURE_SIGMA_FLOOR = np.array([0.01, 0.012, math.radians(0.35)])
ICP_SCALES_M = (0.8, 0.4, 0.2, 0.1)  # correspondence distance per ICP stage, coarse to fine
NORMAL_RADIUS_M = 0.15
MAX_TILT_DEG = 2.0
GATE_SIGMAS = 3.0  # an ICP correction beyond this many odometry stds (plus the margins) is rejected
GATE_MARGIN_M = 0.1
GATE_MARGIN_RAD = math.radians(2.0)
FREE_SPACE_MARGIN_M = 0.15


@dataclass(frozen=True)
class PoseGraphParams:
    """Keyframe, closure-search and round-schedule settings (rounds, every_k: see optimize and PoseGraphFrontierAgent)."""

    keyframe_every: int = 10  # steps
    span: int = 5  # frames fused into a keyframe cloud (the keyframe and the span-1 before it)
    voxel_m: float = 0.05  # keyframe cloud voxel size
    min_gap: int = 60  # steps between the two keyframes of a closure
    radius_m: float = 1.5  # candidate keyframes this close in estimated position ...
    max_dyaw_deg: float = 60.0  # ... and heading
    max_per_keyframe: int = 2  # registrations per keyframe and round ...
    max_total_per_keyframe: int = 4  # ... and over the episode (it is the later keyframe of the pair)
    # Two keyframes' 60-degree views from different spots overlap partly: right closures had fitness 0.4-0.9
    # (quartiles), wrong ones < 0.05 in half the cases; the other gates reject those (0.6 dropped 103 of 106 right ones).
    min_fitness: float = 0.3
    max_rmse_m: float = 0.04
    min_constraint: float = 0.12
    max_free_space: float = 0.2  # share of points the other keyframe saw through
    min_points: int = 200  # a keyframe cloud with fewer band points is never registered
    rounds: int = 3  # closure rounds over the whole episode, after the online pass
    every_k: int = 50  # online pass: look for closures among the keyframes seen so far every every_k steps
    retry_m: float = 0.2  # a rejected pair is registered again once its initial guess moved this much ...
    retry_deg: float = 3.0  # ... or turned this much
    max_tries: int = 2  # registrations of one pair at most


@dataclass
class Keyframe:
    step: int
    cloud: o3d.geometry.PointCloud  # robot frame at `step`: (forward, left, up) metres, with normals
    depth_mm: np.ndarray | None = None  # (n, H, W) the frames fused into the cloud, for the free-space check
    rel_poses: np.ndarray | None = None  # (n, 3) their poses in the keyframe's frame
    camera: CameraModel | None = None


@dataclass
class Closure:
    i: int  # earlier step
    j: int  # later step
    rel: np.ndarray  # (3,) pose j in the frame of pose i, from ICP
    fitness: float
    rmse_m: float
    constraint: float
    accepted: bool
    reason: str = ""
    matches: int = 0  # diagnostics: ICP correspondences
    free_space: float = 0.0  # share of points the other keyframe saw through (closure_free_space)
    sigmas: np.ndarray = field(default_factory=lambda: CLOSURE_SIGMA_FLOOR.copy())  # (3,) m, m, rad, inside the Huber kernel


@dataclass
class IcpResult:
    rel: np.ndarray  # (3,) source frame pose in the target frame
    fitness: float
    rmse_m: float
    constraint: float
    planar: bool
    matches: int  # source points with a target point within the finest distance


def keyframe_cloud(depth_mm: np.ndarray, rel_poses: np.ndarray, camera: CameraModel, voxel_m: float) -> o3d.geometry.PointCloud:
    """Band points of (n, H, W) mm depth frames at (n, 3) poses relative to the keyframe, with normals."""
    cloud, _ = frames_cloud(depth_mm, None, rel_poses, camera, voxel_m)
    cloud = height_band(cloud, OBSTACLE_MIN_HEIGHT_M, OBSTACLE_MAX_HEIGHT_M)
    if len(cloud.points) >= 3:
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=NORMAL_RADIUS_M, max_nn=30))
    return cloud


def planar_matrix(pose: np.ndarray) -> np.ndarray:
    """(4, 4) transform of a planar pose (x_m, y_m, yaw_rad) in 3D (z up)."""
    x, y, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:2, 3] = (x, y)
    return t


def icp_pose2(source: o3d.geometry.PointCloud, target: o3d.geometry.PointCloud, init: np.ndarray) -> IcpResult:
    """Register `source` onto `target` (point-to-plane, ICP_SCALES_M); init and result are planar poses
    of the source frame in the target frame."""
    estimation = o3d.pipelines.registration.TransformationEstimationPointToPlane()
    criteria = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=30)
    t = planar_matrix(init)
    # open3d sums each ICP step's normal equations over its threads in whatever order they finish, so with
    # more than one the result changed in its last bits from run to run, and over 30 steps and a gate, closures
    # flipped. One thread (open3d's own pool: OMP_NUM_THREADS does not reach it) gives the same bits every run.
    threads = o3d.utility.get_max_threads()
    o3d.utility.set_max_threads(1)
    try:
        for dist in ICP_SCALES_M:
            result = o3d.pipelines.registration.registration_icp(source, target, dist, t, estimation, criteria)
            t = result.transformation
    finally:
        o3d.utility.set_max_threads(threads)
    # Walls leave the height shift free (no horizontal surface pins it), so only the tilt is checked.
    tilt_deg = math.degrees(math.acos(min(1.0, abs(float(t[2, 2])))))
    planar = tilt_deg <= MAX_TILT_DEG
    rel = np.array([t[0, 3], t[1, 3], math.atan2(t[1, 0], t[0, 0])])
    pairs = np.asarray(result.correspondence_set)
    constraint = 0.0
    if len(pairs):
        n = np.asarray(target.normals)[pairs[:, 1], :2]
        eig = np.linalg.eigvalsh(n.T @ n / len(n))
        constraint = float(eig[0])
    return IcpResult(rel, float(result.fitness), float(result.inlier_rmse), constraint, planar, len(pairs))


def free_space_violation(points: np.ndarray, keyframe: Keyframe, margin_m: float = FREE_SPACE_MARGIN_M) -> float:
    """Share of (N, 3) points, in the keyframe's frame, that one of its frames saw through.

    A point is seen by a frame when it projects into the image less than 3 m
    ahead; it is seen through when the frame's depth at that pixel lies more
    than margin_m beyond it (a no-return pixel is free out to 3 m). Returns
    violations / points seen (0 when no frame sees any point).
    """
    cam = keyframe.camera
    f, c = cam.focal_px, cam.size_px / 2 - 0.5
    seen = np.zeros(len(points), bool)
    through = np.zeros(len(points), bool)
    for depth_mm, pose in zip(keyframe.depth_mm, keyframe.rel_poses):
        t = world_to_camera(pose, cam.height_m)
        q = points @ t[:3, :3].T + t[:3, 3]
        z = q[:, 2]
        ahead = (z > 0.05) & (z < DEPTH_CLIP_M)
        u = np.full(len(q), -1)
        v = np.full(len(q), -1)
        u[ahead] = np.rint(f * q[ahead, 0] / z[ahead] + c).astype(int)
        v[ahead] = np.rint(f * q[ahead, 1] / z[ahead] + c).astype(int)
        inside = ahead & (u >= 0) & (u < cam.size_px) & (v >= 0) & (v < cam.size_px)
        d = np.full(len(q), np.inf)
        mm = depth_mm[v[inside], u[inside]]
        d[inside] = np.where(mm == 0, DEPTH_CLIP_M, mm / 1000.0)
        seen |= inside
        through |= inside & (d > z + margin_m)
    n = int(np.count_nonzero(seen))
    return float(np.count_nonzero(through)) / n if n else 0.0


def closure_free_space(earlier: Keyframe, later: Keyframe, rel: np.ndarray) -> float:
    """The worse of the two free-space violations of a closure (pose of `later` in `earlier`'s frame)."""
    if earlier.depth_mm is None or later.depth_mm is None:
        return 0.0
    t = planar_matrix(rel)
    src = np.asarray(later.cloud.points)
    tgt = np.asarray(earlier.cloud.points)
    into_earlier = src @ t[:3, :3].T + t[:3, 3]
    inv = np.linalg.inv(t)
    into_later = tgt @ inv[:3, :3].T + inv[:3, 3]
    return max(free_space_violation(into_earlier, earlier), free_space_violation(into_later, later))


class ClosureSearch:
    """Keyframes and every closure tried between them: proposes candidate pairs from a pose estimate,
    registers them with ICP and accepts or rejects each.

    `odometry_sigmas` (3,) per step bound the drift gate; `closure_sigmas` (3,) go with every closure found.
    """

    def __init__(self, params: PoseGraphParams, odometry_sigmas: np.ndarray, closure_sigmas: np.ndarray):
        self.params = params
        self.odometry_sigmas = odometry_sigmas
        self.closure_sigmas = closure_sigmas
        self.keyframes: list[Keyframe] = []
        self.closures: list[Closure] = []  # every registration tried, accepted or not, and the given closures
        self._tried: dict[tuple[int, int], tuple[np.ndarray, int]] = {}  # pair -> (initial guess of the last try, tries)
        self._tries_as_later: dict[int, int] = {}  # keyframe step -> registrations with it as the later keyframe

    def _untried(self, i: int, j: int, init: np.ndarray) -> bool:
        """Whether pair (i, j) was never registered, or fewer than max_tries times and only from a guess far from `init`."""
        p, last = self.params, self._tried.get((i, j))
        if last is None:
            return True
        if last[1] >= p.max_tries or any(c.accepted for c in self.closures if (c.i, c.j) == (i, j)):
            return False
        e = between(last[0], init)
        return math.hypot(e[0], e[1]) > p.retry_m or abs(math.degrees(e[2])) > p.retry_deg

    def candidates(self, poses: np.ndarray) -> list[tuple[Keyframe, Keyframe]]:
        """(earlier, later) keyframe pairs close in `poses` (T, 3) but far apart in time, not tried from this guess."""
        p = self.params
        kfs = [k for k in self.keyframes if len(k.cloud.points) >= p.min_points]
        pairs = []
        for b, later in enumerate(kfs):
            near = []
            for earlier in kfs[:b]:
                if later.step - earlier.step < p.min_gap:
                    continue
                d = between(poses[earlier.step], poses[later.step])
                if not self._untried(earlier.step, later.step, d):
                    continue
                dist_m, dyaw = math.hypot(d[0], d[1]), abs(math.degrees(d[2]))
                if dist_m <= p.radius_m and dyaw <= p.max_dyaw_deg:
                    near.append((dist_m + dyaw / p.max_dyaw_deg, earlier))
            near.sort(key=lambda e: e[0])
            budget = p.max_total_per_keyframe - self._tries_as_later.get(later.step, 0)
            pairs += [(earlier, later) for _, earlier in near[: max(0, min(p.max_per_keyframe, budget))]]
        return pairs

    def drift_bounds(self, poses: np.ndarray, i: int, j: int) -> tuple[float, float]:
        """(metres, radians): GATE_SIGMAS x the odometry's first-order std of the relative pose i -> j.

        Translation: n (sx^2 + sy^2) + st^2 sum_k |p_j - p_k|^2 over the n = j - i
        steps (a heading error at step k swings the rest of the path about p_k);
        rotation: st sqrt(n). Closures between i and j only shrink the true
        uncertainty, so these bounds are loose, never tight.
        """
        sx, sy, st = self.odometry_sigmas
        n = j - i
        lever2 = float(np.sum((poses[i:j, :2] - poses[j, :2]) ** 2))
        return GATE_SIGMAS * math.sqrt(n * (sx**2 + sy**2) + st**2 * lever2), GATE_SIGMAS * st * math.sqrt(n)

    def find_closures(self, poses: np.ndarray) -> list[Closure]:
        """Register every candidate pair once; returns the new closures (accepted or not)."""
        p = self.params
        new = []
        for earlier, later in self.candidates(poses):
            init = between(poses[earlier.step], poses[later.step])
            self._tries_as_later[later.step] = self._tries_as_later.get(later.step, 0) + 1
            tries = self._tried.get((earlier.step, later.step), (init, 0))[1]
            self._tried[(earlier.step, later.step)] = (init, tries + 1)
            r = icp_pose2(later.cloud, earlier.cloud, init)
            reasons = []
            correction = between(init, r.rel)
            bound_m, bound_rad = self.drift_bounds(poses, earlier.step, later.step)
            if math.hypot(correction[0], correction[1]) > bound_m + GATE_MARGIN_M or abs(correction[2]) > bound_rad + GATE_MARGIN_RAD:
                reasons.append("inconsistent with odometry")
            if r.fitness < p.min_fitness:
                reasons.append("fitness")
            if r.rmse_m > p.max_rmse_m:
                reasons.append("rmse")
            if not r.planar:
                reasons.append("not planar")
            if r.constraint < p.min_constraint:
                reasons.append("degenerate")
            free_space = closure_free_space(earlier, later, r.rel)
            if free_space > p.max_free_space:
                reasons.append("sees through")
            new.append(
                Closure(
                    earlier.step, later.step, r.rel, r.fitness, r.rmse_m, r.constraint, not reasons, ", ".join(reasons), r.matches, free_space,
                    self.closure_sigmas.copy(),
                )
            )
        self.closures += new
        return new
