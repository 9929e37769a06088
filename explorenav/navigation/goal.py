"""A navigator to a known goal position: the frontier agent's parts driven to the goal (the SPL task's, paper §4.4).

`GoalNavigator` uses FrontierAgent's mapping (its own
OccupancyMap from depth, max-pooled to 0.1 m for planning), bump marks,
obstacle-on-path check and path following (the parts of explorenav.navigation,
which FrontierAgent composes too), with the frontier target replaced by the
goal's true position. It plans with the
shared planner (explorenav.planning.geodesic), unknown cells counted as free,
obstacles grown by FrontierAgent's INFLATE_M (or by the body radius where
that closes every way), keeps fusing depth as it moves, and replans after a
bump and when a newly mapped obstacle lies on the next 2 m of its path. It
differs from FrontierAgent in three small ways, all for tight passages: it
steps forward only at the best heading the 9 deg turns allow; a bump next to
a mapped obstacle (a graze) gets a sidestep instead of a bump mark, until it
recurs; and three refused moves in a row get one random primitive. When the
goal is unreachable on its map it goes to the nearest reachable cell and looks
around there (FrontierAgent's fallback), replanning every 8 steps. No pose noise.
It starts from a prior map (the exploration map) or none (`OccupancyMap.paste`).
"""

from __future__ import annotations

import math

import numpy as np

from explorenav.constants import AGENT_RADIUS_M, TURN_RAD
from explorenav.mapping.grid import GridSpec
from explorenav.mapping.occupancy import OCCUPIED
from explorenav.navigation.follower import REPLAN_EVERY, LookAround, PathFollower
from explorenav.navigation.planning_map import PLAN_FACTOR, PlanningMap
from explorenav.navigation.traversable import INFLATE_M, lift_inflation, traversable_cells
from explorenav.planning.geodesic import distance_field, path_from_field
from explorenav.sim.actions import NUM_ACTIONS, Action

BUMP_INFLATE_M = AGENT_RADIUS_M  # a bump mark (0.2 m ahead of the refused move) grown by the body radius
PLAN_INFLATIONS_M = (INFLATE_M, AGENT_RADIUS_M)  # see GoalNavigator._plan_to_goal
GRAZE_M = AGENT_RADIUS_M + 0.1  # a bump this near a mapped obstacle is a graze, see GoalNavigator._on_bump
MAX_GRAZES = 3
SHAKE_AFTER_BUMPS = 3  # this many refused moves in a row: take one random primitive
FORWARD_TOL_RAD = TURN_RAD / 2 + 1e-9  # step forward only at the best heading 9 deg turns allow
GOAL_BAND_FACTOR, GOAL_BAND_M, GOAL_BAND_SAFETY_M = 1.5, 2.0, 0.5  # see GoalNavigator._goal_field


