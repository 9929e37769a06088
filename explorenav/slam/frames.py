"""The recorded frames of one episode: `frames.npz` (numpy, compressed).

Written by `explorenav rollout --save-frames` and `explorenav eval --save-frames`
through FrameRecorder; read by `load_frames`. One entry per observation, the
reset observation first, so T = steps + 1:

  depth_mm        (T, H, W) uint16  z-depth in millimetres; 0 = no return within 3 m
                                    (the env clips depth at 3 m and a clipped pixel saw nothing)
  rgb             (T, H, W, 3) uint8
  true_poses      (T, 3) float64    world (x_m, y_m, yaw_rad), info["pose"]
  est_poses       (T, 3) float64    dead-reckoned obs["pose_estimate"] (float32 in the env)
  bump            (T,) uint8        obs["bump"]: 1 if the action before collided
  noise_eta       ()   float64      odometry noise eta of the env
  image_size, fov_deg, camera_height_m, house_id, house_file, door_mode, format, version

Derived on load (not stored): the odometry increments, i.e. what the noisy
odometry reported each step, and the executed ones (from the true poses),
both (T-1, 3) (forward_m, left_m, dyaw_rad) in the frame of the pose before
the step (explorenav.slam.se2.between).

Where the file lives (frames_path_for): a rollout folder `DIR` (or its
`DIR/summary.json`) has `DIR/frames.npz`; an eval episode `.../ep007.json`
has `.../ep007.frames.npz` beside it. Every reader accepts any of: the .npz
file itself, a rollout folder, a rollout's summary.json, an eval episode JSON,
or an eval run folder holding exactly one `*.frames.npz`.
"""

from __future__ import annotations

import csv
import io
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from explorenav.camera import CameraModel
from explorenav.constants import CAMERA_FOV_DEG, CAMERA_HEIGHT_M, DEPTH_CLIP_M
from explorenav.errors import ExploreNavError
from explorenav.io import atomic_path
from explorenav.slam.se2 import between

FRAMES_FILE = "frames.npz"
FRAMES_FORMAT = "explorenav.frames"
FRAMES_VERSION = 1
NO_RETURN_MM = 0


def frames_path_for(results_path: str | Path) -> Path:
    """The frames file of the episode whose results are at `results_path` (see the module docstring)."""
    p = Path(results_path)
    if p.suffix == ".npz":
        return p
    if p.suffix == ".json":
        if p.name == "summary.json":
            return p.with_name(FRAMES_FILE)
        return p.with_name(f"{p.stem}.frames.npz")
    return p / FRAMES_FILE


def resolve_frames_path(path: str | Path) -> Path:
    """The existing frames file for `path`, or a one-line ExploreNavError saying how to get one."""
    p = Path(path)
    candidate = frames_path_for(p)
    if candidate.is_file():
        return candidate
    if not p.exists():
        raise ExploreNavError(f"{p}: no such episode file or folder")
    if p.is_dir() and not candidate.exists():
        several = sorted(p.glob("*.frames.npz"))
        if len(several) == 1:
            return several[0]
        if several:
            raise ExploreNavError(f"{p}: holds the frames of {len(several)} episodes; name one episode (e.g. {several[0].name.replace('.frames.npz', '.json')})")
    if not candidate.is_file():
        raise ExploreNavError(f"{p}: no recorded frames ({candidate.name} missing); re-run the episode with --save-frames")
    return candidate


def depth_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) float metres -> uint16 millimetres, clipped (no-return) pixels -> 0."""
    depth_m = np.asarray(depth_m, np.float64)
    valid = depth_m < DEPTH_CLIP_M - 1e-4
    mm = np.clip(np.rint(depth_m * 1000.0), 1, 65535)
    return np.where(valid, mm, NO_RETURN_MM).astype(np.uint16)


def depth_from_mm(depth_mm: np.ndarray) -> np.ndarray:
    """(H, W) uint16 millimetres -> float32 metres in the env's convention: no return = DEPTH_CLIP_M."""
    return np.where(depth_mm == NO_RETURN_MM, DEPTH_CLIP_M, depth_mm.astype(np.float32) / 1000.0).astype(np.float32)


@dataclass(frozen=True)
class Frames:
    """One recorded episode (see the module docstring for shapes, units and frames)."""

    depth_mm: np.ndarray
    rgb: np.ndarray
    true_poses: np.ndarray
    est_poses: np.ndarray
    bump: np.ndarray
    noise_eta: float
    image_size: int
    fov_deg: float
    camera_height_m: float
    house_id: str
    house_file: str  # "" when the recorder was not told
    door_mode: str

    @property
    def num_frames(self) -> int:
        return int(self.depth_mm.shape[0])

    @property
    def camera(self) -> CameraModel:
        return CameraModel(self.image_size, self.fov_deg, self.camera_height_m)

    @property
    def odometry(self) -> np.ndarray:
        """(T-1, 3) noisy odometry increments (forward_m, left_m, dyaw_rad), each in the frame of est pose t."""
        return between(self.est_poses[:-1], self.est_poses[1:])

    @property
    def executed(self) -> np.ndarray:
        """(T-1, 3) executed increments from the true poses (zero motion on a bump)."""
        return between(self.true_poses[:-1], self.true_poses[1:])

    def depth_m(self, t: int) -> np.ndarray:
        """(H, W) float32 metres of frame t in the env's convention: no return = DEPTH_CLIP_M."""
        return depth_from_mm(self.depth_mm[t])

    def poses(self, which: str) -> np.ndarray:
        """(T, 3) the "true" or "estimated" poses."""
        if which == "true":
            return self.true_poses
        if which == "estimated":
            return self.est_poses
        raise ExploreNavError(f"poses must be 'true' or 'estimated' here, got {which!r}")


