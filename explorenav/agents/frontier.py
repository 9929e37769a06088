"""The paper's frontier-based baseline (Chen, Gupta & Gupta 2019, §4.1), built from its text alone.

"Every iteration, it samples a point in currently unexplored space, and plans
a path towards it from the current location (unobserved space is assumed to be
free). As the plan is executed, both the map and the plan are updated. Once the
chosen point is reached, this process is repeated."

PaperFrontierAgent uses only depth and pose estimates, the shared map builder
(explorenav.navigation's PlanningMap: an OccupancyMap max-pooled to 0.1 m
planning cells), path follower and the shared planner (fast marching, explorenav.planning.geodesic). Where the text
leaves a choice open, it takes the plainest reading:

- "a point in currently unexplored space": an UNKNOWN planning cell drawn
  uniformly from those within SAMPLE_MARGIN_M of the cells seen so far. The
  map itself spans 80 m, nearly all of it beyond the house's walls; a sample
  from all of it would almost never fall inside the house, and no reader of
  "currently unexplored" would walk 40 m into the void. The margin is one
  depth-sensor reach: what the next view could reveal.
- "unobserved space is assumed to be free": planning treats UNKNOWN cells as
  traversable; OCCUPIED cells, grown by the body radius plus a margin
  (explorenav.navigation's INFLATE_M), are not.
- an unreachable sample (inside an obstacle's inflation, or cut off by mapped
  walls) is dropped and another drawn, up to MAX_SAMPLES a round; with none
  reachable the agent turns in place, then moves at random
  (explorenav.navigation's LookAround), and samples again the next step.
- "both the map and the plan are updated": the map every step; the path is
  replanned to the SAME point every REPLAN_EVERY steps, after a bump, and
  when a newly mapped obstacle lies on it. When the point itself turns out to
  be unreachable on the updated map, a new one is sampled.
- "once the chosen point is reached": the agent's estimated position is
  within REACH_M of it (a move is 0.25 m, so one step short at most). The
  point is not dropped when the camera sees it: the text asks to reach it.

The agent keeps no blacklist, no turn cost and no minimum target distance:
those are the project's additions in `frontier_tuned` (explorenav.agents.frontier_tuned).
Its random draws come from its own generator, seeded at construction.
"""

from __future__ import annotations

import math

import numpy as np

from explorenav.constants import DEPTH_CLIP_M
from explorenav.mapping.occupancy import UNKNOWN
from explorenav.navigation import REPLAN_EVERY, LookAround, PathFollower, PlanningMap, Point, traversable_cells
from explorenav.planning.geodesic import distance_field, path_from_field
from explorenav.sim.actions import Action

SAMPLE_MARGIN_M = DEPTH_CLIP_M  # sample unknown cells up to one sensor reach beyond the seen cells
MAX_SAMPLES = 20  # draws per round before giving up until the next step
REACH_M = 0.3  # a point this near the estimated position is reached


class PaperFrontierAgent:
    """Sample an unexplored point, walk to it on a plan that treats unknown as free, repeat.

    Parts, rebuilt each episode: `map` (PlanningMap), `follower` (PathFollower), `look_around` (LookAround).
    """

    name = "frontier"

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)  # samples and the random moves of looking around
        self.look_around = LookAround(self.rng)

    def reset(self, obs, info) -> None:
        """New map from the first pose estimate on; `info` (which holds the true pose) is not read."""
        self.map = PlanningMap(obs["pose_estimate"], obs["depth"].shape[0])  # in its own start frame
        self.follower = PathFollower()
        self.look_around.stop()
        self.steps_since_plan = REPLAN_EVERY
        self.last_action = Action.FORWARD
        self.samples_drawn = 0  # diagnostics: draws, and points reached, this episode
        self.points_reached = 0

    def act(self, obs) -> int:
        x_m, y_m, yaw_rad, bumped = self.map.observe(obs, self.last_action)
        follower = self.follower
        if follower.target is not None and math.dist((x_m, y_m), follower.target) < REACH_M:
            self.points_reached += 1
            follower.drop()  # reached: the next iteration samples a new point
        if follower.target is None:
            self._sample_and_plan(x_m, y_m)
        elif bumped or self.steps_since_plan >= REPLAN_EVERY or follower.blocked(self.map, x_m, y_m):
            if not self._plan_to(follower.target, x_m, y_m):
                self._sample_and_plan(x_m, y_m)
        self.steps_since_plan += 1
        self.last_action = self.look_around.next_action() if follower.path is None else follower.next_action(x_m, y_m, yaw_rad)
        return int(self.last_action)

    # -- one iteration: sample, plan --------------------------------------------------------------
    def _sample_and_plan(self, x_m: float, y_m: float) -> None:
        self.follower.drop()
        rows, cols, window = self.map.plan_area(x_m, y_m, margin_m=SAMPLE_MARGIN_M)
        unknown_r, unknown_c = np.nonzero(self.map.pooled[rows, cols] == UNKNOWN)
        if unknown_r.size == 0:
            return
        xs, ys = window.cell_centers()
        for _ in range(MAX_SAMPLES):
            k = int(self.rng.integers(unknown_r.size))
            self.samples_drawn += 1
            point = (float(xs[unknown_c[k]]), float(ys[unknown_r[k]]))
            if self._plan_to(point, x_m, y_m):
                self.look_around.stop()
                return

    def _plan_to(self, point: Point, x_m: float, y_m: float) -> bool:
        """Plan a path to `point` on the current map (unknown = free); False if it is unreachable."""
        self.steps_since_plan = 0
        rows, cols, window = self.map.plan_area(x_m, y_m, point)
        traversable = traversable_cells(self.map.occupied(rows, cols), self.map.bump_marks[rows, cols], window, x_m, y_m)
        dist_m = distance_field(traversable, window, (x_m, y_m))
        path = path_from_field(dist_m, window, point)
        if path is None:
            return False
        self.follower.adopt(point, path, window, traversable)
        return True
