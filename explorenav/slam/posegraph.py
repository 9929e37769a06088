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

Keyframes and the loop-closure search (candidate pairs, ICP, the acceptance
gates) are in explorenav.slam.closures. PoseGraph.update runs one search
round over the current estimate; after a round with an accepted closure the
graph is re-solved, and the next round proposes candidates from the improved
poses. `optimize` replays an episode as the online agent does:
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
from dataclasses import asdict, replace
from pathlib import Path

import gtsam
import numpy as np
import open3d as o3d

from explorenav.camera import CameraModel
from explorenav.errors import ExploreNavError
from explorenav.io import write_json_atomic, write_text_atomic
from explorenav.sim.odometry import NOISE_SCALE
from explorenav.slam.closures import CLOSURE_SIGMA_FLOOR, Closure, ClosureSearch, Keyframe, PoseGraphParams, keyframe_cloud
from explorenav.slam.frames import Frames, load_frames, poses_csv, resolve_frames_path
from explorenav.slam.se2 import between, compose, integrate, wrap

# Std of N(0, 1) truncated to [-1, 1]: sqrt(1 - 2 phi(1) / (Phi(1) - Phi(-1))).
TRUNCATED_STD = math.sqrt(1.0 - 2.0 * math.exp(-0.5) / math.sqrt(2.0 * math.pi) / math.erf(1.0 / math.sqrt(2.0)))
SIGMA_FLOOR = np.array([0.002, 0.002, math.radians(0.05)])  # m, m, rad per step
PRIOR_SIGMAS = np.array([1e-4, 1e-4, 1e-5])
# ICP closure sigmas (closure_sigmas): the registration's own error (CLOSURE_SIGMA_FLOOR) plus the distortion
# of the two keyframe submaps, whose frames sit at dead-reckoned poses; both fitted to the accepted closures of the
# 40 frontier episodes against their true relative poses (errors 1.2/1.9 cm, 0.53 deg at eta 0.04,
# 2.9/3.2 cm, 1.05 deg at eta 0.10).
CLOSURE_SPAN_GAIN = 1.8  # measured variance / the random-walk model's (lever arms of the yaw error)
GIVEN_CLOSURE_SIGMAS = np.array([0.001, 0.001, math.radians(0.05)])  # closures known exactly (tests, ground truth)
HUBER_K = 1.345  # whitened units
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


class PoseGraph:
    """Odometry for every step and a ClosureSearch over its keyframes; `update` runs a closure round, `solve` LM.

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
        self.search = ClosureSearch(params, self.sigmas, self.closure_sigmas)

    @property
    def num_poses(self) -> int:
        return len(self.odometry) + 1

    @property
    def keyframes(self) -> list[Keyframe]:
        return self.search.keyframes

    @property
    def closures(self) -> list[Closure]:
        """Every registration tried, accepted or not, and the given closures."""
        return self.search.closures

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
        accepted = sum(c.accepted for c in self.search.find_closures(self.poses))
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


def write_posegraph_json(path: str | Path, report: dict) -> None:
    """A posegraph.json: the report without its wall times ("seconds"), so that the same episode gives the
    same bytes (the returned report keeps them)."""
    write_json_atomic(path, {k: v for k, v in report.items() if k != "seconds"})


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
    write_posegraph_json(paths[0], report)
    write_text_atomic(paths[1], poses_csv(poses))
    return {k: v for k, v in report.items() if k != "closure_list"}, paths
