"""Planar rigid motions on arrays of poses (x_m, y_m, yaw_rad), as explorenav.sim.pose.Pose2 defines them.

A pose b seen from a pose a is `between(a, b)`: b's position in a's heading
frame (forward, left) and the yaw change; `compose(a, d)` undoes it, which is
exactly `Pose2.moved` (translate in the current heading frame, then turn).
gtsam.Pose2 uses the same convention: a.between(b) and a.compose(d).
"""

from __future__ import annotations

import numpy as np


def wrap(angle_rad: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return np.arctan2(np.sin(angle_rad), np.cos(angle_rad))


def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) pose b relative to pose a: (forward_m, left_m, dyaw_rad) in a's frame."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap(b[..., 2] - a[..., 2])], axis=-1)


def compose(a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(..., 3) the pose reached from pose a by the increment d = (forward_m, left_m, dyaw_rad)."""
    a, d = np.asarray(a, np.float64), np.asarray(d, np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([a[..., 0] + c * d[..., 0] - s * d[..., 1], a[..., 1] + s * d[..., 0] + c * d[..., 1], wrap(a[..., 2] + d[..., 2])], axis=-1)


def integrate(start: np.ndarray, increments: np.ndarray) -> np.ndarray:
    """(N+1, 3) poses from a (3,) start and (N, 3) increments, each in the frame of the pose before it."""
    poses = [np.asarray(start, np.float64)]
    for d in np.asarray(increments, np.float64):
        poses.append(compose(poses[-1], d))
    return np.stack(poses)

