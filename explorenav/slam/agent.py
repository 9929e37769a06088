"""FrontierAgent on a map rebuilt from pose-graph-optimised poses ("frontier_pg").

PoseGraphFrontierAgent runs FrontierAgent's loop unchanged, but on its own
pose estimate instead of obs["pose_estimate"]:
- every observation adds an odometry factor, the increment between two
  consecutive obs["pose_estimate"] (the noisy odometry; info["pose"], the
  true pose, is never read), and its depth frame is kept (uint16 mm, 12.8 kB
  at 80x80);
- every `keyframe_every` steps a keyframe cloud is made from the last `span`
  frames (explorenav.slam.posegraph);
- every `every_k` steps a closure round runs over the keyframes so far
  (PoseGraph.update: ICP on the candidate pairs, then Levenberg-Marquardt
  over the whole graph if a closure was accepted). When it accepted one, the
  occupancy map is rebuilt from every kept frame at its optimised pose, the
  target is moved with the correction of the agent's pose, and the path is
  replanned (it was made in the old frame); with noise_eta = 0 the odometry
  is exact and no round runs: the agent is FrontierAgent;
- the agent's pose is the graph's current estimate: the last solution
  extended by the odometry since, so between optimisations it dead-reckons.

Bump marks and blacklisted targets stay where they were put (a few cells,
shifted by at most the correction).

Cost per optimisation (`stats`: one dict per closure round with step,
keyframes, closures tried / accepted, seconds of the round and of the map
rebuild; `cost_summary()` aggregates). Measured on 12 benchmark episodes x
2 noise levels, 1000 steps, every_k 50, on 2 cores shared with other jobs
(load ~6): a closure round (ICP on the new candidates + LM over <= 1000
nodes when one is accepted) takes 0.10 s on average at eta 0.04 and
0.22 s at eta 0.10, 2.8 s at worst; a map rebuild (one OccupancyMap fuse
per kept frame, so it grows with the step) 0.35 s on average, 0.92 s at
worst, 2.5 / 3.7 rebuilds per episode; a keyframe cloud ~20 ms every 10
steps. A whole episode runs in 8.5 / 11.3 s against 5.0 / 4.5 s for
FrontierAgent.

`noise_eta` sets the odometry sigmas of the graph (a calibration the robot
would know); make_agent passes the env's eta (eval: each job's noise level,
rollout: --noise); without one the default is the benchmark's largest, 0.10.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from explorenav.agents.frontier_tuned import FrontierAgent
from explorenav.navigation import REPLAN_EVERY
from explorenav.slam.frames import depth_from_mm, depth_to_mm
from explorenav.slam.posegraph import PoseGraph, PoseGraphParams, keyframe_cloud
from explorenav.slam.se2 import between, compose


class PoseGraphFrontierAgent(FrontierAgent):
    """Frontier exploration on a map from pose-graph-optimised poses (see the module docstring)."""

    name = "frontier_pg"

    def __init__(self, seed: int = 0, every_k: int = 50, noise_eta: float = 0.10, **params):
        super().__init__(seed)
        self.noise_eta = float(noise_eta)
        self.params = replace(PoseGraphParams(), every_k=every_k, **params)

    def reset(self, obs, info) -> None:
        """New map and graph at the first pose estimate; `info` (which holds the true pose) is not read."""
        super().reset(obs, info)
        start = np.asarray(obs["pose_estimate"], np.float64)
        self.graph = PoseGraph(start, self.noise_eta, self.params)
        self._depth_mm: list[np.ndarray] = []
        self._est: list[np.ndarray] = []
        self.stats: list[dict] = []

    def act(self, obs) -> int:
        est = np.asarray(obs["pose_estimate"], np.float64)
        if self._est:
            self.graph.add_odometry(between(self._est[-1], est))
        self._est.append(est)
        self._depth_mm.append(depth_to_mm(obs["depth"][..., 0]))
        t = len(self._est) - 1
        p = self.params
        if (t + 1) % p.keyframe_every == 0:
            self._add_keyframe(t)
        if t > 0 and t % p.every_k == 0 and self.noise_eta > 0:
            self._optimise(t)
        own = dict(obs)
        own["pose_estimate"] = self.graph.last_pose.astype(np.float32)
        return super().act(own)

    # -- the graph -------------------------------------------------------------------------------
    def _add_keyframe(self, t: int) -> None:
        lo = max(t - self.params.span + 1, 0)
        rel = between(self._est[t], np.array(self._est[lo : t + 1]))
        depth = np.stack(self._depth_mm[lo : t + 1])
        camera = self.map.occupancy.camera
        self.graph.add_keyframe(t, keyframe_cloud(depth, rel, camera, self.params.voxel_m), depth, rel, camera)

    def _optimise(self, t: int) -> None:
        tried = len(self.graph.closures)
        before = self.graph.last_pose
        t0 = time.perf_counter()
        accepted = self.graph.update()
        round_s = time.perf_counter() - t0
        rebuild_s = 0.0
        if accepted:
            t0 = time.perf_counter()
            self._rebuild_map(t)
            self._move_plan(np.array(self.map.own_pose(before)), np.array(self.map.own_pose(self.graph.last_pose)))
            rebuild_s = time.perf_counter() - t0
        self.stats.append(
            {
                "step": t,
                "keyframes": len(self.graph.keyframes),
                "tried": len(self.graph.closures) - tried,
                "accepted": accepted,
                "round_s": round(round_s, 4),
                "rebuild_s": round(rebuild_s, 4),
            }
        )

    def _rebuild_map(self, t: int) -> None:
        """Re-fuse frames 0..t-1 at their optimised poses (frame t is fused by FrontierAgent.act)."""
        poses = self.graph.poses
        self.map.clear()
        for k in range(t):
            self.map.fuse(depth_from_mm(self._depth_mm[k]), *self.map.own_pose(poses[k]))
        self.steps_since_plan = REPLAN_EVERY

    def _move_plan(self, before: np.ndarray, after: np.ndarray) -> None:
        """Carry the target and path along with the correction of the agent's own pose (from `before` to
        `after`, both in the map frame), so the replan that follows a rebuild keeps heading for the target while it is a frontier."""

        def move(xy: np.ndarray) -> np.ndarray:
            """(..., 2) map-frame points: seen from `before`, put at the same place as seen from `after`."""
            as_poses = np.concatenate([xy, np.zeros((*xy.shape[:-1], 1))], axis=-1)
            return compose(after, between(before, as_poses))[..., :2]

        follower = self.follower
        if follower.target is not None:
            follower.target = tuple(float(v) for v in move(np.array(follower.target)))
        if follower.path is not None:
            follower.path = move(follower.path)

    def episode_extras(self) -> dict:
        """What an evaluation records of this episode besides coverage: {"posegraph_cost": cost_summary()}."""
        return {"posegraph_cost": self.cost_summary()}

    def cost_summary(self) -> dict:
        """Mean and max seconds of the closure rounds and map rebuilds so far."""
        rounds = [s["round_s"] for s in self.stats]
        rebuilds = [s["rebuild_s"] for s in self.stats if s["accepted"]]
        return {
            "rounds": len(rounds),
            "round_s_mean": round(float(np.mean(rounds)), 4) if rounds else 0.0,
            "round_s_max": round(float(np.max(rounds)), 4) if rounds else 0.0,
            "rebuilds": len(rebuilds),
            "rebuild_s_mean": round(float(np.mean(rebuilds)), 4) if rebuilds else 0.0,
            "rebuild_s_max": round(float(np.max(rebuilds)), 4) if rebuilds else 0.0,
            "closures_accepted": len(self.graph.accepted),
            "closures_tried": len(self.graph.closures),
        }
