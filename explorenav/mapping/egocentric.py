"""Egocentric policy inputs cut from the occupancy map (paper §3.2, App. B, C.3).

Both crops put the agent at the image centre, heading up, with the agent's
right on the image's right. Colours: unknown white, free green, occupied blue.

- fine: 4 m x 4 m at 0.05 m/px (80x80), nearest-neighbour on the labels;
- coarse: 40 m x 40 m at 0.5 m/px (80x80), from the map's 10x10-cell block
  fractions (area averaging), resampled bilinearly under rotation.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from explorenav.constants import COARSE_EXTENT_M, CROP_SIZE_PX, FINE_EXTENT_M
from explorenav.mapping.occupancy import COARSE_FACTOR, FREE, OCCUPIED, UNKNOWN, OccupancyMap

UNKNOWN_RGB = (255, 255, 255)
FREE_RGB = (0, 255, 0)
OCCUPIED_RGB = (0, 0, 255)
LABEL_RGB = np.zeros((256, 3), np.uint8)
LABEL_RGB[UNKNOWN], LABEL_RGB[FREE], LABEL_RGB[OCCUPIED] = UNKNOWN_RGB, FREE_RGB, OCCUPIED_RGB


def _ego_affine(px: float, py: float, yaw: float, src_res_m: float, out_res_m: float, out_px: int) -> np.ndarray:
    """Inverse affine (dst pixel -> src pixel) for cv2.warpAffine with WARP_INVERSE_MAP.

    `px`, `py` are the agent's position in source pixel units (cell centres at integers).
    Output pixel (row i, col j) lies forward (c - i) and right (j - c) output pixels of the agent.
    """
    k = out_res_m / src_res_m
    c_out = (out_px - 1) / 2
    cs, sn = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [k * sn, -k * cs, px + k * c_out * (cs - sn)],
            [-k * cs, -k * sn, py + k * c_out * (sn + cs)],
        ]
    )


def label_crop(occ: OccupancyMap, x_m: float, y_m: float, yaw_rad: float, extent_m: float = FINE_EXTENT_M, out_px: int = CROP_SIZE_PX) -> np.ndarray:
    """(out_px, out_px) uint8 labels around the pose, at extent_m/out_px metres per pixel."""
    spec = occ.spec
    px = (x_m - spec.origin_x_m) / spec.res_m - 0.5
    py = (y_m - spec.origin_y_m) / spec.res_m - 0.5
    m = _ego_affine(px, py, yaw_rad, spec.res_m, extent_m / out_px, out_px)
    return cv2.warpAffine(
        occ.labels, m, (out_px, out_px), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=UNKNOWN
    )


def fine_crop(occ: OccupancyMap, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
    """(80, 80, 3) uint8 colour crop, 4 m across."""
    return LABEL_RGB[label_crop(occ, x_m, y_m, yaw_rad)]


def coarse_crop(occ: OccupancyMap, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
    """(80, 80, 3) uint8 colour crop, 40 m across, each pixel the colour mix of its 0.5 m block."""
    spec = occ.spec
    block_m = spec.res_m * COARSE_FACTOR
    px = (x_m - spec.origin_x_m) / block_m - 0.5
    py = (y_m - spec.origin_y_m) / block_m - 0.5
    m = _ego_affine(px, py, yaw_rad, block_m, COARSE_EXTENT_M / CROP_SIZE_PX, CROP_SIZE_PX)
    return cv2.warpAffine(
        occ.coarse_rgb, m, (CROP_SIZE_PX, CROP_SIZE_PX), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=UNKNOWN_RGB
    )


def topdown_rgb(labels: np.ndarray) -> np.ndarray:
    """A whole map as an image, north up."""
    return np.flipud(LABEL_RGB[labels])
