"""The allocentric occupancy map built from depth frames (paper §3.1, App. C.3).

Labels: UNKNOWN, FREE, OCCUPIED (uint8). A depth frame is back-projected
through the camera, moved into the world by a (possibly noisy) pose, and
points are sorted by height above the floor: below 0.2 m is floor (free),
[0.2, 1.8) m is an obstacle, and higher points are dropped. Each frame's free
and obstacle layers are closed with 3x3 and 5x5 kernels (as exp4nav does),
then written over the map, obstacles last: the newest frame wins.

Only the frame's bounding window of the map is touched, so an update costs
the same in a small room as in a 40 m house. A coarse colour image with one
pixel per 10x10-cell block (the area-averaged map colours) is kept alongside
for the 40 m policy crop.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from explorenav.camera import CameraModel
from explorenav.constants import DEPTH_CLIP_M, OBSTACLE_MAX_HEIGHT_M, OBSTACLE_MIN_HEIGHT_M
from explorenav.mapping.grid import GridSpec

UNKNOWN, FREE, OCCUPIED = 0, 1, 2
COARSE_FACTOR = 10  # 0.05 m cells -> 0.5 m coarse pixels
_KERNEL_FREE = np.ones((3, 3), np.uint8)
_KERNEL_OCC = np.ones((5, 5), np.uint8)


def padded_spec(spec: GridSpec) -> GridSpec:
    """`spec` grown so that rows and cols are multiples of COARSE_FACTOR."""
    rows = -(-spec.rows // COARSE_FACTOR) * COARSE_FACTOR
    cols = -(-spec.cols // COARSE_FACTOR) * COARSE_FACTOR
    return GridSpec(spec.origin_x_m, spec.origin_y_m, spec.res_m, rows, cols)


class OccupancyMap:
    """labels: (rows, cols) uint8; known_cells: count of FREE or OCCUPIED cells."""

    def __init__(self, spec: GridSpec, camera: CameraModel):
        self.spec = padded_spec(spec)
        self.camera = camera
        self.labels = np.zeros(self.spec.shape, dtype=np.uint8)
        crows, ccols = self.spec.rows // COARSE_FACTOR, self.spec.cols // COARSE_FACTOR
        self.coarse_rgb = np.full((crows, ccols, 3), 255, dtype=np.uint8)  # all unknown (white)
        self.known_cells = 0

    def reset(self) -> None:
        self.labels.fill(UNKNOWN)
        self.coarse_rgb.fill(255)
        self.known_cells = 0

    @property
    def coverage_m2(self) -> float:
        return self.known_cells * self.spec.res_m**2

    def update(self, depth_m: np.ndarray, x_m: float, y_m: float, yaw_rad: float) -> int:
        """Fuse one depth frame (H, W) taken at pose (x, y, yaw); returns newly known cells."""
        valid = depth_m < DEPTH_CLIP_M - 1e-4  # clipped pixels saw nothing within range
        fwd, left, height = self.camera.backproject(depth_m)
        fwd, left, height = fwd[valid], left[valid], height[valid]
        keep = height < OBSTACLE_MAX_HEIGHT_M
        fwd, left, height = fwd[keep], left[keep], height[keep]
        if fwd.size == 0:
            return 0
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        row, col = self.spec.world_to_cell(x_m + fwd * c - left * s, y_m + fwd * s + left * c)
        inside = self.spec.contains(row, col)
        row, col, height = row[inside], col[inside], height[inside]
        if row.size == 0:
            return 0
        # Window with a margin for the closing kernels.
        r0 = max(int(row.min()) - 2, 0)
        c0 = max(int(col.min()) - 2, 0)
        r1 = min(int(row.max()) + 3, self.spec.rows)
        c1 = min(int(col.max()) + 3, self.spec.cols)
        lr, lc = row - r0, col - c0
        is_obstacle = height >= OBSTACLE_MIN_HEIGHT_M
        free = np.zeros((r1 - r0, c1 - c0), np.uint8)
        occ = np.zeros_like(free)
        free[lr[~is_obstacle], lc[~is_obstacle]] = 1
        occ[lr[is_obstacle], lc[is_obstacle]] = 1
        free = cv2.morphologyEx(free, cv2.MORPH_CLOSE, _KERNEL_FREE, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        occ = cv2.morphologyEx(occ, cv2.MORPH_CLOSE, _KERNEL_OCC, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        window = self.labels[r0:r1, c0:c1]
        known_before = int(np.count_nonzero(window))
        window[free.astype(bool)] = FREE
        window[occ.astype(bool)] = OCCUPIED
        gained = int(np.count_nonzero(window)) - known_before
        self.known_cells += gained
        self._refresh_coarse(r0, c0, r1, c1)
        return gained

    def paste(self, labels: np.ndarray, spec: GridSpec) -> tuple[int, int, int, int] | None:
        """Write another map's (rows, cols) `labels` (its GridSpec `spec`, on this map's lattice) over this
        one where they overlap; returns the cell box written, (r0, c0, r1, c1), or None when they do not meet."""
        if not math.isclose(spec.res_m, self.spec.res_m):
            raise ValueError(f"prior map resolution {spec.res_m} m differs from the navigator's {self.spec.res_m} m")
        dr = int(round((spec.origin_y_m - self.spec.origin_y_m) / self.spec.res_m))
        dc = int(round((spec.origin_x_m - self.spec.origin_x_m) / self.spec.res_m))
        rows, cols = labels.shape
        r0, c0 = max(dr, 0), max(dc, 0)
        r1, c1 = min(dr + rows, self.spec.rows), min(dc + cols, self.spec.cols)
        if r1 <= r0 or c1 <= c0:
            return None
        self.labels[r0:r1, c0:c1] = labels[r0 - dr : r1 - dr, c0 - dc : c1 - dc]
        self.known_cells = int(np.count_nonzero(self.labels))
        self._refresh_coarse(r0, c0, r1, c1)
        return r0, c0, r1, c1

    def _refresh_coarse(self, r0: int, c0: int, r1: int, c1: int) -> None:
        f = COARSE_FACTOR
        br0, bc0 = r0 // f, c0 // f
        br1, bc1 = -(-r1 // f), -(-c1 // f)
        block = self.labels[br0 * f : br1 * f, bc0 * f : bc1 * f]
        shaped = block.reshape(br1 - br0, f, bc1 - bc0, f)
        n_free = (shaped == FREE).sum(axis=(1, 3))
        n_occ = (shaped == OCCUPIED).sum(axis=(1, 3))
        n_unk = f * f - n_free - n_occ
        # White unknown, green free, blue occupied, mixed by area.
        scale = 255.0 / (f * f)
        out = self.coarse_rgb[br0:br1, bc0:bc1]
        out[..., 0] = np.rint(n_unk * scale)
        out[..., 1] = np.rint((n_unk + n_free) * scale)
        out[..., 2] = np.rint((n_unk + n_occ) * scale)
