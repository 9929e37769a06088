"""Exact 2D collision of the agent's cylinder against the house's boxes.

The house is extruded floor-plan geometry, so a disc against oriented
rectangles is the whole collision problem; it is solved here in numpy rather
than through pybullet's contact pipeline, which would need a physics step per
query. A translation is swept at 1 cm spacing, so no wall can be tunnelled.
"""

from __future__ import annotations

import math

import numpy as np

from explorenav.houses.geometry import Boxes

SWEEP_SPACING_M = 0.01


class Collider:
    def __init__(self, boxes: Boxes, radius_m: float):
        self.radius_m = radius_m
        self.center = boxes.center_xy.astype(np.float64)
        self.half = boxes.half_xy.astype(np.float64)
        self.cos = np.cos(boxes.yaw_rad)
        self.sin = np.sin(boxes.yaw_rad)
        self.bound_r = np.hypot(self.half[:, 0], self.half[:, 1])

    def clearance_m(self, points_xy: np.ndarray, candidates: np.ndarray | None = None) -> np.ndarray:
        """(P,) distance from each point to the nearest box footprint (0 inside one)."""
        idx = np.arange(len(self.cos)) if candidates is None else candidates
        if len(idx) == 0:
            return np.full(len(points_xy), np.inf)
        d = points_xy[:, None, :] - self.center[None, idx, :]
        lx = self.cos[idx] * d[..., 0] + self.sin[idx] * d[..., 1]
        ly = -self.sin[idx] * d[..., 0] + self.cos[idx] * d[..., 1]
        ex = np.maximum(np.abs(lx) - self.half[idx, 0], 0.0)
        ey = np.maximum(np.abs(ly) - self.half[idx, 1], 0.0)
        return np.sqrt(ex * ex + ey * ey).min(axis=1)

    def is_free(self, x_m: float, y_m: float) -> bool:
        return bool(self.clearance_m(np.array([[x_m, y_m]]))[0] >= self.radius_m)

    def path_is_free(self, x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> bool:
        """True when the disc can slide from (x0, y0) to (x1, y1) touching nothing."""
        length = math.hypot(x1_m - x0_m, y1_m - y0_m)
        n = max(int(math.ceil(length / SWEEP_SPACING_M)), 1)
        t = np.linspace(0.0, 1.0, n + 1)[1:]
        pts = np.stack([x0_m + t * (x1_m - x0_m), y0_m + t * (y1_m - y0_m)], axis=1)
        reach = np.hypot(self.center[:, 0] - x0_m, self.center[:, 1] - y0_m)
        near = np.nonzero(reach <= self.bound_r + length + self.radius_m)[0]
        return bool(self.clearance_m(pts, near).min() >= self.radius_m)


def sample_free_pose(rng: np.random.Generator, spec, cells: np.ndarray, collider: Collider, tries: int) -> tuple[float, float, float] | None:
    """A uniform pose on the grid cells `cells` ((N, 2) row, col of `spec`) where the body is free, yaw uniform;
    None after `tries` draws. Each draw takes a cell, then an offset within it; the yaw only on success."""
    for _ in range(tries):
        r, c = cells[int(rng.integers(len(cells)))]
        x, y = spec.cell_center(int(r), int(c))
        x += float(rng.uniform(-0.5, 0.5)) * spec.res_m
        y += float(rng.uniform(-0.5, 0.5)) * spec.res_m
        if collider.is_free(x, y):
            return x, y, float(rng.uniform(-math.pi, math.pi))
    return None
