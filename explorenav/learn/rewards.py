"""Extrinsic reward-yielding locations (paper §4.3, "coverage reward vs extrinsic reward" ablation).

At each reset the env's house gets a square lattice of locations with spacing
1/sqrt(density) m (1 m at 1 per m², 0.5 m at 4 per m²) and a random offset
drawn from the env's seeded RNG, kept where the lattice point lies on free
floor (`house_raster(house).free`): so locations are spread evenly over the
traversable area at the requested density. A location pays `value` once,
the first step the agent's TRUE position is within `radius_m` of it. The
env's own coverage reward is replaced; the bump penalty (beta per collision)
is kept when `bump_penalty` is set. Locations already within reach of the
start pose are marked collected at reset without paying.

No torch here: this wrapper runs inside the env worker processes.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np



def reward_locations(free: np.ndarray, spec, density_per_m2: float, offset01: tuple[float, float]) -> np.ndarray:
    """(N, 2) world xy of lattice points (spacing 1/sqrt(density), offset in [0,1)² of a spacing) on free cells."""
    spacing = 1.0 / math.sqrt(density_per_m2)
    x0 = spec.origin_x_m + offset01[0] * spacing
    y0 = spec.origin_y_m + offset01[1] * spacing
    xs = np.arange(x0, spec.origin_x_m + spec.cols * spec.res_m, spacing)
    ys = np.arange(y0, spec.origin_y_m + spec.rows * spec.res_m, spacing)
    gx, gy = np.meshgrid(xs, ys)
    rows, cols = spec.world_to_cell(gx.ravel(), gy.ravel())
    ok = spec.contains(rows, cols)
    ok[ok] = free[rows[ok], cols[ok]]
    return np.stack([gx.ravel()[ok], gy.ravel()[ok]], axis=1)


class ExtrinsicReward(gym.Wrapper):
    """Replace ExploreNav-v0's reward with `value` per newly reached location (- beta * bump if bump_penalty).

    info gains: extrinsic_locations (total this episode), extrinsic_collected (so far).
    """

    def __init__(self, env: gym.Env, density_per_m2: float, radius_m: float, value: float | None, bump_penalty: bool):
        super().__init__(env)
        self.density = density_per_m2
        self.radius2 = radius_m * radius_m
        self.value = value if value is not None else 0.2 / density_per_m2
        self.bump_penalty = bump_penalty
        self._free: dict[str, tuple] = {}
        self.points = np.zeros((0, 2))
        self.remaining = np.zeros(0, dtype=bool)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        base = self.env.unwrapped
        world = base.world
        if world.house.id not in self._free:
            raster = world.raster()
            self._free[world.house.id] = (raster.free, raster.spec)
        free, spec = self._free[world.house.id]
        offset = tuple(base.reward_rng.uniform(0.0, 1.0, size=2))  # the episode's reward stream
        self.points = reward_locations(free, spec, self.density, offset)
        self.remaining = np.ones(len(self.points), dtype=bool)
        self._collect(info)
        return obs, self._info(info)

    def _collect(self, info) -> int:
        x, y, _ = info["pose"]
        d2 = (self.points[:, 0] - x) ** 2 + (self.points[:, 1] - y) ** 2
        hit = self.remaining & (d2 <= self.radius2)
        n = int(hit.sum())
        self.remaining &= ~hit
        return n

    def _info(self, info):
        info["extrinsic_locations"] = len(self.points)
        info["extrinsic_collected"] = int(len(self.points) - self.remaining.sum())
        return info

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        reward = self.value * self._collect(info)
        if self.bump_penalty:
            reward -= self.env.unwrapped.config.reward_beta * float(obs["bump"][0])
        return obs, float(reward), terminated, truncated, self._info(info)
