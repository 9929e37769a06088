"""Localising goal images among the images of an exploration (paper §4.4, top plots of its Fig. 6).

The experience set is the exploration trajectory: every pose of the episode
(1501 for 1500 steps) with the RGB view there. Views are rendered at the
feature extractor's resolution from the recorded true poses (rendering is
deterministic, so this is the same as keeping a camera stream at that size;
the policy itself saw 80x80). A goal image is the RGB view at the goal pose.
Both are embedded; the estimate of the goal's location is the position of
the experience image most similar to it (cosine similarity), top-1; top-5
succeeds if any of the 5 most similar is within the threshold. Errors are
planar distances between positions (yaw is not scored).

Feature extractors (FEATURES):
- "resnet18-imagenet": the paper's: pooled 512-d features of ResNet-18 with
  torchvision's ImageNet weights (a file the user gives; never downloaded),
  224x224 input, ImageNet normalisation.
- "colour-layout" (the offline default): a fixed descriptor, the 64x64 view
  area-averaged to 8x8 cells in CIE Lab, with the image's mean L removed; it
  keeps what this simulator's images carry (per-room colours of walls and
  floors, furniture colours, and where the floor/wall boundary sits, which
  encodes distance).
- "resnet18-random": the same ResNet-18 with a fixed random initialisation
  (seed 0), 128x128 input: fixed random features (Burda et al. 2018).

Why colour-layout, chosen on training houses only (`explorenav eval --task localization --split
train --houses 5 --features F`, or the study's `localization_train/` jobs; training houses 0-4 x 50
goals, 1500-step explorations; results/localization_train/): top-1 success at 1 m / 2 m was, for frontier_tuned,
colour-layout 0.176 / 0.312 and random ResNet-18 0.180 / 0.344; for straight 0.072 / 0.156 and
0.076 / 0.172. The random ResNet is ahead by 0.4-3.2 points, within the noise of 250 goals
(a standard error of about 2.4 points at 0.18); it took 222-236 s to render and embed the 5
houses' views against 18.4 s for colour-layout, which needs no weights. So colour-layout stays the
default, and `--features resnet18-random` is there when the cost is acceptable. (An earlier
comparison made on test houses 0-4 is not used.)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from explorenav.errors import ExploreNavError

TOP_K = 5
THRESHOLDS_M = tuple(round(0.1 * i, 1) for i in range(51))  # 0 to 5 m
DEFAULT_FEATURES = "colour-layout"
FEATURES = ("colour-layout", "resnet18-imagenet", "resnet18-random")


class FeatureExtractor(Protocol):
    name: str
    image_size: int

    def embed(self, images: np.ndarray) -> np.ndarray:
        """(N, S, S, 3) uint8 RGB at image_size -> (N, D) float32 with unit rows."""


def _unit_rows(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float32)
    return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-8)


class ColourLayout:
    """Area-averaged grid x grid CIE Lab thumbnail, mean lightness removed, channels weighted; see the module docstring."""

    def __init__(self, grid: int = 8, image_size: int = 64, chroma_weight: float = 1.0, remove_mean: bool = True):
        self.grid, self.image_size = grid, image_size
        self.chroma_weight, self.remove_mean = chroma_weight, remove_mean
        self.name = "colour-layout"

    def embed(self, images: np.ndarray) -> np.ndarray:
        images = np.asarray(images, dtype=np.uint8)
        out = np.empty((len(images), self.grid * self.grid * 3), np.float32)
        for i, img in enumerate(images):
            small = cv2.resize(img, (self.grid, self.grid), interpolation=cv2.INTER_AREA)
            lab = cv2.cvtColor(small.astype(np.float32) / 255.0, cv2.COLOR_RGB2LAB)  # L in [0, 100], a/b ~ [-128, 127]
            if self.remove_mean:
                lab[..., 0] -= lab[..., 0].mean()  # lighting level is not a place
            lab[..., 1:] *= self.chroma_weight
            out[i] = lab.ravel()
        return _unit_rows(out)


class ResNetFeatures:
    """Pooled 512-d ResNet-18 features (explorenav.learn.resnet) of ImageNet-normalised images."""

    def __init__(self, name: str, image_size: int, weights: str | Path | None = None, threads: int | None = None, batch: int = 64):
        import torch

        from explorenav.learn.resnet import load_imagenet_weights, resnet18

        if threads is not None:
            torch.set_num_threads(threads)
        torch.manual_seed(0)
        self.model = resnet18()
        if weights is not None:
            load_imagenet_weights(self.model, weights)
        self.model.eval()
        self.name, self.image_size, self.batch = name, image_size, batch

    def embed(self, images: np.ndarray) -> np.ndarray:
        import torch

        from explorenav.learn.resnet import imagenet_normalize

        feats = []
        with torch.inference_mode():
            for i in range(0, len(images), self.batch):
                x = torch.from_numpy(np.ascontiguousarray(images[i : i + self.batch]))
                feats.append(self.model.features(imagenet_normalize(x)).numpy())
        return _unit_rows(np.concatenate(feats) if feats else np.zeros((0, 512), np.float32))


def check_features(name: str, weights: str | Path | None) -> None:
    """One-line errors for an unknown extractor or missing ImageNet weights, before any work starts."""
    if name not in FEATURES:
        raise ExploreNavError(f"unknown features {name!r} (known: {', '.join(FEATURES)})")
    if name == "resnet18-imagenet":
        if weights is None:
            raise ExploreNavError(
                "features resnet18-imagenet need ImageNet weights: pass --weights PATH to a torchvision resnet18 state dict "
                "(e.g. resnet18-f37072fd.pth); ExploreNav never downloads them"
            )
        if not Path(weights).is_file():
            raise ExploreNavError(f"ImageNet weights {weights}: no such file (a torchvision resnet18 state dict is needed)")
    elif weights is not None:
        raise ExploreNavError(f"--weights applies to features resnet18-imagenet only, not {name!r}")


def make_extractor(name: str, weights: str | Path | None = None, threads: int | None = None) -> FeatureExtractor:
    check_features(name, weights)
    if name == "colour-layout":
        return ColourLayout()
    if name == "resnet18-imagenet":
        return ResNetFeatures(name, 224, weights, threads)
    return ResNetFeatures(name, 128, None, threads)


# -- matching and scoring -------------------------------------------------------------------------
def nearest_neighbours(query: np.ndarray, database: np.ndarray, k: int = TOP_K) -> tuple[np.ndarray, np.ndarray]:
    """(Q, k) indices into `database` of the most cosine-similar rows, best first, and their similarities.

    Rows are normalised here, so any non-zero features work. Ties keep the lower index.
    """
    q, db = _unit_rows(query), _unit_rows(database)
    if len(db) == 0:
        raise ValueError("empty experience set")
    k = min(k, len(db))
    sim = q @ db.T
    idx = np.argsort(-sim, axis=1, kind="stable")[:, :k]
    return idx, np.take_along_axis(sim, idx, axis=1)


def localization_errors(goal_xy: np.ndarray, database_xy: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(Q, k) planar distance from each goal to the position of each of its k matches."""
    goal_xy, database_xy = np.asarray(goal_xy, float), np.asarray(database_xy, float)
    return np.linalg.norm(database_xy[idx] - goal_xy[:, None, :], axis=2)


