"""A gtsam Pose2 factor graph over an episode: odometry factors, ICP loop closures, Levenberg-Marquardt.

Nodes: one Pose2 (x_m, y_m, yaw_rad, world frame) per observation, t = 0..T-1.
Factors:
- a prior on node 0 at the start estimate (which is exact: x_hat_0 = x_0);
- BetweenFactorPose2(t, t+1) per step with the odometry increment
  (forward_m, left_m, dyaw_rad) in the frame of pose t, i.e. the noisy
  increment the env's odometry reported (explorenav.sim.odometry). Its sigmas
  follow the noise model: eta * (0.25 m, 0.25 m, 9 deg) times the standard
  deviation of N(0, 1) truncated to [-1, 1] (0.5396), floored at
  SIGMA_FLOOR so that eta = 0 still gives a well-posed graph;
- BetweenFactorPose2(i, j) per accepted loop closure, with a Huber kernel
  (gtsam.noiseModel.Robust) around closure_sigmas(eta, span): the ICP error
  plus the distortion of the submaps, which grows with eta.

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
  the odometry's drift between the two keyframes (PoseGraph.drift_bounds)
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
has moved by retry_m / retry_deg since its last try. After a round with an accepted
closure the graph is re-solved, and the next round proposes candidates from
the improved poses. `optimize` replays an episode as the online agent does:
a round every `every_k` steps over the keyframes seen so far (a revisit is
registered while its drift is still small), then up to `rounds` rounds over
the whole episode.

Scores (true poses as reference; the trajectories start at the same pose,
so no alignment): ATE RMSE = sqrt(mean_t |p_t - p_true_t|^2) in metres, the
RMS and the final heading error in degrees (the final one is one sample of
the drift since the last closure: noisy), the ATE after the best rigid
alignment (the trajectory's shape alone), the ATE the accepted pairs would give at
their true relative poses (exact_closure_poses: a diagnostic), and, per accepted closure, whether it was
wrong: its relative pose differs from the true one by more than
WRONG_CLOSURE_M or WRONG_CLOSURE_DEG.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import gtsam
import numpy as np
import open3d as o3d

from explorenav.camera import CameraModel
from explorenav.constants import DEPTH_CLIP_M, OBSTACLE_MAX_HEIGHT_M, OBSTACLE_MIN_HEIGHT_M
from explorenav.errors import ExploreNavError
from explorenav.io import write_json_atomic, write_text_atomic
from explorenav.sim.odometry import NOISE_SCALE
from explorenav.slam.cloud import frames_cloud, height_band, world_to_camera
from explorenav.slam.frames import Frames, load_frames, poses_csv, resolve_frames_path
from explorenav.slam.se2 import between, compose, integrate, wrap

# Std of N(0, 1) truncated to [-1, 1]: sqrt(1 - 2 phi(1) / (Phi(1) - Phi(-1))).
TRUNCATED_STD = math.sqrt(1.0 - 2.0 * math.exp(-0.5) / math.sqrt(2.0 * math.pi) / math.erf(1.0 / math.sqrt(2.0)))
SIGMA_FLOOR = np.array([0.002, 0.002, math.radians(0.05)])  # m, m, rad per step
PRIOR_SIGMAS = np.array([1e-4, 1e-4, 1e-5])
# ICP closure sigmas (closure_sigmas): the registration's own error plus the distortion of the two
# keyframe submaps, whose frames sit at dead-reckoned poses; both fitted to the accepted closures of the
# 40 frontier episodes against their true relative poses (errors 1.2/1.9 cm, 0.53 deg at eta 0.04,
# 2.9/3.2 cm, 1.05 deg at eta 0.10).
CLOSURE_SIGMA_FLOOR = np.array([0.01, 0.012, math.radians(0.35)])  # m, m, rad: ICP on exact submaps
CLOSURE_SPAN_GAIN = 1.8  # measured variance / the random-walk model's (lever arms of the yaw error)
GIVEN_CLOSURE_SIGMAS = np.array([0.001, 0.001, math.radians(0.05)])  # closures known exactly (tests, ground truth)
HUBER_K = 1.345  # whitened units
ICP_SCALES_M = (0.8, 0.4, 0.2, 0.1)  # correspondence distance per ICP stage, coarse to fine
NORMAL_RADIUS_M = 0.15
MAX_TILT_DEG = 2.0
GATE_SIGMAS = 3.0  # an ICP correction beyond this many odometry stds (plus the margins) is rejected
GATE_MARGIN_M = 0.1
GATE_MARGIN_RAD = math.radians(2.0)
FREE_SPACE_MARGIN_M = 0.15
WRONG_CLOSURE_M = 0.2
WRONG_CLOSURE_DEG = 3.0


def odometry_sigmas(eta: float) -> np.ndarray:
    """(3,) per-step odometry sigmas (m, m, rad) for noise level eta."""
    return np.maximum(TRUNCATED_STD * eta * NOISE_SCALE, SIGMA_FLOOR)


def closure_sigmas(eta: float, span: int) -> np.ndarray:
    """(3,) sigmas (m, m, rad) of an ICP closure between two keyframe submaps of `span` frames.

    Each submap is placed at about the mean of its frames' poses, which random-walk away from the
    keyframe's: variance sigma_odo^2 (n-1)(2n-1)/(6n) per submap, twice for the pair, times
    CLOSURE_SPAN_GAIN; added to CLOSURE_SIGMA_FLOOR^2.
    """
    n = max(int(span), 1)
    walk = 2.0 * (n - 1) * (2 * n - 1) / (6.0 * n) * CLOSURE_SPAN_GAIN
    return np.sqrt(CLOSURE_SIGMA_FLOOR**2 + walk * (TRUNCATED_STD * eta * NOISE_SCALE) ** 2)


@dataclass(frozen=True)
class PoseGraphParams:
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
    for dist in ICP_SCALES_M:
        result = o3d.pipelines.registration.registration_icp(source, target, dist, t, estimation, criteria)
        t = result.transformation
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


class PoseGraph:
    """Odometry for every step, keyframes and closures; `solve` runs LM over all of it.

    Used offline by `optimize` and online by PoseGraphFrontierAgent.
    """

    def __init__(self, start: np.ndarray, noise_eta: float, params: PoseGraphParams = PoseGraphParams()):
        self.start = np.asarray(start, np.float64)
        self.noise_eta = float(noise_eta)
        self.params = params
        self.sigmas = odometry_sigmas(noise_eta)
        self.closure_sigmas = closure_sigmas(noise_eta, params.span)
        self.odometry: list[np.ndarray] = []
        self._poses: list[np.ndarray] = [self.start]  # current best estimate of every node
        self.keyframes: list[Keyframe] = []
        self.closures: list[Closure] = []  # every registration tried, accepted or not
        self._tried: dict[tuple[int, int], tuple[np.ndarray, int]] = {}  # pair -> (initial guess of the last try, tries)
        self._tries_as_later: dict[int, int] = {}  # keyframe step -> registrations with it as the later keyframe

    @property
    def num_poses(self) -> int:
        return len(self.odometry) + 1

    @property
    def accepted(self) -> list[Closure]:
        return [c for c in self.closures if c.accepted]

    @property
    def poses(self) -> np.ndarray:
        """(T, 3) the current best estimate: the last solution, extended by the odometry since."""
        return np.array(self._poses)

    @property
    def last_pose(self) -> np.ndarray:
        return self._poses[-1]

    def add_odometry(self, increment: np.ndarray) -> None:
        """Append the (3,) increment from the last pose to a new one."""
        self.odometry.append(np.asarray(increment, np.float64))
        self._poses.append(compose(self._poses[-1], self.odometry[-1]))

    def update(self) -> int:
        """One round: register the candidates of the current estimate, re-solve if any closure was accepted.

        Returns the number of closures accepted in this round.
        """
        accepted = sum(c.accepted for c in self.find_closures(self.poses))
        if accepted:
            self._poses = list(self.solve(self.poses))
        return accepted

    def add_keyframe(
        self,
        step: int,
        cloud: o3d.geometry.PointCloud,
        depth_mm: np.ndarray | None = None,
        rel_poses: np.ndarray | None = None,
        camera: CameraModel | None = None,
    ) -> None:
        """A keyframe; with its frames (depth_mm, rel_poses, camera) its closures get the free-space check."""
        self.keyframes.append(Keyframe(step, cloud, depth_mm, rel_poses, camera))

    def add_closure(self, i: int, j: int, rel: np.ndarray, sigmas: np.ndarray = GIVEN_CLOSURE_SIGMAS) -> None:
        """A known loop closure: pose j in the frame of pose i, with its (3,) sigmas (m, m, rad)."""
        closure = Closure(i, j, np.asarray(rel, np.float64), 1.0, 0.0, 1.0, True, "given", sigmas=np.asarray(sigmas, np.float64))
        self.closures.append(closure)

    def dead_reckoning(self) -> np.ndarray:
        """(T, 3) the odometry integrated from the start."""
        return integrate(self.start, np.array(self.odometry).reshape(-1, 3))

    # -- loop closures -------------------------------------------------------------------------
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
        sx, sy, st = self.sigmas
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

    # -- optimisation --------------------------------------------------------------------------
    def graph(self) -> gtsam.NonlinearFactorGraph:
        """The factor graph: prior, odometry chain, accepted closures with a Huber kernel."""
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*self.start), gtsam.noiseModel.Diagonal.Sigmas(PRIOR_SIGMAS)))
        odometry_noise = gtsam.noiseModel.Diagonal.Sigmas(self.sigmas)
        for t, d in enumerate(self.odometry):
            graph.add(gtsam.BetweenFactorPose2(t, t + 1, gtsam.Pose2(*d), odometry_noise))
        huber = gtsam.noiseModel.mEstimator.Huber.Create(HUBER_K)
        for c in self.accepted:
            closure_noise = gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Diagonal.Sigmas(c.sigmas))
            graph.add(gtsam.BetweenFactorPose2(c.i, c.j, gtsam.Pose2(*c.rel), closure_noise))
        return graph

    def solve(self, initial: np.ndarray | None = None) -> np.ndarray:
        """(T, 3) Levenberg-Marquardt optimum, started from `initial` (T, 3) (dead reckoning if None)."""
        if not self.accepted:
            return self.dead_reckoning()
        initial = self.dead_reckoning() if initial is None else initial
        values = gtsam.Values()
        for t, pose in enumerate(initial):
            values.insert(t, gtsam.Pose2(*pose))
        result = gtsam.LevenbergMarquardtOptimizer(self.graph(), values, gtsam.LevenbergMarquardtParams()).optimize()
        return np.array([[p.x(), p.y(), p.theta()] for p in (result.atPose2(t) for t in range(self.num_poses))])


# -- scores -------------------------------------------------------------------------------------
def ate_rmse(poses: np.ndarray, true_poses: np.ndarray) -> float:
    """Absolute trajectory error, metres: RMS of the position errors, no alignment."""
    return float(np.sqrt(np.mean(np.sum((poses[:, :2] - true_poses[:, :2]) ** 2, axis=1))))


def aligned_ate_rmse(poses: np.ndarray, true_poses: np.ndarray) -> float:
    """ATE after the rigid 2D motion that best aligns the positions to the true ones (Kabsch): the shape
    error alone, blind to a common rotation, e.g. the drift before the first loop closure."""
    a, b = poses[:, :2], true_poses[:, :2]
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(u @ vt))
    r = (u @ np.diag([1.0, d]) @ vt).T  # rotation taking a onto b
    return float(np.sqrt(np.mean(np.sum(((a - ca) @ r.T + cb - b) ** 2, axis=1))))


def heading_rmse_deg(poses: np.ndarray, true_poses: np.ndarray) -> float:
    """RMS heading error over the trajectory, degrees."""
    return float(math.degrees(np.sqrt(np.mean(wrap(poses[:, 2] - true_poses[:, 2]) ** 2))))


def final_heading_error_deg(poses: np.ndarray, true_poses: np.ndarray) -> float:
    return float(abs(math.degrees(wrap(poses[-1, 2] - true_poses[-1, 2]))))


def closure_error(c: Closure, true_poses: np.ndarray) -> tuple[float, float]:
    """(translation m, rotation deg) between a closure's relative pose and the true one."""
    e = between(between(true_poses[c.i], true_poses[c.j]), c.rel)
    return float(math.hypot(e[0], e[1])), float(abs(math.degrees(e[2])))


