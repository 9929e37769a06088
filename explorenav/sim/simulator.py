"""The agent in a house: true pose, motion primitives with collision, and the camera."""

from __future__ import annotations

import numpy as np

from explorenav.camera import CameraModel
from explorenav.constants import AGENT_RADIUS_M
from explorenav.errors import ExploreNavError
from explorenav.houses.geometry import in_some_room
from explorenav.houses.schema import House
from explorenav.houses.world import World
from explorenav.sim.actions import MOTION, Action
from explorenav.sim.collision import Collider
from explorenav.sim.pose import Pose2
from explorenav.sim.scene import Scene


def move(collider: Collider, pose: Pose2, action: Action) -> tuple[Pose2, bool, tuple[float, float, float]]:
    """The motion model: `action` from `pose` -> (new pose, bump, executed robot-frame motion (forward_m, left_m,
    dyaw_rad)). A translation whose path is blocked bumps and leaves the pose unchanged; a turn never bumps."""
    forward_m, left_m, dyaw_rad = MOTION[Action(action)]
    target = pose.moved(forward_m, left_m, dyaw_rad)
    if (forward_m or left_m) and not collider.path_is_free(pose.x_m, pose.y_m, target.x_m, target.y_m):
        return pose, True, (0.0, 0.0, 0.0)
    return target, False, (forward_m, left_m, dyaw_rad)


class Simulator:
    """One world (a house and its door mode), one agent. `step` applies a primitive; a blocked translation leaves
    the pose unchanged."""

    def __init__(self, world: World, camera: CameraModel | None = None, radius_m: float = AGENT_RADIUS_M):
        self.world = world
        self.camera = camera or CameraModel()
        self.collider = Collider(world.collision_boxes(), radius_m)
        self.scene = Scene(world, self.camera)
        self.pose = Pose2(0.0, 0.0, 0.0)

    @property
    def house(self) -> House:
        """The world's house."""
        return self.world.house

    def reset(self, pose: Pose2) -> None:
        if not all(np.isfinite(pose)):
            raise ExploreNavError(f"start pose {tuple(pose)} is not finite")
        if not in_some_room(self.house, pose.x_m, pose.y_m):
            raise ExploreNavError(f"start pose {tuple(round(v, 3) for v in pose)} lies outside every room of the house")
        if not self.collider.is_free(pose.x_m, pose.y_m):
            raise ExploreNavError(f"start pose {tuple(round(v, 3) for v in pose)} collides with the house")
        self.pose = Pose2(*map(float, pose))

    def step(self, action: Action) -> tuple[bool, tuple[float, float, float]]:
        """Apply `action`; returns (bump, executed robot-frame motion (forward_m, left_m, dyaw_rad))."""
        self.pose, bump, motion = move(self.collider, self.pose, action)
        return bump, motion

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and depth (H, W) float32 metres at the true pose."""
        return self.scene.render(*self.pose)

    def close(self) -> None:
        self.scene.close()