class GoalNavigator:
    """The frontier agent's parts driven to a known goal position (see the module docstring).

    `prior_labels` / `prior_spec`: an occupancy map to start from (the
    exploration map), or None for an empty one. `act` never stops by itself;
    the caller ends the episode when the agent is near enough (`distance_to_goal`).
    Parts, rebuilt each episode: `map` (PlanningMap, in the house's frame: it is
    given the goal's position and a prior map there), `follower` (PathFollower),
    `look_around` (LookAround).
    """

    name = "goal-navigator"

    def __init__(self, goal_xy, prior_labels: np.ndarray | None = None, prior_spec: GridSpec | None = None, seed: int = 0):
        self.rng = np.random.default_rng(seed)  # looking around, and the move that breaks a run of bumps
        self.look_around = LookAround(self.rng)
        self.goal = (float(goal_xy[0]), float(goal_xy[1]))
        if (prior_labels is None) != (prior_spec is None):
            raise ValueError("prior_labels and prior_spec go together")
        self.prior_labels, self.prior_spec = prior_labels, prior_spec
        self.replans = 0

    def reset(self, obs, info) -> None:
        self.map = PlanningMap(obs["pose_estimate"], obs["depth"].shape[0], world_aligned=True)
        self.follower = PathFollower()
        self.look_around.stop()
        self.steps_since_plan = REPLAN_EVERY
        self.last_action = Action.FORWARD
        self.replans = 0
        self.bump_streak = 0
        self.grazes: list[tuple[float, float]] = []
        if self.prior_labels is not None:
            self._paste_prior()

    def _paste_prior(self) -> None:
        """Start from the prior map (grids share the 0.05 m lattice) and refresh the pooled copy there."""
        written = self.map.occupancy.paste(self.prior_labels, self.prior_spec)
        if written is not None:
            r0, c0, r1, c1 = written
            f = PLAN_FACTOR
            self.map.refresh(r0 // f, c0 // f, -(-r1 // f), -(-c1 // f))

    def distance_to_goal(self, x_m: float, y_m: float) -> float:
        return math.dist((x_m, y_m), self.goal)

    def act(self, obs) -> int:
        x_m, y_m, yaw_rad = (float(v) for v in obs["pose_estimate"])
        self.map.fuse(obs["depth"][..., 0], x_m, y_m, yaw_rad)
        follower = self.follower
        bumped = bool(obs["bump"][0] == 1)
        self.bump_streak = self.bump_streak + 1 if bumped else 0
        correction = self._on_bump(x_m, y_m, yaw_rad) if bumped else None
        stuck = follower.path is not None and follower.target != self.goal and self._at_path_end(x_m, y_m)
        need_plan = follower.path is None or bumped or follower.blocked(self.map, x_m, y_m) or stuck
        # With no path, or as near as the map allows to a goal it cannot reach, look around
        # (FrontierAgent's fallback: a full turn, then random primitives) and replan now and then.
        if need_plan and (follower.path is None or stuck) and not bumped and self.steps_since_plan < REPLAN_EVERY:
            need_plan = False
        if need_plan:
            self._plan_to_goal(x_m, y_m)
            stuck = follower.path is not None and follower.target != self.goal and self._at_path_end(x_m, y_m)
        self.steps_since_plan += 1
        if self.bump_streak >= SHAKE_AFTER_BUMPS:
            self.last_action = Action(int(self.rng.integers(NUM_ACTIONS)))  # the same move keeps failing
        elif correction is not None:
            self.last_action = correction
        elif follower.path is None or stuck:
            self.last_action = self.look_around.next_action()
        else:
            self.last_action = follower.next_action(x_m, y_m, yaw_rad, FORWARD_TOL_RAD)
        return int(self.last_action)

    def _on_bump(self, x_m: float, y_m: float, yaw_rad: float) -> Action | None:
        """React to a refused move; returns a corrective primitive, or None after marking the bump.

        A bump next to a mapped obstacle (within GRAZE_M of the body's centre) is a graze: the
        path is fine but the body clipped its edge, so step sideways, away from the obstacle,
        and mark nothing. FrontierAgent marks every bump as an obstacle 0.2 m ahead, which in a
        passage barely wider than the body closes it for good. A bump with no mapped obstacle
        near, or the MAX_GRAZES-th graze within 0.5 m, is marked as FrontierAgent does.
        """
        s = self.map.occupancy.spec
        k = int(math.ceil(GRAZE_M / s.res_m))
        r, c = (int(v) for v in s.world_to_cell(x_m, y_m))
        block = self.map.occupancy.labels[max(r - k, 0) : r + k + 1, max(c - k, 0) : c + k + 1] == OCCUPIED
        rr, cc = np.nonzero(block)
        xs = s.origin_x_m + (max(c - k, 0) + cc + 0.5) * s.res_m
        ys = s.origin_y_m + (max(r - k, 0) + rr + 0.5) * s.res_m
        d = np.hypot(xs - x_m, ys - y_m)
        near = d <= GRAZE_M
        here = sum(math.dist(g, (x_m, y_m)) < 0.5 for g in self.grazes)
        if not near.any() or here >= MAX_GRAZES - 1:
            self.map.mark_bump(x_m, y_m, yaw_rad, self.last_action)
            return None
        self.grazes.append((x_m, y_m))
        j = int(np.argmin(np.where(near, d, np.inf)))
        side = math.sin(math.atan2(ys[j] - y_m, xs[j] - x_m) - yaw_rad)  # > 0: the obstacle is on the left
        return Action.STRAFE_RIGHT if side > 0 else Action.STRAFE_LEFT

    def _at_path_end(self, x_m: float, y_m: float) -> bool:
        return math.dist((x_m, y_m), tuple(self.follower.path[-1])) <= self.map.spec.res_m

    def _traversable(self, occupied, bumps, window: GridSpec, x_m: float, y_m: float, inflate_m: float) -> np.ndarray:
        traversable = traversable_cells(occupied, bumps, window, x_m, y_m, inflate_m, min(inflate_m, BUMP_INFLATE_M))
        lift_inflation(traversable, occupied, bumps, window, *self.goal)  # goals may lie near a wall
        r, c = (int(v) for v in window.world_to_cell(*self.goal))
        traversable[r, c] = not occupied[r, c]
        return traversable

    def _plan_to_goal(self, x_m: float, y_m: float) -> None:
        """Plan on the bounding box of the seen cells, the agent and the goal (+ WINDOW_MARGIN_M).

        Mapped obstacles are grown by INFLATE_M or, if that closes every way to the goal
        (mapped obstacles come out a little fat, and some passages are barely wider than the
        body), by the body radius; bump marks by at most BUMP_INFLATE_M. If the goal stays
        unreachable, the target is the reachable cell nearest to it under the first inflation.
        """
        self.replans += 1
        self.steps_since_plan = 0
        rows, cols, window = self.map.plan_area(x_m, y_m, self.goal)
        occupied, bumps = self.map.occupied(rows, cols), self.map.bump_marks[rows, cols]
        first = None
        for inflate_m in PLAN_INFLATIONS_M:
            traversable = self._traversable(occupied, bumps, window, x_m, y_m, inflate_m)
            dist_m, banded = self._goal_field(traversable, window, x_m, y_m)
            path = path_from_field(dist_m, window, self.goal)
            if path is None and banded:
                dist_m = distance_field(traversable, window, (x_m, y_m))  # the fallback below needs it all
            first = first or (traversable, dist_m)
            if path is not None:
                target = self.goal
                self.look_around.stop()
                break
        else:
            traversable, dist_m = first
            target = self._nearest_reachable(dist_m, window)
            path = None if target is None else path_from_field(dist_m, window, target)
        if path is None:
            self.follower.drop()
            return
        self.follower.adopt(target, path, window, traversable)

    def _goal_field(self, traversable: np.ndarray, window: GridSpec, x_m: float, y_m: float) -> tuple[np.ndarray, bool]:
        """(field, banded): the fast-marching field from the agent, marched only GOAL_BAND_FACTOR x the
        straight-line distance + GOAL_BAND_M out when that band holds the goal with GOAL_BAND_SAFETY_M
        to spare (values inside a band are the full field's, so the path read back is the same), else
        over the whole window. Planning on a whole-house prior map gets ~3x cheaper."""
        band_m = GOAL_BAND_FACTOR * math.dist((x_m, y_m), self.goal) + GOAL_BAND_M
        dist_m = distance_field(traversable, window, (x_m, y_m), max_dist_m=band_m)
        r, c = (int(v) for v in window.world_to_cell(*self.goal))
        if window.contains(r, c) and dist_m[r, c] <= band_m - GOAL_BAND_SAFETY_M:
            return dist_m, True
        return distance_field(traversable, window, (x_m, y_m)), False

    def _nearest_reachable(self, dist_m: np.ndarray, window: GridSpec):
        """The reachable cell nearest (straight line) to an unreachable goal, or None."""
        rr, cc = np.nonzero(np.isfinite(dist_m))
        if rr.size == 0:
            return None
        xs, ys = window.cell_centers()
        k = int(np.argmin(np.hypot(xs[cc] - self.goal[0], ys[rr] - self.goal[1])))
        return float(xs[cc[k]]), float(ys[rr[k]])
