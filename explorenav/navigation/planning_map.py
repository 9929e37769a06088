"""A navigator's own map: occupancy from depth at its pose estimates, and the coarser layer it plans on.

Cells are (row, col) with rows along +y and cols along +x (explorenav.mapping.grid);
positions are metres and headings radians in the map's frame (see PlanningMap).
"""

from __future__ import annotations

import math

import numpy as np

from explorenav.camera import CameraModel
from explorenav.constants import AGENT_RADIUS_M, CAMERA_FOV_DEG, DEPTH_CLIP_M, MAP_RES_M
from explorenav.mapping.grid import GridSpec
from explorenav.mapping.occupancy import OCCUPIED, UNKNOWN, OccupancyMap
from explorenav.sim.actions import MOTION, Action

MAP_SIZE_M = 80.0  # twice the largest house side (38 m), so any start fits, plus drift room
PLAN_FACTOR = 2  # plan on 0.1 m cells: 4x fewer than the map's, ample for a 0.3 m body
# Depth is z-depth, so a frame reaches 3 m / cos(30 deg) = 3.46 m at the image edges; +2 cells for closing.
SENSOR_REACH_M = DEPTH_CLIP_M / math.cos(math.radians(CAMERA_FOV_DEG / 2)) + 2 * MAP_RES_M
WINDOW_MARGIN_M = 1.0  # room around the seen cells for paths through unknown space
BUMP_MARK_M = AGENT_RADIUS_M + 0.05  # the nearest place the obstacle that stopped us can be

Point = tuple[float, float]


def disk_offsets(radius_m: float, res_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) offsets of the cells whose centre lies within radius_m of a cell's centre."""
    k = int(radius_m / res_m)
    dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
    inside = np.hypot(dr, dc) * res_m <= radius_m
    return dr[inside], dc[inside]


def block_max(fine: np.ndarray, f: int) -> np.ndarray:
    """(h * f, w * f) -> (h, w) maxima of f x f blocks; strided maxima, ~40x faster than reshape().max(axis=(1, 3))."""
    out = fine[::f, ::f].copy()
    for i in range(f):
        for j in range(f):
            if i or j:
                np.maximum(out, fine[i::f, j::f], out=out)
    return out


