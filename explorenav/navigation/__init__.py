"""The parts every map-based navigator composes: its own map, the cells it may walk, a path follower.

- `PlanningMap` (planning_map.py): the agent's own occupancy map from depth at
  its pose estimates, in its own frame, with a 0.1 m planning layer, bump marks
  and the window a plan works on;
- `traversable_cells` / `lift_inflation` (traversable.py): which cells of a plan
  window the body may cross;
- `PathFollower` and `LookAround` (follower.py): walk a planned path, and what
  to do with none;
- `GoalNavigator` (goal.py): these parts driven to a known goal position, the
  navigator of the SPL task (explorenav.tasks.downstream.navigate).

PaperFrontierAgent, FrontierAgent, OracleAgent (explorenav.agents: frontier, frontier_tuned, oracle), the
pose-graph frontier (explorenav.slam.agent) and GoalNavigator each choose their
own targets and build on these.
"""

from explorenav.navigation.follower import FULL_TURN_STEPS, HEADING_TOL_RAD, REPLAN_EVERY, LookAround, PathFollower
from explorenav.navigation.planning_map import MAP_SIZE_M, PLAN_FACTOR, WINDOW_MARGIN_M, Point, PlanningMap
from explorenav.navigation.traversable import INFLATE_M, lift_inflation, traversable_cells
from explorenav.navigation.goal import GoalNavigator  # noqa: E402  (built from the parts above)

__all__ = [
    "FULL_TURN_STEPS",
    "GoalNavigator",
    "HEADING_TOL_RAD",
    "INFLATE_M",
    "MAP_SIZE_M",
    "PLAN_FACTOR",
    "REPLAN_EVERY",
    "WINDOW_MARGIN_M",
    "LookAround",
    "PathFollower",
    "PlanningMap",
    "Point",
    "lift_inflation",
    "traversable_cells",
]
