"""`frontier_tuned`: frontier-based exploration (Yamauchi 1997) on the agent's own map, with the project's own rules.

FrontierAgent (`frontier_tuned`) is ExploreNav's stronger variant of frontier
exploration, with rules and constants of the project's own (nearest frontier
by geodesic distance plus a turn cost, a blacklist of reached targets,
lookahead). The paper's baseline, as its text describes it, is
explorenav.agents.frontier (`frontier`). Every step FrontierAgent:
1. fuses the depth frame into its OWN OccupancyMap at obs["pose_estimate"]
   (never the true pose), in its own frame: the first estimate is the origin,
   facing +x (explorenav.navigation.PlanningMap), on an 80 m x 80 m, 0.05 m grid centred
   there, so nothing about the house is assumed, not even which way its walls
   run; a copy max-pooled to 0.1 m cells (PLAN_FACTOR) is kept up to date for
   planning;
2. replans every REPLAN_EVERY steps, after a bump (which also marks the
   cell ahead as blocked in its planning layer), when a newly mapped
   obstacle lies on the path ahead, and when its target is settled: no
   longer a frontier, or reached (within REACH_M). A plan works on the
   bounding box of the cells seen so far plus WINDOW_MARGIN_M, so its cost
   follows the explored area, not the 80 m grid:
   - frontier: FREE cells 4-adjacent to UNKNOWN ones, in 8-connected
     clusters of at least MIN_FRONTIER_CELLS (smaller ones are mapping
     noise), minus cells within BLACKLIST_M of targets already reached;
   - traversable: all but OCCUPIED cells and bump marks, grown by INFLATE_M
     (body radius + margin); unknown counts as free;
   - target: the current one while it stays a reachable frontier cell;
     otherwise the reachable frontier cell at least MIN_TARGET_M away with
     the lowest geodesic distance + TURN_COST_M_PER_RAD * |bearing|, from one
     fast-marching field grown from the agent; the path descends that field;
3. follows the path: aims at the farthest waypoint up to LOOKAHEAD_M further
   along it that a straight line reaches over traversable cells, turns 9 deg
   toward it while the heading error exceeds HEADING_TOL_RAD, else steps forward;
4. with no reachable frontier, turns in place for one revolution, then takes
   uniformly random primitives, until a replan finds a frontier.

The camera only sees the floor from BLIND_M = 1.73 m ahead, which shapes the
target rules: a frontier is resolved by looking at it from a distance, not by
standing on it. So new targets lie beyond BLIND_M, and walking toward one
looks at it; a target counts as reached at REACH_M < BLIND_M, as walking on
would reveal nothing more, and if it is still a frontier then, it is dropped
for good (BLACKLIST_M): what lies behind it is hidden from where we came.

OracleAgent (explorenav.agents.oracle) runs the same loop on its own coverage map
but plans on the true house layout: an upper reference for map-based exploration.

Steps 1, 3 and 4 (mapping, bump marks, plan windows, traversable cells, path
following, looking around) are the parts of explorenav.navigation, which
FrontierAgent composes as the paper's frontier, the pose-graph frontier and
the SPL task's GoalNavigator (explorenav.navigation.goal) do.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from explorenav.constants import CAMERA_FOV_DEG, CAMERA_HEIGHT_M, MAP_RES_M, STEP_M, TURN_RAD
from explorenav.mapping.grid import GridSpec
from explorenav.mapping.occupancy import FREE, UNKNOWN
from explorenav.navigation import PLAN_FACTOR, REPLAN_EVERY, LookAround, PathFollower, PlanningMap, Point, traversable_cells
from explorenav.navigation.planning_map import disk_offsets
from explorenav.planning.geodesic import distance_field, path_from_field
from explorenav.sim.actions import Action

MIN_FRONTIER_CELLS = 5  # 0.5 m of frontier at 0.1 m cells
NEAR_BAND_M = 5.0  # the first fast-marching pass of a plan stops this far out
# The lowest camera ray, 30 deg down from 1 m up, meets the floor 1.73 m ahead.
BLIND_M = CAMERA_HEIGHT_M / math.tan(math.radians(CAMERA_FOV_DEG / 2))
MIN_TARGET_M = BLIND_M + 0.1  # straight-line distance: nearer frontiers cannot be looked at
REACH_M = 1.3  # a target this near is reached: below BLIND_M, walking on would reveal nothing more
BLACKLIST_M = 0.5  # frontier cells this near a reached target are never targeted again
TURN_COST_M_PER_RAD = STEP_M / TURN_RAD  # a 9 deg turn costs one step, as a 0.25 m move does


class FrontierAgent:
    """ExploreNav's tuned frontier exploration on the agent's own occupancy map (see the module docstring).

    Parts, rebuilt each episode: `map` (PlanningMap), `follower` (PathFollower),
    `look_around` (LookAround), and `blacklist` ((rows, cols) bool planning cells).
    """

    name = "frontier_tuned"
    world_aligned = False  # map in the agent's own start frame (PlanningMap)

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.look_around = LookAround(self.rng)
        self._blacklist_offsets = disk_offsets(BLACKLIST_M, MAP_RES_M * PLAN_FACTOR)

    def reset(self, obs, info) -> None:
        """New map from the first pose estimate on; `info` (which holds the true pose) is not read."""
        self.map = PlanningMap(obs["pose_estimate"], obs["depth"].shape[0], self.world_aligned)
        self.follower = PathFollower()
        self.look_around.stop()
        self.blacklist = np.zeros(self.map.spec.shape, dtype=bool)
        self.steps_since_plan = REPLAN_EVERY  # plan on the first step
        self.last_action = Action.FORWARD

    def act(self, obs) -> int:
        x_m, y_m, yaw_rad, bumped = self.map.observe(obs, self.last_action)
        follower = self.follower
        need_plan = bumped or self.steps_since_plan >= REPLAN_EVERY
        if follower.target is not None:
            if not self._is_frontier(*follower.target):
                need_plan = True
            elif math.dist((x_m, y_m), follower.target) < REACH_M:
                self._blacklist(*follower.target)
                need_plan = True
            elif follower.blocked(self.map, x_m, y_m):
                need_plan = True
        if need_plan:
            self._replan(x_m, y_m, yaw_rad)
        self.steps_since_plan += 1
        self.last_action = self.look_around.next_action() if follower.path is None else follower.next_action(x_m, y_m, yaw_rad)
        return int(self.last_action)

    def _blacklist(self, x_m: float, y_m: float) -> None:
        """Never target the frontier cells within BLACKLIST_M of the point again."""
        spec = self.map.spec
        r, c = spec.world_to_cell(x_m, y_m)
        dr, dc = self._blacklist_offsets
        rr, cc = r + dr, c + dc
        ok = spec.contains(rr, cc)
        self.blacklist[rr[ok], cc[ok]] = True

    # -- planning --------------------------------------------------------------------------------
    def _replan(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        self.steps_since_plan = 0
        rows, cols, window = self.map.plan_area(x_m, y_m)
        traversable = traversable_cells(self.map.occupied(rows, cols), self.map.bump_marks[rows, cols], window, x_m, y_m)
        frontier = self._frontier_cells(rows, cols)
        # March only out to NEAR_BAND_M first (~4x cheaper); the whole window only if the band cannot decide.
        for band_m in (NEAR_BAND_M, math.inf):
            dist_m = distance_field(traversable, window, (x_m, y_m), max_dist_m=band_m)
            target = self._choose_target(frontier, dist_m, window, x_m, y_m, yaw_rad, band_m)
            if target is not None:
                break
        path = None if target is None else path_from_field(dist_m, window, target)
        if path is None:
            self.follower.drop()
            return
        self.follower.adopt(target, path, window, traversable)
        self.look_around.stop()

    def _frontier_cells(self, rows: slice, cols: slice) -> np.ndarray:
        """(h, w) bool of a plan window: FREE cells 4-adjacent to UNKNOWN ones, in 8-connected
        clusters of at least MIN_FRONTIER_CELLS, not blacklisted."""
        pooled = self.map.pooled[rows, cols]
        unknown = pooled == UNKNOWN
        near_unknown = np.zeros_like(unknown)
        near_unknown[1:] |= unknown[:-1]
        near_unknown[:-1] |= unknown[1:]
        near_unknown[:, 1:] |= unknown[:, :-1]
        near_unknown[:, :-1] |= unknown[:, 1:]
        frontier = (pooled == FREE) & near_unknown & ~self.blacklist[rows, cols]
        clusters, _ = ndimage.label(frontier, structure=np.ones((3, 3), dtype=bool))
        big = np.bincount(clusters.ravel()) >= MIN_FRONTIER_CELLS
        big[0] = False
        return big[clusters]

    def _choose_target(
        self,
        frontier: np.ndarray,
        dist_m: np.ndarray,
        window: GridSpec,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        band_m: float,
    ) -> Point | None:
        """The target's world centre, or None when `dist_m` (exact up to band_m, inf beyond) cannot tell.

        The current target is kept while it is still a reachable frontier cell;
        otherwise the new one is the reachable frontier cell at least
        MIN_TARGET_M away with the lowest geodesic distance +
        TURN_COST_M_PER_RAD * |bearing|, since turning to a target costs steps
        as walking does.
        """
        current = self.follower.target
        if current is not None:
            r, c = (int(v) for v in window.world_to_cell(*current))
            if window.contains(r, c) and frontier[r, c]:
                if np.isfinite(dist_m[r, c]):
                    return current
                if np.isfinite(band_m):
                    return None  # maybe just beyond the band
        rr, cc = np.nonzero(frontier & np.isfinite(dist_m))
        xs, ys = window.cell_centers()
        tx, ty = xs[cc], ys[rr]
        far = np.hypot(tx - x_m, ty - y_m) >= MIN_TARGET_M
        rr, cc, tx, ty = rr[far], cc[far], tx[far], ty[far]
        if rr.size == 0:
            return None
        bearing_rad = np.abs(np.remainder(np.arctan2(ty - y_m, tx - x_m) - yaw_rad + math.pi, 2 * math.pi) - math.pi)
        cost_m = dist_m[rr, cc] + TURN_COST_M_PER_RAD * bearing_rad
        best = int(np.argmin(cost_m))
        if cost_m[best] > band_m:
            return None  # a cell beyond the band could cost less
        return float(tx[best]), float(ty[best])

    def _is_frontier(self, x_m: float, y_m: float) -> bool:
        """Whether the plan cell holding the point is still FREE and 4-adjacent to an UNKNOWN one."""
        spec = self.map.spec
        r, c = (int(v) for v in spec.world_to_cell(x_m, y_m))
        if not (1 <= r < spec.rows - 1 and 1 <= c < spec.cols - 1):
            return False
        p = self.map.pooled
        return bool(p[r, c] == FREE and UNKNOWN in (p[r - 1, c], p[r + 1, c], p[r, c - 1], p[r, c + 1]))
