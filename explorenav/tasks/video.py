"""An episode as a video: the agent's RGB view beside its own map, its path and the coverage so far.

`VideoRecorder` is a StepRecorder (explorenav.tasks.rollout.run_episode): it
gets every observation and writes one frame each, with opencv (offline, the
mp4v codec of opencv-python-headless). The file appears only when the episode
is done (written beside it under a temporary name, then renamed).
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from explorenav.env.explore_env import ExploreNavEnv
from explorenav.errors import ExploreNavError
from explorenav.mapping.egocentric import topdown_rgb

PANEL_PX = 360  # height of both panels
FPS = 10
PATH_BGR = (40, 40, 220)
AGENT_BGR = (0, 140, 255)
TEXT_BGR = (30, 30, 30)


class VideoRecorder:
    """Writes `path` (.mp4): each frame is the RGB view (left) and the agent's map (right), north up,
    with the estimated path, the agent's position and heading, the step and the true coverage."""

    def __init__(self, env: ExploreNavEnv, path: str | Path, label: str, fps: int = FPS):
        self.env, self.path, self.label, self.fps = env, Path(path), label, fps
        self.tmp = self.path.with_name(f".{self.path.stem}.partial-{os.getpid()}.mp4")
        self.writer: cv2.VideoWriter | None = None
        self.path_xy: list[tuple[float, float]] = []
        self.step = 0

    def add(self, obs: dict, info: dict) -> None:
        x, y, yaw = (float(v) for v in obs["pose_estimate"])
        self.path_xy.append((x, y))
        frame = np.concatenate([self._view(obs["rgb"]), self._map(x, y, yaw)], axis=1)
        text = f"{self.label}  step {self.step}  coverage {info['true_coverage_m2']:.1f} m2"
        cv2.putText(frame, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, TEXT_BGR, 1, cv2.LINE_AA)
        if self.writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (frame.shape[1], frame.shape[0]))
            if not self.writer.isOpened():
                raise ExploreNavError(f"--video {self.path}: opencv cannot write mp4 here (no mp4v encoder)")
        self.writer.write(frame)
        self.step += 1

    def _view(self, rgb: np.ndarray) -> np.ndarray:
        view = cv2.resize(np.asarray(rgb, np.uint8), (PANEL_PX, PANEL_PX), interpolation=cv2.INTER_NEAREST)
        return cv2.cvtColor(view, cv2.COLOR_RGB2BGR)

    def _map(self, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
        labels, spec = self.env.map_view("agent")
        img = cv2.cvtColor(np.ascontiguousarray(topdown_rgb(labels)), cv2.COLOR_RGB2BGR)
        scale = PANEL_PX / img.shape[0]
        img = cv2.resize(img, (max(1, round(img.shape[1] * scale)), PANEL_PX), interpolation=cv2.INTER_AREA)

        def px(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
            col = (xs - spec.origin_x_m) / spec.res_m * scale
            row = (spec.rows - (ys - spec.origin_y_m) / spec.res_m) * scale
            return np.stack([col, row], axis=1).round().astype(np.int32)

        xy = np.array(self.path_xy)
        cv2.polylines(img, [px(xy[:, 0], xy[:, 1])], False, PATH_BGR, 1, cv2.LINE_AA)
        (cx, cy), = px(np.array([x_m]), np.array([y_m]))
        tip = px(np.array([x_m + 0.6 * np.cos(yaw_rad)]), np.array([y_m + 0.6 * np.sin(yaw_rad)]))[0]
        cv2.circle(img, (int(cx), int(cy)), 4, AGENT_BGR, -1, cv2.LINE_AA)
        cv2.line(img, (int(cx), int(cy)), (int(tip[0]), int(tip[1])), AGENT_BGR, 2, cv2.LINE_AA)
        return img

    def close(self) -> None:
        """Finish the file and put it in place."""
        if self.writer is not None:
            self.writer.release()
            os.replace(self.tmp, self.path)

    def discard(self) -> None:
        if self.writer is not None:
            self.writer.release()
        self.tmp.unlink(missing_ok=True)