class PlanningMap:
    """The agent's OccupancyMap (0.05 m cells) and its planning layer (0.1 m cells), for one episode.

    Frame: the agent's own. Its first pose estimate is the origin, facing +x
    (the paper's x̂0 = 0), on an 80 m x 80 m grid centred there, so nothing
    about the house's frame, such as which way its walls run, reaches the map.
    A navigator given world-frame facts (`world_aligned`: the oracle's true
    layout, the SPL task's goal and prior map) keeps the world frame instead,
    on the house plan's 0.05 m lattice.

    State: `occupancy` (the fused map), `spec` (the planning grid), `pooled`
    ((rows, cols) uint8 labels, each the max of its 2 x 2 map cells),
    `bump_marks` ((rows, cols) bool: cells a refused move found blocked),
    `seen_box` (bounding box of the known planning cells, (r0, c0, r1, c1),
    end-exclusive, or None) and `layout_occupied` (obstacles to plan on in
    place of the mapped ones, or None: the oracle's true layout).
    """

    def __init__(self, pose_estimate, image_size: int, world_aligned: bool = False):
        """`pose_estimate`: the first (x_m, y_m, yaw_rad) in the env's frame; `image_size`: the depth frame's side in pixels."""
        x_m, y_m, yaw_rad = (float(v) for v in pose_estimate)
        n = int(round(MAP_SIZE_M / MAP_RES_M))
        if world_aligned:
            self.frame = (0.0, 0.0, 0.0)
            x0 = math.floor((x_m - MAP_SIZE_M / 2) / MAP_RES_M) * MAP_RES_M
            y0 = math.floor((y_m - MAP_SIZE_M / 2) / MAP_RES_M) * MAP_RES_M
        else:
            self.frame = (x_m, y_m, yaw_rad)
            x0 = y0 = -MAP_SIZE_M / 2
        self.occupancy = OccupancyMap(GridSpec(x0, y0, MAP_RES_M, n, n), CameraModel(image_size))
        s, f = self.occupancy.spec, PLAN_FACTOR
        self.spec = GridSpec(s.origin_x_m, s.origin_y_m, s.res_m * f, s.rows // f, s.cols // f)
        self.pooled = np.zeros(self.spec.shape, dtype=np.uint8)
        self.bump_marks = np.zeros(self.spec.shape, dtype=bool)
        self.seen_box: tuple[int, int, int, int] | None = None
        self.layout_occupied: np.ndarray | None = None
        self._body_offsets = disk_offsets(AGENT_RADIUS_M, MAP_RES_M)

    def own_pose(self, pose) -> tuple[float, float, float]:
        """A pose estimate (x_m, y_m, yaw_rad in the env's frame) in this map's frame."""
        x0, y0, yaw0 = self.frame
        dx, dy = float(pose[0]) - x0, float(pose[1]) - y0
        c, s = math.cos(yaw0), math.sin(yaw0)
        return c * dx + s * dy, -s * dx + c * dy, math.remainder(float(pose[2]) - yaw0, 2 * math.pi)

    def observe(self, obs, last_action: Action) -> tuple[float, float, float, bool]:
        """Fuse obs["depth"] at obs["pose_estimate"] and mark a bump of `last_action`; returns (x_m, y_m, yaw_rad, bumped) in the map frame."""
        x_m, y_m, yaw_rad = self.own_pose(obs["pose_estimate"])
        self.fuse(obs["depth"][..., 0], x_m, y_m, yaw_rad)
        bumped = bool(obs["bump"][0] == 1)
        if bumped:
            self.mark_bump(x_m, y_m, yaw_rad, last_action)
        return x_m, y_m, yaw_rad, bumped

    # -- mapping ---------------------------------------------------------------------------------
    def fuse(self, depth_m: np.ndarray, x_m: float, y_m: float, yaw_rad: float) -> None:
        """Fuse a (H, W) depth frame (metres) taken at the map-frame pose; refresh the planning layer over its reach."""
        self.occupancy.update(depth_m, x_m, y_m, yaw_rad)
        s = self.spec
        r0, c0 = s.world_to_cell(x_m - SENSOR_REACH_M, y_m - SENSOR_REACH_M)
        r1, c1 = s.world_to_cell(x_m + SENSOR_REACH_M, y_m + SENSOR_REACH_M)
        self.refresh(int(r0), int(c0), int(r1) + 1, int(c1) + 1)

    def refresh(self, r0: int, c0: int, r1: int, c1: int) -> None:
        """Re-pool map labels into planning cells [r0, r1) x [c0, c1) (clipped) and grow the seen box."""
        s, f = self.spec, PLAN_FACTOR
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, s.rows), min(c1, s.cols)
        if r1 <= r0 or c1 <= c0:
            return
        # Labels are ordered UNKNOWN < FREE < OCCUPIED: a block's max is "occupied if any, else free if any",
        # which keeps every obstacle and fills the one-cell holes of far-away floor.
        block = self.pooled[r0:r1, c0:c1]
        block[...] = block_max(self.occupancy.labels[r0 * f : r1 * f, c0 * f : c1 * f], f)
        seen_rows, seen_cols = np.flatnonzero(block.any(axis=1)), np.flatnonzero(block.any(axis=0))
        if seen_rows.size == 0:
            return
        box = (r0 + int(seen_rows[0]), c0 + int(seen_cols[0]), r0 + int(seen_rows[-1]) + 1, c0 + int(seen_cols[-1]) + 1)
        b = self.seen_box or box
        self.seen_box = (min(b[0], box[0]), min(b[1], box[1]), max(b[2], box[2]), max(b[3], box[3]))

    def clear(self) -> None:
        """Forget every fused frame (bump marks stay): for a rebuild from corrected poses."""
        self.occupancy.reset()
        self.pooled.fill(UNKNOWN)
        self.seen_box = None

    def mark_bump(self, x_m: float, y_m: float, yaw_rad: float, refused: Action) -> None:
        """Block, in the planning layer only, the cell just ahead in the direction the `refused` move would have gone."""
        forward_m, left_m, _ = MOTION[refused]
        heading = yaw_rad + math.atan2(left_m, forward_m)
        bx, by = x_m + BUMP_MARK_M * math.cos(heading), y_m + BUMP_MARK_M * math.sin(heading)
        r, c = self.spec.world_to_cell(bx, by)
        if self.spec.contains(r, c):
            self.bump_marks[r, c] = True

    # -- what a plan works on --------------------------------------------------------------------
    def plan_area(self, x_m: float, y_m: float, *points: Point, margin_m: float = WINDOW_MARGIN_M) -> tuple[slice, slice, GridSpec]:
        """(rows, cols, window): the planning cells of the seen box, the agent and `points`, plus `margin_m`.

        The agent itself may stand on cells it has not seen (the camera's blind zone).
        """
        s, m = self.spec, int(math.ceil(margin_m / self.spec.res_m))
        r, c = (int(v) for v in s.world_to_cell(x_m, y_m))
        r0, c0, r1, c1 = self.seen_box or (r, c, r + 1, c + 1)
        for pr, pc in [(r, c)] + [tuple(int(v) for v in s.world_to_cell(*p)) for p in points]:
            r0, c0, r1, c1 = min(r0, pr), min(c0, pc), max(r1, pr + 1), max(c1, pc + 1)
        r0, c0, r1, c1 = max(r0 - m, 0), max(c0 - m, 0), min(r1 + m, s.rows), min(c1 + m, s.cols)
        window = GridSpec(s.origin_x_m + c0 * s.res_m, s.origin_y_m + r0 * s.res_m, s.res_m, r1 - r0, c1 - c0)
        return slice(r0, r1), slice(c0, c1), window

    def occupied(self, rows: slice, cols: slice) -> np.ndarray:
        """(h, w) bool obstacles of a plan window, before inflation: the mapped ones, or `layout_occupied` when set."""
        if self.layout_occupied is not None:
            return self.layout_occupied[rows, cols]
        return self.pooled[rows, cols] == OCCUPIED

    def body_hits_obstacle(self, points_xy: np.ndarray) -> bool:
        """Whether a mapped obstacle lies within the body radius of any of the (N, 2) map-frame points (0.05 m cells)."""
        s = self.occupancy.spec
        r, c = s.world_to_cell(points_xy[:, 0], points_xy[:, 1])
        dr, dc = self._body_offsets
        rr = np.clip(r[:, None] + dr[None, :], 0, s.rows - 1)
        cc = np.clip(c[:, None] + dc[None, :], 0, s.cols - 1)
        return bool((self.occupancy.labels[rr, cc] == OCCUPIED).any())
