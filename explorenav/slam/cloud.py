"""Depth frames to open3d point clouds: the camera conventions in one place.

Frames:
- world: x east, y north, z up, metres, z = height above the floor; a robot
  pose (x_m, y_m, yaw_rad) puts the camera at (x, y, camera.height_m) looking
  along yaw, pitch 0. The same code builds keyframe clouds in a robot frame
  (forward, left, up) by passing poses relative to that robot pose.
- camera (open3d / OpenCV): x right, y down, z forward.

open3d takes the camera pose as an EXTRINSIC, the WORLD -> CAMERA transform
(4, 4), and back-projects integer pixel (u, v) of z-depth d to
((u - cx) d / fx, (v - cy) d / fy, d). The renderer's pixel u covers
[u, u + 1) with its centre at u + 0.5 and the principal point at W/2
(explorenav.camera), so in open3d's integer-index convention cx = cy = W/2 - 0.5.
"""

from __future__ import annotations

import math

import numpy as np
import open3d as o3d

from explorenav.camera import CameraModel
from explorenav.constants import DEPTH_CLIP_M

DEPTH_SCALE = 1000.0  # depth images are uint16 millimetres (explorenav.slam.frames)


def o3d_intrinsic(camera: CameraModel) -> o3d.camera.PinholeCameraIntrinsic:
    """Pinhole intrinsics of the square camera, principal point in open3d's integer-pixel convention."""
    k = camera.intrinsic_matrix()
    return o3d.camera.PinholeCameraIntrinsic(camera.size_px, camera.size_px, k[0, 0], k[1, 1], k[0, 2], k[1, 2])


def camera_to_world(pose: np.ndarray, height_m: float) -> np.ndarray:
    """(4, 4) CAMERA -> WORLD for a robot pose (x_m, y_m, yaw_rad): columns are the camera axes in the world."""
    x, y, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    t = np.eye(4)
    t[:3, 0] = (s, -c, 0.0)  # camera x: the robot's right
    t[:3, 1] = (0.0, 0.0, -1.0)  # camera y: down
    t[:3, 2] = (c, s, 0.0)  # camera z: forward
    t[:3, 3] = (x, y, height_m)
    return t


def world_to_camera(pose: np.ndarray, height_m: float) -> np.ndarray:
    """(4, 4) WORLD -> CAMERA: the extrinsic open3d expects."""
    return np.linalg.inv(camera_to_world(pose, height_m))


def rgbd_image(depth_mm: np.ndarray, rgb: np.ndarray | None) -> o3d.geometry.RGBDImage:
    """An open3d RGBD image from (H, W) uint16 mm depth (0 = no return) and (H, W, 3) uint8 colour (grey if None)."""
    if rgb is None:
        rgb = np.full((*depth_mm.shape, 3), 128, np.uint8)
    return o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(np.ascontiguousarray(rgb, np.uint8)),
        o3d.geometry.Image(np.ascontiguousarray(depth_mm, np.uint16)),
        depth_scale=DEPTH_SCALE,
        depth_trunc=DEPTH_CLIP_M,
        convert_rgb_to_intensity=False,
    )


def frame_cloud(depth_mm: np.ndarray, rgb: np.ndarray | None, pose: np.ndarray, camera: CameraModel) -> o3d.geometry.PointCloud:
    """World points (N, 3) of one frame taken at robot pose (x_m, y_m, yaw_rad), coloured from `rgb`."""
    extrinsic = world_to_camera(pose, camera.height_m)
    return o3d.geometry.PointCloud.create_from_rgbd_image(rgbd_image(depth_mm, rgb), o3d_intrinsic(camera), extrinsic)


def frames_cloud(
    depth_mm: np.ndarray,
    rgb: np.ndarray | None,
    poses: np.ndarray,
    camera: CameraModel,
    voxel_m: float,
    chunk: int = 50,
) -> tuple[o3d.geometry.PointCloud, int]:
    """The union of (T, H, W) depth frames at (T, 3) poses, voxel-down-sampled; also the raw point count.

    Down-sampling runs every `chunk` frames so memory stays bounded; a voxel
    holds the mean position and colour of its points.
    """
    cloud = o3d.geometry.PointCloud()
    raw = 0
    for t in range(len(poses)):
        part = frame_cloud(depth_mm[t], None if rgb is None else rgb[t], poses[t], camera)
        raw += len(part.points)
        cloud += part
        if (t + 1) % chunk == 0:
            cloud = cloud.voxel_down_sample(voxel_m)
    return cloud.voxel_down_sample(voxel_m), raw


def height_band(cloud: o3d.geometry.PointCloud, low_m: float, high_m: float) -> o3d.geometry.PointCloud:
    """The points with world height z in [low_m, high_m)."""
    z = np.asarray(cloud.points)[:, 2]
    return cloud.select_by_index(np.flatnonzero((z >= low_m) & (z < high_m)).tolist())
