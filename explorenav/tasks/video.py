"""An episode as a video: the agent's RGB view beside its own map, its path and the coverage so far.

`VideoRecorder` is a StepRecorder (explorenav.tasks.rollout.run_episode): it
gets every observation and writes one frame each as H.264 (yuv420p, which
browsers play), through the ffmpeg that the imageio-ffmpeg wheel carries; opencv
draws the frames. The file appears only when the episode is done (written beside
it under a temporary name, then renamed).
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
CAPTION_SCALES = (0.5, 0.45, 0.4, 0.35)  # font scales tried, largest first, for a caption to fit its panel
CAPTION_MARGIN_PX = 6


class VideoRecorder:
    """Writes `path` (.mp4): each frame is the RGB view (left) and the agent's map (right), north up,
    with the estimated path, the agent's position and heading, the step and the true coverage."""

    def __init__(self, env: ExploreNavEnv, path: str | Path, label: str, fps: int = FPS):
        self.env, self.path, self.label, self.fps = env, Path(path), label, fps
        self.tmp = self.path.with_name(f".{self.path.stem}.partial-{os.getpid()}.mp4")
        self.ffmpeg = _imageio_ffmpeg()  # before the episode: a missing package is a one-line error, not a lost run
        self.writer = None  # imageio_ffmpeg's frame generator, from the first frame on
        self.path_xy: list[tuple[float, float]] = []
        self.step = 0

    def add(self, obs: dict, info: dict) -> None:
        x, y, yaw = (float(v) for v in obs["pose_estimate"])
        self.path_xy.append((x, y))
        view, map_ = self._view(obs["rgb"]), self._map(x, y, yaw)
        _caption(view, self.label)
        _caption(map_, f"step {self.step}  coverage {info['true_coverage_m2']:.1f} m2")
        frame = np.concatenate([view, map_], axis=1)
        if self.writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = _h264_writer(self.ffmpeg, self.tmp, frame.shape[1], frame.shape[0], self.fps)
        self.writer.send(np.ascontiguousarray(frame[..., ::-1]))  # BGR (opencv) to RGB
        self.step += 1

    def _view(self, rgb: np.ndarray) -> np.ndarray:
        view = cv2.resize(np.asarray(rgb, np.uint8), (PANEL_PX, PANEL_PX), interpolation=cv2.INTER_NEAREST)
        return cv2.cvtColor(view, cv2.COLOR_RGB2BGR)

    def _map(self, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
        labels, spec = self.env.map_view("agent")
        img = cv2.cvtColor(np.ascontiguousarray(topdown_rgb(labels)), cv2.COLOR_RGB2BGR)
        scale = PANEL_PX / img.shape[0]
        width = 2 * max(1, round(img.shape[1] * scale / 2))  # even: H.264 in yuv420p needs even sizes
        img = cv2.resize(img, (width, PANEL_PX), interpolation=cv2.INTER_AREA)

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
            self.writer.close()
            os.replace(self.tmp, self.path)

    def discard(self) -> None:
        if self.writer is not None:
            try:
                self.writer.close()
            except Exception:  # noqa: BLE001 - the episode failed already; its partial file goes either way
                pass
        self.tmp.unlink(missing_ok=True)


def _imageio_ffmpeg():
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ExploreNavError("--video needs the imageio-ffmpeg package (pip install imageio-ffmpeg)") from None
    return imageio_ffmpeg


def _h264_writer(imageio_ffmpeg, path: Path, width: int, height: int, fps: int):
    """A started imageio_ffmpeg generator writing H.264 frames (RGB uint8) to `path`."""
    writer = imageio_ffmpeg.write_frames(str(path), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                                         quality=None, macro_block_size=2, ffmpeg_log_level="error",
                                         output_params=["-crf", "23", "-movflags", "+faststart"])  # fmt: skip
    writer.send(None)  # start ffmpeg
    return writer


def _caption(panel: np.ndarray, text: str) -> None:
    """Write `text` in the top left of `panel` on a light box, in the largest of CAPTION_SCALES that fits the
    panel's width; cut short with '..' where even the smallest does not."""
    room = panel.shape[1] - 2 * CAPTION_MARGIN_PX
    fits = lambda t, k: cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, k, 1)[0][0] <= room  # noqa: E731
    scale = next((k for k in CAPTION_SCALES if fits(text, k)), CAPTION_SCALES[-1])
    while not fits(text, scale) and len(text) > 3:
        text = text[:-3] + ".."
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = CAPTION_MARGIN_PX, CAPTION_MARGIN_PX + h
    cv2.rectangle(panel, (x - 3, y - h - 3), (x + w + 3, y + base + 2), (245, 245, 245), -1)
    cv2.putText(panel, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, TEXT_BGR, 1, cv2.LINE_AA)
