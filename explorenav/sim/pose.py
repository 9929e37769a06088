"""Planar poses (x_m, y_m, yaw_rad) and robot-frame motion."""

from __future__ import annotations

import math
from typing import NamedTuple


class Pose2(NamedTuple):
    x_m: float
    y_m: float
    yaw_rad: float

    def moved(self, forward_m: float, left_m: float, dyaw_rad: float) -> "Pose2":
        """Translate in the current heading frame, then turn; yaw wrapped to (-pi, pi]."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return Pose2(self.x_m + forward_m * c - left_m * s, self.y_m + forward_m * s + left_m * c, wrap_angle(self.yaw_rad + dyaw_rad))


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))