class FrameRecorder:
    """Collects one episode's frames; call `add` on the reset observation and after every step.

    noise_eta: the env's noise level (the pose graph's odometry sigmas come from it);
    house_file: the house JSON, so the reconstruction can be scored against the true map.
    """

    def __init__(self, *, noise_eta: float, house_file: str | Path | None = None, door_mode: str = "open"):
        self.noise_eta = float(noise_eta)
        self.house_file = "" if house_file is None else str(house_file)
        self.door_mode = door_mode
        self.house_id = ""
        self._depth: list[np.ndarray] = []
        self._rgb: list[np.ndarray] = []
        self._true: list[tuple[float, float, float]] = []
        self._est: list[np.ndarray] = []
        self._bump: list[int] = []

    def __len__(self) -> int:
        return len(self._depth)

    def add(self, obs: dict[str, Any], info: dict[str, Any]) -> None:
        """Append one ExploreNav-v0 observation and its info (info["pose"] is the true pose)."""
        self._depth.append(depth_to_mm(obs["depth"][..., 0]))
        self._rgb.append(np.asarray(obs["rgb"], np.uint8).copy())
        self._true.append(tuple(float(v) for v in info["pose"]))
        self._est.append(np.asarray(obs["pose_estimate"], np.float64).copy())
        self._bump.append(int(obs["bump"][0] == 1))
        self.house_id = str(info["house_id"])

    def arrays(self) -> dict[str, np.ndarray]:
        """The npz entries (see the module docstring)."""
        if not self._depth:
            raise ValueError("FrameRecorder: no frames added")
        return {
            "format": np.array(FRAMES_FORMAT),
            "version": np.array(FRAMES_VERSION),
            "depth_mm": np.stack(self._depth),
            "rgb": np.stack(self._rgb),
            "true_poses": np.array(self._true, np.float64),
            "est_poses": np.stack(self._est),
            "bump": np.array(self._bump, np.uint8),
            "noise_eta": np.array(self.noise_eta),
            "image_size": np.array(self._depth[0].shape[0]),
            "fov_deg": np.array(CAMERA_FOV_DEG),
            "camera_height_m": np.array(CAMERA_HEIGHT_M),
            "house_id": np.array(self.house_id),
            "house_file": np.array(self.house_file),
            "door_mode": np.array(self.door_mode),
        }

    def save(self, path: str | Path) -> Path:
        """Write the frames atomically to `path` (a .npz file, or a folder: then `folder/frames.npz`)."""
        path = frames_path_for(path)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **self.arrays())
        return path


def load_frames(path: str | Path) -> Frames:
    """Read an episode's frames; `path` as resolve_frames_path accepts it."""
    p = resolve_frames_path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            if "format" not in z.files or str(z["format"]) != FRAMES_FORMAT:
                raise ExploreNavError(f"{p}: not an ExploreNav frames file")
            if int(z["version"]) != FRAMES_VERSION:
                raise ExploreNavError(f"{p}: frames format version {int(z['version'])}, expected {FRAMES_VERSION}; re-record with --save-frames")
            return Frames(
                depth_mm=z["depth_mm"],
                rgb=z["rgb"],
                true_poses=z["true_poses"].astype(np.float64),
                est_poses=z["est_poses"].astype(np.float64),
                bump=z["bump"],
                noise_eta=float(z["noise_eta"]),
                image_size=int(z["image_size"]),
                fov_deg=float(z["fov_deg"]),
                camera_height_m=float(z["camera_height_m"]),
                house_id=str(z["house_id"]),
                house_file=str(z["house_file"]),
                door_mode=str(z["door_mode"]),
            )
    except (zipfile.BadZipFile, ValueError, KeyError, OSError, EOFError) as err:
        raise ExploreNavError(f"{p}: unreadable frames file ({err.__class__.__name__}); re-record with --save-frames") from None


def poses_csv(poses: np.ndarray) -> str:
    """(T, 3) poses as CSV: step, x_m, y_m, yaw_rad."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("step", "x_m", "y_m", "yaw_rad"))
    for t, (x, y, yaw) in enumerate(poses):
        w.writerow((t, f"{x:.6f}", f"{y:.6f}", f"{yaw:.6f}"))
    return buf.getvalue()