# -- offline ------------------------------------------------------------------------------------
def keyframe_steps(num_poses: int, params: PoseGraphParams) -> list[int]:
    return list(range(params.keyframe_every - 1, num_poses, params.keyframe_every))


def episode_keyframe(frames: Frames, step: int, params: PoseGraphParams) -> Keyframe:
    """The keyframe of a recorded step: its last `span` frames and their cloud in its robot frame."""
    lo = max(step - params.span + 1, 0)
    rel = between(frames.est_poses[step], frames.est_poses[lo : step + 1])
    depth = frames.depth_mm[lo : step + 1]
    return Keyframe(step, keyframe_cloud(depth, rel, frames.camera, params.voxel_m), depth, rel, frames.camera)


def optimize(frames_path: str | Path | Frames, **params) -> tuple[np.ndarray, dict]:
    """Optimised poses (T, 3) of a recorded episode and a report.

    Replays the episode as the online agent would (odometry and keyframes in
    order, a closure round every `every_k` steps over the keyframes so far,
    so a revisit is registered while its drift is still small), then runs up
    to `rounds` rounds over the whole episode.

    `frames_path`: anything load_frames accepts (frames.npz, a rollout folder
    or its summary.json, an eval episode JSON) or a loaded Frames; `params`:
    PoseGraphParams fields.
    """
    frames = frames_path if isinstance(frames_path, Frames) else load_frames(frames_path)
    try:
        p = replace(PoseGraphParams(), **params)
    except TypeError as err:
        raise ExploreNavError(f"pose graph: {err}") from None
    t_start = time.perf_counter()
    seconds = {"keyframes": 0.0, "closures_and_solves": 0.0}
    pg = PoseGraph(frames.est_poses[0], frames.noise_eta, p)
    kf_steps = set(keyframe_steps(frames.num_frames, p))
    odometry = frames.odometry
    rounds = 0
    for t in range(frames.num_frames):
        if t > 0:
            pg.add_odometry(odometry[t - 1])
        if t in kf_steps:
            t0 = time.perf_counter()
            pg.keyframes.append(episode_keyframe(frames, t, p))
            seconds["keyframes"] += time.perf_counter() - t0
        if t > 0 and t % p.every_k == 0:
            t0 = time.perf_counter()
            pg.update()
            seconds["closures_and_solves"] += time.perf_counter() - t0
    for _ in range(p.rounds):
        rounds += 1
        t0 = time.perf_counter()
        accepted = pg.update()
        seconds["closures_and_solves"] += time.perf_counter() - t0
        if not accepted:
            break
    seconds["total"] = time.perf_counter() - t_start
    return pg.poses, posegraph_report(pg, frames, pg.dead_reckoning(), pg.poses, seconds, rounds)


