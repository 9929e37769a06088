"""Ground-truth top-down rasters of a house on a GridSpec."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from explorenav.constants import AGENT_RADIUS_M, MAP_RES_M
from explorenav.houses.geometry import Boxes, DoorMode, collision_boxes
from explorenav.houses.model import House
from explorenav.mapping.grid import GridSpec


def rasterize_boxes(spec: GridSpec, boxes: Boxes) -> np.ndarray:
    """(rows, cols) bool: cells whose centre lies inside any box footprint.

    Boxes thinner than a cell (door panels) are widened to one cell so they still block.
    """
    out = np.zeros(spec.shape, dtype=bool)
    for i in range(len(boxes)):
        cx, cy = boxes.center_xy[i]
        hx, hy = np.maximum(boxes.half_xy[i], spec.res_m / 2)
        c, s = math.cos(boxes.yaw_rad[i]), math.sin(boxes.yaw_rad[i])
        ex, ey = abs(c) * hx + abs(s) * hy, abs(s) * hx + abs(c) * hy
        r0, c0 = spec.world_to_cell(cx - ex, cy - ey)
        r1, c1 = spec.world_to_cell(cx + ex, cy + ey)
        r0, c0 = max(int(r0), 0), max(int(c0), 0)
        r1, c1 = min(int(r1), spec.rows - 1), min(int(c1), spec.cols - 1)
        if r1 < r0 or c1 < c0:
            continue
        xs = spec.origin_x_m + (np.arange(c0, c1 + 1) + 0.5) * spec.res_m - cx
        ys = spec.origin_y_m + (np.arange(r0, r1 + 1) + 0.5) * spec.res_m - cy
        dx, dy = xs[None, :], ys[:, None]
        inside = (np.abs(c * dx + s * dy) <= hx) & (np.abs(-s * dx + c * dy) <= hy)
        out[r0 : r1 + 1, c0 : c1 + 1] |= inside
    return out


def room_mask(spec: GridSpec, house: House) -> np.ndarray:
    """(rows, cols) bool: cells whose centre lies inside some room polygon."""
    canvas = np.zeros(spec.shape, dtype=np.uint8)
    shift = 4  # sub-pixel bits for cv2.fillPoly
    for room in house.rooms:
        pts = np.asarray(room.polygon, dtype=np.float64)
        px = (pts[:, 0] - spec.origin_x_m) / spec.res_m - 0.5
        py = (pts[:, 1] - spec.origin_y_m) / spec.res_m - 0.5
        poly = np.round(np.stack([px, py], axis=1) * (1 << shift)).astype(np.int32)
        cv2.fillPoly(canvas, [poly], 1, lineType=cv2.LINE_8, shift=shift)
    return canvas.astype(bool)


@dataclass(frozen=True)
class HouseRaster:
    """The true layout on a grid: `free` is floor a body could stand on, ignoring its radius."""

    spec: GridSpec
    free: np.ndarray  # (rows, cols) bool

    @property
    def occupied(self) -> np.ndarray:
        return ~self.free

    def traversable_area_m2(self) -> float:
        return float(self.free.sum()) * self.spec.res_m**2

    def clearance_m(self) -> np.ndarray:
        """Distance from each cell centre to the nearest non-free cell, metres."""
        return ndimage.distance_transform_edt(self.free) * self.spec.res_m

    def reachable(self, radius_m: float = AGENT_RADIUS_M) -> np.ndarray:
        """Cells where the agent's centre fits, in the largest connected region."""
        fits = self.clearance_m() > radius_m
        labels, n = ndimage.label(fits)
        if n == 0:
            return fits
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        return labels == int(np.argmax(sizes))


def house_raster(house: House, door_mode: DoorMode = "open", spec: GridSpec | None = None) -> HouseRaster:
    """Rasterize a house: inside a room and outside every collision box."""
    if spec is None:
        spec = GridSpec.covering(house.meta.bounds, MAP_RES_M, margin_m=0.5)
    free = room_mask(spec, house) & ~rasterize_boxes(spec, collision_boxes(house, door_mode))
    return HouseRaster(spec, free)
