"""Walking a planned path with the four primitives, and what a navigator does without one.

Paths are (N, 2) map-frame waypoints in metres, from the agent's cell to its target.
"""

from __future__ import annotations

import math

import numpy as np

from explorenav.constants import TURN_RAD
from explorenav.mapping.grid import GridSpec
from explorenav.navigation.planning_map import Point, PlanningMap
from explorenav.navigation.traversable import INFLATE_M
from explorenav.sim.actions import NUM_ACTIONS, Action

REPLAN_EVERY = 8  # steps: every navigator replans at least this often, as its map grows
LOOKAHEAD_M = 0.5
HEADING_TOL_RAD = TURN_RAD
PATH_CHECK_M = 2.0  # how far ahead a newly mapped obstacle on the path calls for a replan
FULL_TURN_STEPS = round(2 * math.pi / TURN_RAD)


class PathFollower:
    """The current plan (`target`, `path`, the window and traversable cells it was made on) and how to walk it.

    `path_index` is the waypoint nearest to the agent; it never moves back.
    """

    def __init__(self):
        self.target: Point | None = None
        self.path: np.ndarray | None = None
        self.path_index = 0
        self.window: GridSpec | None = None
        self.traversable: np.ndarray | None = None

    def adopt(self, target: Point, path, window: GridSpec, traversable: np.ndarray) -> None:
        """Follow `path` to `target`, planned on `window` over its (h, w) `traversable` cells."""
        self.target, self.path, self.path_index = target, np.asarray(path), 0
        self.window, self.traversable = window, traversable

    def drop(self) -> None:
        """No plan: no target, no path."""
        self.path = self.target = None

    def blocked(self, plan_map: PlanningMap, x_m: float, y_m: float) -> bool:
        """Whether a mapped obstacle now lies within the body radius of the next PATH_CHECK_M of path."""
        ahead = self.path[self.path_index : self.path_index + int(PATH_CHECK_M / plan_map.spec.res_m)]
        # Skip the stretch inside the lifted inflation around the agent, which may hug a wall.
        ahead = ahead[np.hypot(ahead[:, 0] - x_m, ahead[:, 1] - y_m) > INFLATE_M]
        if ahead.size == 0:
            return False
        return plan_map.body_hits_obstacle(ahead)

    def next_action(self, x_m: float, y_m: float, yaw_rad: float, tol_rad: float = HEADING_TOL_RAD) -> Action:
        """Turn 9 deg toward the aim point while the heading error exceeds `tol_rad`, else step forward."""
        d_m = np.hypot(self.path[:, 0] - x_m, self.path[:, 1] - y_m)
        self.path_index += int(np.argmin(d_m[self.path_index :]))
        # Aim at the farthest waypoint up to LOOKAHEAD_M along the path that a straight
        # line reaches through traversable cells: cutting a bend would hit its corner.
        ahead = min(self.path_index + int(round(LOOKAHEAD_M / self.window.res_m)), len(self.path) - 1)
        while ahead > self.path_index + 1 and not self._line_clear(x_m, y_m, *self.path[ahead]):
            ahead -= 1
        wx, wy = self.path[ahead]
        error_rad = math.remainder(math.atan2(wy - y_m, wx - x_m) - yaw_rad, 2 * math.pi)
        if abs(error_rad) > tol_rad:
            return Action.TURN_LEFT if error_rad > 0 else Action.TURN_RIGHT
        return Action.FORWARD

    def _line_clear(self, x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> bool:
        """Whether the segment stays on the plan's traversable cells, beyond INFLATE_M from its start."""
        w = self.window
        length_m = math.hypot(x1_m - x0_m, y1_m - y0_m)
        t = np.linspace(0.0, 1.0, int(2 * length_m / w.res_m) + 2)
        t = t[t * length_m > INFLATE_M]  # the agent itself may stand in the lifted inflation
        r, c = w.world_to_cell(x0_m + t * (x1_m - x0_m), y0_m + t * (y1_m - y0_m))
        return bool(w.contains(r, c).all() and self.traversable[r, c].all())


class LookAround:
    """With no path: one full turn in place, then uniformly random primitives from `rng`."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.idle_steps = 0

    def next_action(self) -> Action:
        self.idle_steps += 1
        if self.idle_steps <= FULL_TURN_STEPS:
            return Action.TURN_LEFT
        return Action(int(self.rng.integers(NUM_ACTIONS)))

    def stop(self) -> None:
        """A path was found: the next idle spell starts with a full turn again."""
        self.idle_steps = 0
