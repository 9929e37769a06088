"""Frontier-based exploration (Yamauchi 1997) on the agent's own map, and its true-layout oracle.

FrontierAgent (`frontier_tuned`) is ExploreNav's stronger variant of frontier
exploration, with rules and constants of the project's own (nearest frontier
by geodesic distance plus a turn cost, a blacklist of reached targets,
lookahead). The paper's baseline, as its text describes it, is
explorenav.agents.frontier_paper (`frontier`). Every step FrontierAgent:
1. fuses the depth frame into its OWN OccupancyMap at obs["pose_estimate"]
   (never the true pose), in its own frame: the first estimate is the origin,
   facing +x (MapNavigator.reset), on an 80 m x 80 m, 0.05 m grid centred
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

OracleAgent runs the same loop on its own coverage map but plans on the true
house layout: an upper reference for map-based exploration.

Steps 1 and 3 (mapping, bump marks, plan windows, path following, the
fallback) live in MapNavigator, the public base that FrontierAgent shares
with the SPL task's GoalNavigator (explorenav.tasks.spl).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from explorenav.camera import CameraModel
from explorenav.constants import (
    AGENT_RADIUS_M,
    CAMERA_FOV_DEG,
    CAMERA_HEIGHT_M,
    DEPTH_CLIP_M,
    MAP_RES_M,
    STEP_M,
    TURN_RAD,
)
from explorenav.houses.geometry import DoorMode
from explorenav.houses.raster import house_raster
from explorenav.houses.schema import House
from explorenav.mapping.grid import GridSpec
from explorenav.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from explorenav.planning.geodesic import distance_field, inflate, max_pool, path_from_field
from explorenav.sim.actions import MOTION, NUM_ACTIONS, Action

MAP_SIZE_M = 80.0  # twice the largest house side (38 m), so any start fits, plus drift room
PLAN_FACTOR = 2  # plan on 0.1 m cells: 4x fewer than the map's, ample for a 0.3 m body
# Depth is z-depth, so a frame reaches 3 m / cos(30 deg) = 3.46 m at the image edges; +2 cells for closing.
SENSOR_REACH_M = DEPTH_CLIP_M / math.cos(math.radians(CAMERA_FOV_DEG / 2)) + 2 * MAP_RES_M
INFLATE_M = AGENT_RADIUS_M + 0.05  # body radius plus a margin for heading error and drift
WINDOW_MARGIN_M = 1.0  # room around the seen cells for paths through unknown space
MIN_FRONTIER_CELLS = 5  # 0.5 m of frontier at 0.1 m cells
REPLAN_EVERY = 8  # steps
NEAR_BAND_M = 5.0  # the first fast-marching pass of a plan stops this far out
LOOKAHEAD_M = 0.5
HEADING_TOL_RAD = TURN_RAD
# The lowest camera ray, 30 deg down from 1 m up, meets the floor 1.73 m ahead.
BLIND_M = CAMERA_HEIGHT_M / math.tan(math.radians(CAMERA_FOV_DEG / 2))
MIN_TARGET_M = BLIND_M + 0.1  # straight-line distance: nearer frontiers cannot be looked at
REACH_M = 1.3  # a target this near is reached: below BLIND_M, walking on would reveal nothing more
BLACKLIST_M = 0.5  # frontier cells this near a reached target are never targeted again
TURN_COST_M_PER_RAD = STEP_M / TURN_RAD  # a 9 deg turn costs one step, as a 0.25 m move does
PATH_CHECK_M = 2.0  # how far ahead a newly mapped obstacle on the path triggers a replan
BUMP_MARK_M = AGENT_RADIUS_M + 0.05  # the nearest place the obstacle that stopped us can be
FULL_TURN_STEPS = round(2 * math.pi / TURN_RAD)

Point = tuple[float, float]


def _disk(radius_m: float, res_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) offsets of the cells whose centre lies within radius_m of a cell's centre."""
    k = int(radius_m / res_m)
    dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
    inside = np.hypot(dr, dc) * res_m <= radius_m
    return dr[inside], dc[inside]


def _block_max(fine: np.ndarray, f: int) -> np.ndarray:
    """(h * f, w * f) -> (h, w) maxima of f x f blocks; strided maxima, ~40x faster than reshape().max(axis=(1, 3))."""
    out = fine[::f, ::f].copy()
    for i in range(f):
        for j in range(f):
            if i or j:
                np.maximum(out, fine[i::f, j::f], out=out)
    return out