def exact_closure_poses(pg: PoseGraph, true_poses: np.ndarray) -> np.ndarray:
    """(T, 3) the optimum with the accepted closure pairs at their TRUE relative poses (diagnostic): what
    the chosen pairs give with perfect registration, which separates closure errors from too few pairs."""
    exact = PoseGraph(pg.start, pg.noise_eta, pg.params)
    exact.odometry = list(pg.odometry)
    for c in pg.accepted:
        exact.add_closure(c.i, c.j, between(true_poses[c.i], true_poses[c.j]), GIVEN_CLOSURE_SIGMAS)
    return exact.solve()


def posegraph_report(pg: PoseGraph, frames: Frames, dead: np.ndarray, poses: np.ndarray, seconds: dict, rounds: int) -> dict:
    true = frames.true_poses
    closures = []
    for c in pg.closures:
        err_m, err_deg = closure_error(c, true)
        wrong = err_m > WRONG_CLOSURE_M or err_deg > WRONG_CLOSURE_DEG
        closures.append(
            {
                "i": c.i,
                "j": c.j,
                "accepted": c.accepted,
                "reason": c.reason,
                "fitness": round(c.fitness, 3),
                "rmse_m": round(c.rmse_m, 4),
                "constraint": round(c.constraint, 3),
                "matches": c.matches,
                "free_space": round(c.free_space, 3),
                "error_m": round(err_m, 3),
                "error_deg": round(err_deg, 2),
                "wrong": wrong,
            }
        )
    accepted = [c for c in closures if c["accepted"]]
    return {
        "house_id": frames.house_id,
        "noise_eta": frames.noise_eta,
        "frames": frames.num_frames,
        "keyframes": len(pg.keyframes),
        "rounds": rounds,
        "closures": {
            "proposed": len(closures),  # registrations tried (a pair retried from a moved guess counts again)
            "accepted": len(accepted),
            "accepted_wrong": sum(c["wrong"] for c in accepted),
            "rejected_right": sum(not c["wrong"] for c in closures if not c["accepted"]),
            "wrong_if": f"relative pose error > {WRONG_CLOSURE_M} m or > {WRONG_CLOSURE_DEG} deg vs the true poses",
        },
        "ate_rmse_m": {"dead_reckoning": round(ate_rmse(dead, true), 4), "optimized": round(ate_rmse(poses, true), 4)},
        "ate_rmse_exact_closures_m": round(ate_rmse(exact_closure_poses(pg, true), true), 4),  # same pairs, true relative poses
        "aligned_ate_rmse_m": {"dead_reckoning": round(aligned_ate_rmse(dead, true), 4), "optimized": round(aligned_ate_rmse(poses, true), 4)},
        "heading_rmse_deg": {"dead_reckoning": round(heading_rmse_deg(dead, true), 3), "optimized": round(heading_rmse_deg(poses, true), 3)},
        "final_heading_error_deg": {
            "dead_reckoning": round(final_heading_error_deg(dead, true), 3),
            "optimized": round(final_heading_error_deg(poses, true), 3),
        },
        "odometry_sigmas": [round(float(s), 6) for s in pg.sigmas],
        "closure_sigmas": [round(float(s), 6) for s in pg.closure_sigmas],
        "params": asdict(pg.params),
        "seconds": {k: round(v, 3) for k, v in seconds.items()},
        "closure_list": closures,
    }


