"""Geodesic distances and shortest paths on a 2D traversability grid.

The one planner of the project: the frontier baselines use it to explore and
the navigation task reuses it for its shortest paths. Every function takes a
`traversable` (rows, cols) bool array indexed by a GridSpec (row along +y,
col along +x, see explorenav.mapping.grid) and world points in metres.

Distances come from the fast marching method (scikit-fmm, second order) run
from one source cell over the traversable cells: a continuous-space geodesic,
not the 8-connected graph distance, so it has no metrication error on
diagonals. Paths are read back by steepest descent on that field.

Cost grows with the grid's cell count: callers that need speed plan on a
coarser grid, e.g. the 0.05 m map max-pooled to 0.1 m with `max_pool` (which
keeps every obstacle), a 4x smaller problem.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import skfmm

from explorenav.mapping.grid import GridSpec

Point = tuple[float, float]

# 8-neighbourhood as (d_row, d_col, step length in cells).
_NEIGHBOURS = tuple((dr, dc, math.hypot(dr, dc)) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc)


def max_pool(mask: np.ndarray, spec: GridSpec, factor: int) -> tuple[np.ndarray, GridSpec]:
    """Coarsen a (rows, cols) bool grid by an integer `factor`: a coarse cell is set if any fine cell is.

    Pool obstacles (not free space) so that no obstacle is lost. Returns the
    (ceil(rows / factor), ceil(cols / factor)) grid and its GridSpec (same origin,
    res_m * factor); ragged edges are padded with False.
    """
    rows, cols = -(-spec.rows // factor), -(-spec.cols // factor)
    padded = np.zeros((rows * factor, cols * factor), dtype=bool)
    padded[: spec.rows, : spec.cols] = mask
    pooled = padded.reshape(rows, factor, cols, factor).any(axis=(1, 3))
    return pooled, GridSpec(spec.origin_x_m, spec.origin_y_m, spec.res_m * factor, rows, cols)


def inflate(occupied: np.ndarray, spec: GridSpec, radius_m: float) -> np.ndarray:
    """(rows, cols) bool: cells whose centre lies within `radius_m` of an occupied cell's centre.

    Grows obstacles by the agent's radius so that a point planner keeps a
    round body clear of them. Uses an exact Euclidean distance transform.
    """
    if not occupied.any():
        return np.zeros(spec.shape, dtype=bool)
    # cv2's DIST_MASK_PRECISE is the exact EDT, about 3x faster than scipy.ndimage's.
    dist_cells = cv2.distanceTransform((~occupied).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist_cells * spec.res_m <= radius_m


def distance_field(
    traversable: np.ndarray, spec: GridSpec, source_xy: Point, max_dist_m: float = math.inf
) -> np.ndarray:
    """(rows, cols) float64: geodesic distance in metres from the centre of `source_xy`'s cell.

    np.inf on non-traversable cells, on cells not connected to the source and
    on cells farther than `max_dist_m` (marching stops there, which is cheaper;
    values within it are unchanged); all np.inf when the source lies outside
    the grid or on a non-traversable cell.
    """
    dist_m = np.full(spec.shape, np.inf)
    row, col = (int(v) for v in spec.world_to_cell(*source_xy))
    if not (spec.contains(row, col) and traversable[row, col]):
        return dist_m
    phi = np.ones(spec.shape)
    phi[row, col] = 0.0  # a zero-level set of one point: distance 0 exactly at the source centre
    narrow = 0.0 if math.isinf(max_dist_m) else max_dist_m  # skfmm: 0 = no band
    field = skfmm.distance(np.ma.MaskedArray(phi, ~traversable), dx=spec.res_m, order=2, narrow=narrow)
    # skfmm masks what it never reached (other components) as well as the input mask.
    return np.ma.filled(field, np.inf).astype(np.float64, copy=False)


def path_from_field(dist_m: np.ndarray, spec: GridSpec, goal_xy: Point) -> list[Point] | None:
    """World waypoints (cell centres, metres) from the field's source to `goal_xy`, or None if unreachable.

    Backtracks from the goal's cell to the source (distance 0) by steepest
    descent over the 8 neighbours: each move goes to the neighbour with the
    largest drop per metre, and diagonal moves need both cells beside the
    diagonal to be reachable, so consecutive waypoints never cut an obstacle
    corner. Every move strictly lowers the distance, so the walk visits each
    cell at most once and always terminates. The first waypoint is the
    source's cell, the last the goal's.
    """
    row, col = (int(v) for v in spec.world_to_cell(*goal_xy))
    if not (spec.contains(row, col) and np.isfinite(dist_m[row, col])):
        return None
    d = np.pad(dist_m, 1, constant_values=np.inf)  # the border removes bounds checks
    r, c = row + 1, col + 1
    cells = [(r, c)]
    while d[r, c] > 0.0:
        here = d[r, c]
        best, best_slope = None, 0.0
        for dr, dc, step in _NEIGHBOURS:
            there = d[r + dr, c + dc]
            if there >= here or (dr and dc and not (np.isfinite(d[r + dr, c]) and np.isfinite(d[r, c + dc]))):
                continue
            slope = (here - there) / step
            if slope > best_slope:
                best, best_slope = (r + dr, c + dc), slope
        if best is None:
            # A fast-marching value is computed from lower 4-neighbours, so this
            # local minimum away from the source should not occur; fail closed.
            return None
        r, c = best
        cells.append(best)
    cells.reverse()
    return [spec.cell_center(r - 1, c - 1) for r, c in cells]


def plan_path(traversable: np.ndarray, spec: GridSpec, start_xy: Point, goal_xy: Point) -> list[Point] | None:
    """Shortest traversable path from `start_xy` to `goal_xy` as world waypoints, or None if unreachable.

    See `path_from_field`: waypoints are cell centres spaced one cell
    (res_m, or res_m * sqrt(2) on diagonals) apart, from start cell to goal cell.
    """
    return path_from_field(distance_field(traversable, spec, start_xy), spec, goal_xy)


def geodesic_distance_m(traversable: np.ndarray, spec: GridSpec, start_xy: Point, goal_xy: Point) -> float:
    """Geodesic distance in metres between the centres of the two points' cells; np.inf if unreachable."""
    row, col = (int(v) for v in spec.world_to_cell(*goal_xy))
    if not spec.contains(row, col):
        return math.inf
    return float(distance_field(traversable, spec, start_xy)[row, col])
