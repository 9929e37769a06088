"""Top-down drawings of houses and maps (the paper's appendix layouts: white traversable, black occupied)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from explorenav.errors import ExploreNavError
from explorenav.houses.raster import house_raster
from explorenav.houses.schema import House
from explorenav.io import write_bytes_atomic


def layout_image(house: House) -> np.ndarray:
    """(H, W) uint8 top-down layout at 0.05 m/px, north up: 255 traversable, 0 occupied."""
    return np.flipud(house_raster(house).free.astype(np.uint8) * 255)


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB (H, W, 3) or grey (H, W) uint8 image atomically."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ExploreNavError(f"{path}: output must be a .png file")
    bgr = image[..., ::-1] if image.ndim == 3 else image
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(bgr))
    if not ok:
        raise ExploreNavError(f"{path}: PNG encoding failed")
    write_bytes_atomic(path, buf.tobytes())