def outputs_prefix(frames_file: Path) -> str:
    """"" for a rollout's frames.npz, "ep007." for an eval episode's ep007.frames.npz: names outputs beside it."""
    name = Path(frames_file).name
    return name[: -len("frames.npz")] if name.endswith(".frames.npz") else ""


def optimize_to_files(frames_path: str | Path, out_dir: str | Path | None = None, **params) -> tuple[dict, list[Path]]:
    """`explorenav map optimize`: optimise and write PREFIXposegraph.json and PREFIXposes_optimized.csv.

    out_dir defaults to the folder of the frames file; PREFIX is outputs_prefix
    of the frames file, so the episodes of one eval run folder do not
    overwrite each other. Returns the report (without the per-closure list,
    which is in the JSON file) and the written paths.
    """
    frames_file = resolve_frames_path(frames_path)
    poses, report = optimize(load_frames(frames_file), **params)
    out = Path(out_dir) if out_dir is not None else frames_file.parent
    prefix = outputs_prefix(frames_file)
    paths = [out / f"{prefix}posegraph.json", out / f"{prefix}poses_optimized.csv"]
    write_json_atomic(paths[0], report)
    write_text_atomic(paths[1], poses_csv(poses))
    return {k: v for k, v in report.items() if k != "closure_list"}, paths