def success_curve(errors_m, thresholds_m=THRESHOLDS_M) -> list[float]:
    """Fraction of errors <= each threshold."""
    e = np.asarray(errors_m, float)
    if e.size == 0:
        return [math.nan for _ in thresholds_m]
    return [float(np.mean(e <= t + 1e-9)) for t in thresholds_m]


def render_views(house, door_mode: str, size: int, poses) -> np.ndarray:
    """(N, size, size, 3) uint8 RGB views at (x, y, yaw) poses."""
    from explorenav.camera import CameraModel
    from explorenav.sim.scene import Scene

    scene = Scene(house, door_mode, CameraModel(size))
    try:
        return np.stack([scene.render(*map(float, p))[0] for p in poses]) if len(poses) else np.zeros((0, size, size, 3), np.uint8)
    finally:
        scene.close()


def localize(extractor: FeatureExtractor, experience_images, experience_xy, goal_images, goal_xy, k: int = TOP_K) -> dict:
    """Match goal images against the experience set: per goal its top-k indices, similarities and errors."""
    idx, sim = nearest_neighbours(extractor.embed(goal_images), extractor.embed(experience_images), k)
    err = localization_errors(goal_xy, experience_xy, idx)
    return {"index": idx, "similarity": sim, "errors_m": err, "error_top1_m": err[:, 0], "error_topk_m": err.min(axis=1)}
