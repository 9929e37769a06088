"""Looking at demo files: summary statistics and a drawing of one demo over its house."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from explorenav.demos.schema import house_index, read_demos
from explorenav.errors import ExploreNavError
from explorenav.sim.actions import ACTION_NAMES

PERCENTILES = (5, 10, 25, 50, 75, 90, 95)


def demo_stats(file: str | Path) -> dict:
    """Count, length distribution (steps), action histogram and per-source / per-house counts of a demo file."""
    demos = read_demos(file)
    lengths = np.array([len(d) for d in demos])
    actions = Counter(a for d in demos for a in d.actions)
    total = int(lengths.sum())
    bumps = sum(1 for d in demos for p, q in zip(d.poses[:-1], d.poses[1:]) if p == q)
    return {
        "file": str(file),
        "count": len(demos),
        "steps": total,
        "length": {
            "min": int(lengths.min()),
            "median": float(np.median(lengths)),
            "mean": round(float(lengths.mean()), 2),
            "max": int(lengths.max()),
            "percentiles": {str(p): float(np.percentile(lengths, p)) for p in PERCENTILES},
            "under_100": int((lengths < 100).sum()),
        },
        "actions": {a: actions.get(a, 0) for a in ACTION_NAMES},
        "action_fractions": {a: round(actions.get(a, 0) / max(total, 1), 4) for a in ACTION_NAMES},
        "bumps": bumps,  # steps whose pose did not change: moves that bumped
        "sources": dict(sorted(Counter(d.source for d in demos).items())),
        "houses": dict(sorted(Counter(d.house_id for d in demos).items())),
    }


def draw_demo(file: str | Path, index: int, house_dir: str | Path, out_png: str | Path) -> dict:
    """Draw demo `index` (0-based, in file order) over its house's layout; returns a short summary.

    White traversable, black occupied, north up, 0.05 m per pixel (the layout
    of `houses show`); the path goes from blue (start) to red (end), the start
    is a green disc with a heading tick, the end a red disc.
    """
    from explorenav.houses.draw import layout_image, write_png
    from explorenav.houses.raster import house_raster
    from explorenav.houses.schema import load_house
    from explorenav.io import file_sha256

    demos = read_demos(file)
    if not 0 <= index < len(demos):
        raise ExploreNavError(f"{file}: no demo with index {index} (the file has {len(demos)}, indices 0-{len(demos) - 1})")
    demo = demos[index]
    houses = house_index(house_dir)
    if demo.house_id not in houses:
        raise ExploreNavError(f"{file}: demo {index} is in house {demo.house_id!r}, which is not in {house_dir}")
    path = houses[demo.house_id]
    house = load_house(path)
    changed = file_sha256(path) != demo.house_sha256
    spec = house_raster(house).spec  # the grid layout_image draws
    img = np.ascontiguousarray(np.repeat(layout_image(house)[..., None], 3, axis=2))
    xy = np.array([(p[0], p[1]) for p in demo.poses])
    row, col = spec.world_to_cell(xy[:, 0], xy[:, 1])
    pts = np.stack([col, spec.rows - 1 - row], axis=1).astype(np.int32)
    n = len(pts)
    for k in range(n - 1):
        t = k / max(n - 2, 1)
        colour = (int(255 * t), 0, int(255 * (1 - t)))  # RGB blue -> red
        cv2.line(img, tuple(map(int, pts[k])), tuple(map(int, pts[k + 1])), colour, 1, cv2.LINE_AA)
    sx, sy = map(int, pts[0])
    yaw = demo.start_pose[2]
    tip = (int(round(sx + 12 * math.cos(yaw))), int(round(sy - 12 * math.sin(yaw))))
    cv2.circle(img, (sx, sy), 5, (0, 170, 0), -1, cv2.LINE_AA)
    cv2.line(img, (sx, sy), tip, (0, 120, 0), 2, cv2.LINE_AA)
    cv2.circle(img, tuple(map(int, pts[-1])), 4, (220, 0, 0), -1, cv2.LINE_AA)
    write_png(out_png, img)
    return {"index": index, "house_id": demo.house_id, "steps": len(demo), "source": demo.source, "house_changed": changed, "out": str(out_png)}
