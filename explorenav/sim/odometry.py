"""The paper's odometry noise (App. C.4): dead reckoning with truncated-Gaussian errors.

Each step the estimate moves by the executed primitive plus noise
eps * (0.25 m, 0.25 m, 9 deg) on (forward, left, yaw), where each eps is drawn
from a Gaussian of mean 0 and std eta truncated to [-eta, eta] (resampled, not
clipped). The noise is added every step, turns and bumps included, so errors
compound. Standard draws are scaled by eta, so one seed gives the same noise
pattern at every eta and eta = 0 is exact.
"""

from __future__ import annotations

import numpy as np

from explorenav.constants import STEP_M, TURN_RAD
from explorenav.sim.pose import Pose2

NOISE_SCALE = np.array([STEP_M, STEP_M, TURN_RAD])
_BLOCK = 3 * 1024


def standard_truncated_normal(rng: np.random.Generator, size: int) -> np.ndarray:
    """`size` draws from N(0, 1) truncated to [-1, 1], by rejection."""
    out = np.empty(0)
    while out.size < size:
        z = rng.standard_normal(2 * size)
        out = np.concatenate([out, z[np.abs(z) <= 1.0]])
    return out[:size]


class NoisyOdometry:
    """Integrates executed motion into a pose estimate with noise level `eta`."""

    def __init__(self, eta: float, rng: np.random.Generator):
        if not 0.0 <= eta <= 1.0:
            raise ValueError(f"noise eta must be in [0, 1], got {eta}")
        self.eta = eta
        self._rng = rng
        self._buf = np.empty(0)

    def _draw3(self) -> np.ndarray:
        if self._buf.size < 3:
            self._buf = standard_truncated_normal(self._rng, _BLOCK)
        z, self._buf = self._buf[:3], self._buf[3:]
        return z

    def step(self, estimate: Pose2, forward_m: float, left_m: float, dyaw_rad: float) -> Pose2:
        e = self._draw3() * self.eta * NOISE_SCALE
        return estimate.moved(forward_m + e[0], left_m + e[1], dyaw_rad + e[2])
