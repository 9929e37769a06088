"""A metric 2D grid: which world rectangle an array covers, and at what resolution.

Arrays indexed by a GridSpec are `[row, col]` with row along +y and col along
+x: cell (r, c) covers x in [x0 + c*res, x0 + (c+1)*res), likewise for y.
Images drawn from them are flipped so that north (+y) is up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    origin_x_m: float
    origin_y_m: float
    res_m: float
    rows: int
    cols: int

    @classmethod
    def covering(cls, bounds: tuple[float, float, float, float], res_m: float, margin_m: float = 0.0) -> "GridSpec":
        """The smallest grid holding `bounds` (xmin, ymin, xmax, ymax) plus a margin on every side."""
        xmin, ymin, xmax, ymax = bounds
        x0 = math.floor((xmin - margin_m) / res_m) * res_m
        y0 = math.floor((ymin - margin_m) / res_m) * res_m
        cols = int(math.ceil((xmax + margin_m - x0) / res_m))
        rows = int(math.ceil((ymax + margin_m - y0) / res_m))
        return cls(x0, y0, res_m, rows, cols)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    def world_to_cell(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Integer (row, col) of the cells holding the points; may fall outside the grid."""
        col = np.floor((np.asarray(x_m) - self.origin_x_m) / self.res_m).astype(np.int64)
        row = np.floor((np.asarray(y_m) - self.origin_y_m) / self.res_m).astype(np.int64)
        return row, col

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """World x (cols,) and y (rows,) of cell centres."""
        xs = self.origin_x_m + (np.arange(self.cols) + 0.5) * self.res_m
        ys = self.origin_y_m + (np.arange(self.rows) + 0.5) * self.res_m
        return xs, ys

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        return (self.origin_x_m + (col + 0.5) * self.res_m, self.origin_y_m + (row + 0.5) * self.res_m)

    def contains(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        return (row >= 0) & (row < self.rows) & (col >= 0) & (col < self.cols)
