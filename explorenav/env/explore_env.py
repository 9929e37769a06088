"""ExploreNav-v0: the gymnasium environment of the paper's exploration task.

The env owns the world only: house, body, camera, odometry, and the two
occupancy maps (the agent's, built from estimated poses, which gives the
reward; and the true one, built from true poses, which scores coverage).
Agents and training live outside.

Observation (Dict):
  rgb           (H, W, 3) uint8
  coarse_map    (80, 80, 3) uint8, 40 m around the agent, heading up
  fine_map      (80, 80, 3) uint8, 4 m around the agent, heading up
  bump          (1,) float32, 1 if the last action collided
  depth         (H, W, 1) float32 metres, clipped at 3 m (for map-building agents)
  pose_estimate (3,) float32 (x_m, y_m, yaw_rad) dead-reckoned, world frame
Action: Discrete(6), see explorenav.sim.actions.
Reward: alpha * (newly covered cells of the agent's map) - beta * bump.
Episodes are truncated at max_steps and never terminate.
info: coverage_m2 (agent's map), true_coverage_m2, collisions, pose (true),
house_id, step.

reset(options=...) accepts "house" (a path or index into the house list)
and "start_pose" (x_m, y_m, yaw_rad); otherwise both are drawn from the
episode's start stream, the start uniformly over the largest reachable region.
A reset seed spawns independent streams for the start, the odometry noise and
rewards (explorenav.seeding; `reward_rng` serves reward wrappers), so drawing
more from one never moves another.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from explorenav.camera import CameraModel
from explorenav.config import EnvConfig, validated
from explorenav.constants import CROP_SIZE_PX, DEPTH_CLIP_M, MAP_RES_M
from explorenav.houses.schema import House, house_files, load_house
from explorenav.houses.world import World
from explorenav.mapping.egocentric import coarse_crop, fine_crop
from explorenav.mapping.grid import GridSpec
from explorenav.mapping.occupancy import OccupancyMap
from explorenav.seeding import episode_streams
from explorenav.sim.actions import NUM_ACTIONS
from explorenav.sim.collision import sample_free_pose
from explorenav.sim.odometry import NoisyOdometry
from explorenav.sim.pose import Pose2
from explorenav.sim.simulator import Simulator

MAP_MARGIN_M = 5.0  # room for dead-reckoning drift beyond the walls
POSE_LIMIT_M = 1000.0


def start_cells(world: World) -> tuple[GridSpec, np.ndarray]:
    """Grid and (N, 2) (row, col) cells of the largest region the agent's centre fits in."""
    raster = world.raster()
    rows, cols = np.nonzero(raster.reachable())
    return raster.spec, np.stack([rows, cols], axis=1).astype(np.int32)


def observation_space(image_size: int) -> spaces.Dict:
    """The env's observation space for RGB images of `image_size` pixels (the class docstring explains each key)."""
    s = image_size
    return spaces.Dict(
        {
            "rgb": spaces.Box(0, 255, (s, s, 3), np.uint8),
            "coarse_map": spaces.Box(0, 255, (CROP_SIZE_PX, CROP_SIZE_PX, 3), np.uint8),
            "fine_map": spaces.Box(0, 255, (CROP_SIZE_PX, CROP_SIZE_PX, 3), np.uint8),
            "bump": spaces.Box(0.0, 1.0, (1,), np.float32),
            "depth": spaces.Box(0.0, DEPTH_CLIP_M, (s, s, 1), np.float32),
            "pose_estimate": spaces.Box(
                np.array([-POSE_LIMIT_M, -POSE_LIMIT_M, -math.pi], np.float32),
                np.array([POSE_LIMIT_M, POSE_LIMIT_M, math.pi], np.float32),
            ),
        }
    )


class ExploreNavEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **settings: Any):
        self.config: EnvConfig = validated(EnvConfig, settings, "ExploreNav-v0 settings")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        cfg = self.config
        if cfg.houses:
            self.house_paths = [Path(h) for h in cfg.houses]
        else:
            self.house_paths = house_files(Path(cfg.house_dir) / cfg.split)
        self.camera = CameraModel(cfg.image_size)
        self.observation_space = observation_space(cfg.image_size)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self._world_cache: dict[Path, tuple[World, GridSpec, np.ndarray]] = {}
        # A missing or malformed house fails here, at construction, not at the first reset.
        self._houses = {p: load_house(p) for p in self.house_paths}
        self.sim: Simulator | None = None
        self.house_path: Path | None = None
        self._last: dict[str, Any] = {}

    # -- world set-up -------------------------------------------------------------------------
    def _world(self, path: Path) -> tuple[World, GridSpec, np.ndarray]:
        """The house at `path` with this env's door mode, and its start cells (start_cells)."""
        if path not in self._world_cache:
            world = World(self._houses[path] if path in self._houses else load_house(path), self.config.door_mode)
            self._world_cache[path] = (world, *start_cells(world))
        return self._world_cache[path]

    def _select_house(self, choice: Any) -> Path:
        if choice is None:
            return self.house_paths[int(self.start_rng.integers(len(self.house_paths)))]
        if isinstance(choice, (int, np.integer)):
            return self.house_paths[int(choice)]
        return Path(choice)

    def _sample_start(self, spec: GridSpec, cells: np.ndarray) -> Pose2:
        pose = sample_free_pose(self.start_rng, spec, cells, self.sim.collider, tries=100)
        if pose is None:
            raise RuntimeError(f"{self.house_path}: found no collision-free start pose")
        return Pose2(*pose)

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # Independent streams for the start, the odometry noise and rewards (explorenav.seeding);
        # without a seed, the episode's seed is drawn from the env's own generator.
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**63))
        streams = episode_streams(episode_seed)
        self.start_rng, self.reward_rng = streams["start"], streams["reward"]
        options = options or {}
        path = self._select_house(options.get("house"))
        world, spec, cells = self._world(path)
        if self.sim is None or path != self.house_path:
            if self.sim is not None:
                self.sim.close()
            self.sim = Simulator(world, self.camera)
            map_spec = GridSpec.covering(world.house.meta.bounds, MAP_RES_M, MAP_MARGIN_M)
            self.true_map = OccupancyMap(map_spec, self.camera)
            self.agent_map = OccupancyMap(map_spec, self.camera) if self.config.noise_eta > 0 else self.true_map
            self.house_path = path
        start = Pose2(*options["start_pose"]) if "start_pose" in options else self._sample_start(spec, cells)
        self.sim.reset(start)
        self.odometry = NoisyOdometry(self.config.noise_eta, streams["noise"])
        self.estimate = self.sim.pose  # x_hat_0 = x_0: the estimate starts exact
        self.true_map.reset()
        self.agent_map.reset()
        self.steps = 0
        self.collisions = 0
        obs, _ = self._observe(bump=False)
        return obs, self._info()

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r}")
        bump, motion = self.sim.step(int(action))
        self.estimate = self.odometry.step(self.estimate, *motion)
        self.steps += 1
        self.collisions += int(bump)
        obs, gained = self._observe(bump)
        reward = self.config.reward_alpha * gained - self.config.reward_beta * float(bump)
        truncated = self.steps >= self.config.max_steps
        return obs, float(reward), False, truncated, self._info()

    def _observe(self, bump: bool) -> tuple[dict, int]:
        rgb, depth = self.sim.render()
        est = self.estimate
        gained = self.agent_map.update(depth, *est)
        if self.true_map is not self.agent_map:
            self.true_map.update(depth, *self.sim.pose)
        obs = {
            "rgb": rgb,
            "coarse_map": coarse_crop(self.agent_map, *est),
            "fine_map": fine_crop(self.agent_map, *est),
            "bump": np.array([float(bump)], np.float32),
            "depth": depth[..., None],
            "pose_estimate": np.array(est, np.float32),
        }
        self._last = obs
        return obs, gained

    def _info(self) -> dict:
        return {
            "coverage_m2": self.agent_map.coverage_m2,
            "true_coverage_m2": self.true_map.coverage_m2,
            "collisions": self.collisions,
            "pose": tuple(self.sim.pose),
            "house_id": self.sim.house.id,
            "step": self.steps,
        }

    # -- what tasks may read --------------------------------------------------------------------
    def house_layout(self, path: str | Path) -> House:
        """The house at `path` as this env loaded it."""
        return self.world_at(path).house

    def world_at(self, path: str | Path) -> World:
        """The house at `path` as this env loaded it, with this env's door mode (for agents that are given the
        true layout)."""
        return self._world(Path(path))[0]

    @property
    def house(self) -> House:
        """The current episode's house (after a reset)."""
        return self.sim.house

    @property
    def world(self) -> World:
        """The current episode's house and door mode (after a reset)."""
        return self.sim.world

    def view_from(self, pose: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and depth (H, W) float32 metres seen from `pose` (x_m, y_m, yaw_rad) in the
        current house; the agent stays where it is (benchmarks time the renderer with it)."""
        return self.sim.scene.render(*pose)

    def map_view(self, which: str = "true") -> tuple[np.ndarray, GridSpec]:
        """A copy of the current map's labels (rows, cols; UNKNOWN/FREE/OCCUPIED) and its grid:
        "true" is built from the true poses (coverage is scored on it), "agent" from the estimates."""
        occ = {"true": self.true_map, "agent": self.agent_map}[which]
        return occ.labels.copy(), occ.spec

    def render(self):
        if self.render_mode != "rgb_array" or not self._last:
            return None
        import cv2

        rgb = cv2.resize(self._last["rgb"], (CROP_SIZE_PX, CROP_SIZE_PX), interpolation=cv2.INTER_AREA)
        return np.concatenate([rgb, self._last["fine_map"], self._last["coarse_map"]], axis=1)

    def close(self):
        if self.sim is not None:
            self.sim.close()
            self.sim = None