class MapNavigator:
    """Mapping, planning layer and path following on the agent's own map: what FrontierAgent and
    the SPL task's GoalNavigator (explorenav.tasks.spl) share. Subclasses choose targets and `act`.

    The seam, all public: `fuse` a depth frame, `mark_bump`, `plan_area` (the window to plan on),
    `planning_occupied` / `lift_inflation` (obstacles of a window), `adopt_plan`, `path_blocked`,
    `follow`, `fallback`; the state they keep: `map`, `plan_spec`, `pooled`, `bump_marks`,
    `seen_box`, `path`, `path_index`, `target`, `plan_window`, `plan_traversable`,
    `steps_since_plan`, `idle_steps`, `last_action`, `rng`.
    """

    name = "map-navigator"
    world_aligned = False  # map in the agent's own start frame (see reset)

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self._body_offsets = _disk(AGENT_RADIUS_M, MAP_RES_M)

    # -- episode ---------------------------------------------------------------------------------
    def reset(self, obs, info) -> None:
        """New map from the first pose estimate on; `info` (which holds the true pose) is not read.

        The map's frame is the agent's own: its first pose estimate is the origin, facing +x (the
        paper's x̂0 = 0), so nothing about the house's frame, such as which way its walls run, reaches
        the map. Navigators given world-frame facts (`world_aligned`: the oracle's true layout, the SPL
        task's goal and prior map) keep the world frame instead, on the house plan's 0.05 m lattice.
        """
        x_m, y_m, yaw_rad = (float(v) for v in obs["pose_estimate"])
        n = int(round(MAP_SIZE_M / MAP_RES_M))
        if self.world_aligned:
            self.frame = (0.0, 0.0, 0.0)
            x0 = math.floor((x_m - MAP_SIZE_M / 2) / MAP_RES_M) * MAP_RES_M
            y0 = math.floor((y_m - MAP_SIZE_M / 2) / MAP_RES_M) * MAP_RES_M
        else:
            self.frame = (x_m, y_m, yaw_rad)
            x0 = y0 = -MAP_SIZE_M / 2
        self.map = OccupancyMap(GridSpec(x0, y0, MAP_RES_M, n, n), CameraModel(obs["depth"].shape[0]))
        s = self.map.spec
        f = PLAN_FACTOR
        self.plan_spec = GridSpec(s.origin_x_m, s.origin_y_m, s.res_m * f, s.rows // f, s.cols // f)
        self.pooled = np.zeros(self.plan_spec.shape, dtype=np.uint8)  # labels, max-pooled to plan cells
        self.bump_marks = np.zeros(self.plan_spec.shape, dtype=bool)
        # Bounding box of the known cells, in plan cells (r0, c0, r1, c1), end-exclusive.
        self.seen_box: tuple[int, int, int, int] | None = None
        self.path: np.ndarray | None = None  # (N, 2) world waypoints, metres
        self.path_index = 0  # waypoint nearest to the agent; never moves back
        self.plan_window: GridSpec | None = None  # the last plan's window and its (h, w) traversable cells
        self.plan_traversable: np.ndarray | None = None
        self.target: Point | None = None
        self.steps_since_plan = REPLAN_EVERY  # plan on the first step
        self.idle_steps = 0
        self.last_action = Action.FORWARD

    def act(self, obs) -> int:
        raise NotImplementedError

    def observe(self, obs) -> tuple[float, float, float, bool]:
        """Fuse the frame at the pose estimate (in the map frame) and mark a bump; returns (x_m, y_m, yaw_rad, bumped)."""
        x_m, y_m, yaw_rad = self.own_pose(obs["pose_estimate"])
        self.fuse(obs["depth"][..., 0], x_m, y_m, yaw_rad)
        bumped = bool(obs["bump"][0] == 1)
        if bumped:
            self.mark_bump(x_m, y_m, yaw_rad)
        return x_m, y_m, yaw_rad, bumped

    def own_pose(self, pose) -> tuple[float, float, float]:
        """A pose estimate (x_m, y_m, yaw_rad in the env's frame) in this navigator's map frame."""
        x0, y0, yaw0 = self.frame
        dx, dy = float(pose[0]) - x0, float(pose[1]) - y0
        c, s = math.cos(yaw0), math.sin(yaw0)
        return c * dx + s * dy, -s * dx + c * dy, math.remainder(float(pose[2]) - yaw0, 2 * math.pi)

    # -- mapping ---------------------------------------------------------------------------------
    def fuse(self, depth_m: np.ndarray, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Fuse a (H, W) depth frame; refresh the pooled copy over the frame's reach."""
        self.map.update(depth_m, x_m, y_m, yaw_rad)
        s = self.plan_spec
        r0, c0 = s.world_to_cell(x_m - SENSOR_REACH_M, y_m - SENSOR_REACH_M)
        r1, c1 = s.world_to_cell(x_m + SENSOR_REACH_M, y_m + SENSOR_REACH_M)
        self.refresh_plan_layer(int(r0), int(c0), int(r1) + 1, int(c1) + 1)

    def refresh_plan_layer(self, r0: int, c0: int, r1: int, c1: int) -> None:
        """Re-pool map labels into plan cells [r0, r1) x [c0, c1) (clipped) and grow the seen box."""
        s, f = self.plan_spec, PLAN_FACTOR
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, s.rows), min(c1, s.cols)
        if r1 <= r0 or c1 <= c0:
            return
        # Labels are ordered UNKNOWN < FREE < OCCUPIED: a block's max is "occupied if any, else free if any",
        # which keeps every obstacle and fills the one-cell holes of far-away floor.
        block = self.pooled[r0:r1, c0:c1]
        block[...] = _block_max(self.map.labels[r0 * f : r1 * f, c0 * f : c1 * f], f)
        seen_rows, seen_cols = np.flatnonzero(block.any(axis=1)), np.flatnonzero(block.any(axis=0))
        if seen_rows.size == 0:
            return
        box = (r0 + int(seen_rows[0]), c0 + int(seen_cols[0]), r0 + int(seen_rows[-1]) + 1, c0 + int(seen_cols[-1]) + 1)
        b = self.seen_box or box
        self.seen_box = (min(b[0], box[0]), min(b[1], box[1]), max(b[2], box[2]), max(b[3], box[3]))

    def mark_bump(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Block, in the planning layer only, the cell just ahead in the direction the last move was refused."""
        forward_m, left_m, _ = MOTION[self.last_action]
        heading = yaw_rad + math.atan2(left_m, forward_m)
        bx, by = x_m + BUMP_MARK_M * math.cos(heading), y_m + BUMP_MARK_M * math.sin(heading)
        r, c = self.plan_spec.world_to_cell(bx, by)
        if self.plan_spec.contains(r, c):
            self.bump_marks[r, c] = True

    def planning_occupied(self, rows: slice, cols: slice) -> np.ndarray:
        """(h, w) bool obstacles of a plan window, before inflation: the mapped ones."""
        return self.pooled[rows, cols] == OCCUPIED

    # -- planning --------------------------------------------------------------------------------
    def plan_area(self, x_m: float, y_m: float, *points: Point, margin_m: float = WINDOW_MARGIN_M) -> tuple[slice, slice, GridSpec]:
        """(rows, cols, window): the plan cells of the seen box, the agent and `points`, plus `margin_m`.

        The agent itself may stand on cells it has not seen (the camera's blind zone).
        """
        s, m = self.plan_spec, int(math.ceil(margin_m / self.plan_spec.res_m))
        r, c = (int(v) for v in s.world_to_cell(x_m, y_m))
        r0, c0, r1, c1 = self.seen_box or (r, c, r + 1, c + 1)
        for pr, pc in [(r, c)] + [tuple(int(v) for v in s.world_to_cell(*p)) for p in points]:
            r0, c0, r1, c1 = min(r0, pr), min(c0, pc), max(r1, pr + 1), max(c1, pc + 1)
        r0, c0, r1, c1 = max(r0 - m, 0), max(c0 - m, 0), min(r1 + m, s.rows), min(c1 + m, s.cols)
        window = GridSpec(s.origin_x_m + c0 * s.res_m, s.origin_y_m + r0 * s.res_m, s.res_m, r1 - r0, c1 - c0)
        return slice(r0, r1), slice(c0, c1), window

    def lift_inflation(
        self, traversable: np.ndarray, occupied: np.ndarray, bumps: np.ndarray, window: GridSpec, x_m: float, y_m: float
    ) -> None:
        """Make the inflation of mapped obstacles within INFLATE_M of the agent traversable, in place.

        A plan may then start right next to a wall (the body only needs its own
        radius). Bump marks keep their inflation: they stand for an obstacle the
        map missed, and the agent must turn away from it.
        """
        r, c = (int(v) for v in window.world_to_cell(x_m, y_m))
        k = int(math.ceil(2 * INFLATE_M / window.res_m))
        rows = slice(max(r - k, 0), min(r + k + 1, window.rows))
        cols = slice(max(c - k, 0), min(c + k + 1, window.cols))
        local = GridSpec(0.0, 0.0, window.res_m, rows.stop - rows.start, cols.stop - cols.start)
        dr, dc = np.ogrid[rows.start - r : rows.stop - r, cols.start - c : cols.stop - c]
        near_agent = np.hypot(dr, dc) * window.res_m <= INFLATE_M
        traversable[rows, cols] |= near_agent & ~occupied[rows, cols] & ~inflate(bumps[rows, cols], local, INFLATE_M)
        traversable[r, c] = True

    def adopt_plan(self, target: Point, path, window: GridSpec, traversable: np.ndarray) -> None:
        """Follow `path` (world waypoints from the agent's cell to `target`), planned on `window`."""
        self.target, self.path, self.path_index = target, np.asarray(path), 0
        self.plan_window, self.plan_traversable = window, traversable

    def path_blocked(self, x_m: float, y_m: float) -> bool:
        """Whether a mapped obstacle now lies within the body radius of the next PATH_CHECK_M of path."""
        ahead = self.path[self.path_index : self.path_index + int(PATH_CHECK_M / self.plan_spec.res_m)]
        # Skip the stretch inside the lifted inflation around the agent, which may hug a wall.
        ahead = ahead[np.hypot(ahead[:, 0] - x_m, ahead[:, 1] - y_m) > INFLATE_M]
        if ahead.size == 0:
            return False
        s = self.map.spec
        r, c = s.world_to_cell(ahead[:, 0], ahead[:, 1])
        dr, dc = self._body_offsets
        rr = np.clip(r[:, None] + dr[None, :], 0, s.rows - 1)
        cc = np.clip(c[:, None] + dc[None, :], 0, s.cols - 1)
        return bool((self.map.labels[rr, cc] == OCCUPIED).any())

    # -- acting ----------------------------------------------------------------------------------
    def follow(self, x_m: float, y_m: float, yaw_rad: float, tol_rad: float = HEADING_TOL_RAD) -> Action:
        """Turn 9 deg toward the aim point while the heading error exceeds `tol_rad`, else step forward."""
        d_m = np.hypot(self.path[:, 0] - x_m, self.path[:, 1] - y_m)
        self.path_index += int(np.argmin(d_m[self.path_index :]))
        # Aim at the farthest waypoint up to LOOKAHEAD_M along the path that a straight
        # line reaches through traversable cells: cutting a bend would hit its corner.
        ahead = min(self.path_index + int(round(LOOKAHEAD_M / self.plan_spec.res_m)), len(self.path) - 1)
        while ahead > self.path_index + 1 and not self._line_clear(x_m, y_m, *self.path[ahead]):
            ahead -= 1
        wx, wy = self.path[ahead]
        error_rad = math.remainder(math.atan2(wy - y_m, wx - x_m) - yaw_rad, 2 * math.pi)
        if abs(error_rad) > tol_rad:
            return Action.TURN_LEFT if error_rad > 0 else Action.TURN_RIGHT
        return Action.FORWARD

    def _line_clear(self, x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> bool:
        """Whether the segment stays on the last plan's traversable cells, beyond INFLATE_M from its start."""
        w = self.plan_window
        length_m = math.hypot(x1_m - x0_m, y1_m - y0_m)
        t = np.linspace(0.0, 1.0, int(2 * length_m / w.res_m) + 2)
        t = t[t * length_m > INFLATE_M]  # the agent itself may stand in the lifted inflation
        r, c = w.world_to_cell(x0_m + t * (x1_m - x0_m), y0_m + t * (y1_m - y0_m))
        return bool(w.contains(r, c).all() and self.plan_traversable[r, c].all())

    def fallback(self) -> Action:
        """With no path: one full turn in place, then uniformly random primitives."""
        self.idle_steps += 1
        if self.idle_steps <= FULL_TURN_STEPS:
            return Action.TURN_LEFT
        return Action(int(self.rng.integers(NUM_ACTIONS)))


class FrontierAgent(MapNavigator):
    """ExploreNav's tuned frontier exploration on the agent's own occupancy map (see the module docstring)."""

    name = "frontier_tuned"

    def __init__(self, seed: int = 0):
        super().__init__(seed)
        self._blacklist_offsets = _disk(BLACKLIST_M, MAP_RES_M * PLAN_FACTOR)

    def reset(self, obs, info) -> None:
        super().reset(obs, info)
        self.blacklist = np.zeros(self.plan_spec.shape, dtype=bool)

    def act(self, obs) -> int:
        x_m, y_m, yaw_rad, bumped = self.observe(obs)
        need_plan = bumped or self.steps_since_plan >= REPLAN_EVERY
        if self.target is not None:
            if not self._is_frontier(*self.target):
                need_plan = True
            elif math.dist((x_m, y_m), self.target) < REACH_M:
                self._blacklist(*self.target)
                need_plan = True
            elif self.path_blocked(x_m, y_m):
                need_plan = True
        if need_plan:
            self._replan(x_m, y_m, yaw_rad)
        self.steps_since_plan += 1
        self.last_action = self.fallback() if self.path is None else self.follow(x_m, y_m, yaw_rad)
        return int(self.last_action)

    def _blacklist(self, x_m: float, y_m: float) -> None:
        """Never target the frontier cells within BLACKLIST_M of the point again."""
        r, c = self.plan_spec.world_to_cell(x_m, y_m)
        dr, dc = self._blacklist_offsets
        rr, cc = r + dr, c + dc
        ok = self.plan_spec.contains(rr, cc)
        self.blacklist[rr[ok], cc[ok]] = True

    # -- planning --------------------------------------------------------------------------------
    def _replan(self, x_m: float, y_m: float, yaw_rad: float) -> None:
        self.steps_since_plan = 0
        rows, cols, window = self.plan_area(x_m, y_m)
        occupied = self.planning_occupied(rows, cols)
        bumps = self.bump_marks[rows, cols]
        traversable = ~inflate(occupied | bumps, window, INFLATE_M)
        self.lift_inflation(traversable, occupied, bumps, window, x_m, y_m)
        frontier = self._frontier_cells(rows, cols)
        # March only out to NEAR_BAND_M first (~4x cheaper); the whole window only if the band cannot decide.
        for band_m in (NEAR_BAND_M, math.inf):
            dist_m = distance_field(traversable, window, (x_m, y_m), max_dist_m=band_m)
            target = self._choose_target(frontier, dist_m, window, x_m, y_m, yaw_rad, band_m)
            if target is not None:
                break
        path = None if target is None else path_from_field(dist_m, window, target)
        if path is None:
            self.path = self.target = None
            return
        self.adopt_plan(target, path, window, traversable)
        self.idle_steps = 0

    def _frontier_cells(self, rows: slice, cols: slice) -> np.ndarray:
        """(h, w) bool of a plan window: FREE cells 4-adjacent to UNKNOWN ones, in 8-connected
        clusters of at least MIN_FRONTIER_CELLS, not blacklisted."""
        pooled = self.pooled[rows, cols]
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
        if self.target is not None:
            r, c = (int(v) for v in window.world_to_cell(*self.target))
            if window.contains(r, c) and frontier[r, c]:
                if np.isfinite(dist_m[r, c]):
                    return self.target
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
        r, c = (int(v) for v in self.plan_spec.world_to_cell(x_m, y_m))
        if not (1 <= r < self.plan_spec.rows - 1 and 1 <= c < self.plan_spec.cols - 1):
            return False
        p = self.pooled
        return bool(p[r, c] == FREE and UNKNOWN in (p[r - 1, c], p[r + 1, c], p[r, c - 1], p[r, c + 1]))



class OracleAgent(FrontierAgent):
    """FrontierAgent planning on the true house layout (inflated) instead of its map: an upper reference.

    Targets still come from its own coverage map, built from pose estimates as
    FrontierAgent's is. The true layout is in world coordinates, so the two
    agree only while the estimate is exact (noise_eta = 0), the setting it is
    meant for. `door_mode` must match the env's.
    """

    name = "oracle"
    world_aligned = True  # it plans on the true layout, in the house's frame

    def __init__(self, house: House, seed: int = 0, door_mode: DoorMode = "open"):
        super().__init__(seed)
        self.house = house
        self.door_mode = door_mode

    def reset(self, obs, info) -> None:
        super().reset(obs, info)
        raster = house_raster(self.house, self.door_mode, self.map.spec)
        self.true_occupied, _ = max_pool(raster.occupied, self.map.spec, PLAN_FACTOR)

    def planning_occupied(self, rows: slice, cols: slice) -> np.ndarray:
        return self.true_occupied[rows, cols]
