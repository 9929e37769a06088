"""Which cells of a plan window the body may cross: obstacles grown by the body radius plus a margin.

Arrays are (h, w) bool over a plan window (a GridSpec of 0.1 m cells); positions are metres.
"""

from __future__ import annotations

import math

import numpy as np

from explorenav.constants import AGENT_RADIUS_M
from explorenav.mapping.grid import GridSpec
from explorenav.planning.geodesic import inflate

INFLATE_M = AGENT_RADIUS_M + 0.05  # body radius plus a margin for heading error and drift


def traversable_cells(occupied: np.ndarray, bumps: np.ndarray, window: GridSpec, x_m: float, y_m: float,
                      inflate_m: float = INFLATE_M, bump_inflate_m: float = INFLATE_M) -> np.ndarray:  # fmt: skip
    """All but obstacles grown by `inflate_m` and bump marks grown by `bump_inflate_m` (unknown counts as
    free), lifted around the agent (`lift_inflation`)."""
    if inflate_m == bump_inflate_m:  # one distance transform for both
        traversable = ~inflate(occupied | bumps, window, inflate_m)
    else:
        traversable = ~(inflate(occupied, window, inflate_m) | inflate(bumps, window, bump_inflate_m))
    lift_inflation(traversable, occupied, bumps, window, x_m, y_m)
    return traversable


def lift_inflation(traversable: np.ndarray, occupied: np.ndarray, bumps: np.ndarray, window: GridSpec, x_m: float, y_m: float) -> None:
    """Make the inflation of mapped obstacles within INFLATE_M of (x_m, y_m) traversable, in place.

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
