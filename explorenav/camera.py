"""The pinhole camera shared by the renderer, the mapper and the reconstruction.

Square image, vertical FOV = horizontal FOV, principal point at the image
centre, pixel (row v, col u) centred at (u + 0.5, v + 0.5). Points are given in
the robot frame: forward, left, up (metres), with the camera `height_m` above
the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from explorenav.constants import CAMERA_FOV_DEG, CAMERA_HEIGHT_M, DEFAULT_IMAGE_SIZE


@dataclass(frozen=True)
class CameraModel:
    size_px: int = DEFAULT_IMAGE_SIZE
    fov_deg: float = CAMERA_FOV_DEG
    height_m: float = CAMERA_HEIGHT_M

    @property
    def focal_px(self) -> float:
        return (self.size_px / 2) / math.tan(math.radians(self.fov_deg) / 2)

    def intrinsic_matrix(self) -> np.ndarray:
        """K (3, 3) in the OpenCV / open3d convention (x right, y down, z forward; integer pixel indices,
        so pixel u's centre u + 0.5 puts the principal point at W/2 - 0.5)."""
        f, c = self.focal_px, self.size_px / 2 - 0.5
        return np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])

    @cached_property
    def left_per_depth(self) -> np.ndarray:
        """(W,) lateral offset (left positive) per metre of depth, by column."""
        u = np.arange(self.size_px) + 0.5
        return -(u - self.size_px / 2) / self.focal_px

    @cached_property
    def up_per_depth(self) -> np.ndarray:
        """(H,) vertical offset (up positive) per metre of depth, by row."""
        v = np.arange(self.size_px) + 0.5
        return (self.size_px / 2 - v) / self.focal_px

    def backproject(self, depth_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Robot-frame (forward, left, height above floor), each (H, W), from z-depth."""
        forward = depth_m
        left = depth_m * self.left_per_depth[None, :]
        height = self.height_m + depth_m * self.up_per_depth[:, None]
        return forward, left, height
