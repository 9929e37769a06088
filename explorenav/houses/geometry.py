"""Boxes derived from a house: what collides, and what is drawn.

The simulator, the ground-truth raster and the renderer all read their
geometry from here, so collision, maps and pixels agree by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from explorenav.houses.model import House, Wall

DoorMode = Literal["open", "passable", "closed"]
DOOR_MODES: tuple[str, ...] = ("open", "passable", "closed")
DOOR_THICKNESS_M = 0.04
EXTERIOR_WALL_RGB = (0.55, 0.55, 0.55)


@dataclass(frozen=True)
class Boxes:
    """N vertical boxes standing on the floor.

    center_xy: (N, 2) m; half_xy: (N, 2) m in the box frame; yaw_rad: (N,);
    z_min_m, z_max_m: (N,); rgb: (N, 3) in [0, 1].
    """

    center_xy: np.ndarray
    half_xy: np.ndarray
    yaw_rad: np.ndarray
    z_min_m: np.ndarray
    z_max_m: np.ndarray
    rgb: np.ndarray

    @classmethod
    def from_rows(cls, rows: list[tuple]) -> "Boxes":
        """rows: (cx, cy, hx, hy, yaw, z_min, z_max, r, g, b)."""
        a = np.asarray(rows, dtype=np.float64).reshape(-1, 10)
        return cls(a[:, 0:2].copy(), a[:, 2:4].copy(), a[:, 4].copy(), a[:, 5].copy(), a[:, 6].copy(), a[:, 7:10].copy())

    def __len__(self) -> int:
        return len(self.yaw_rad)

    def concat(self, other: "Boxes") -> "Boxes":
        return Boxes(*(np.concatenate([getattr(self, f), getattr(other, f)]) for f in self.__dataclass_fields__))


def wall_frame(wall: Wall) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(start point, unit direction, length_m, yaw_rad) of a wall's centre line."""
    p0 = np.asarray(wall.start, dtype=np.float64)
    p1 = np.asarray(wall.end, dtype=np.float64)
    length = float(np.linalg.norm(p1 - p0))
    direction = (p1 - p0) / max(length, 1e-9)
    return p0, direction, length, math.atan2(direction[1], direction[0])


def solid_intervals(wall: Wall, thickness_m: float) -> list[tuple[float, float]]:
    """Solid stretches of a wall in metres along it, openings cut out.

    Stretches reaching a wall end are extended by half a thickness so that
    corners and T-junctions close without gaps.
    """
    _, _, length, _ = wall_frame(wall)
    cuts = sorted((o.from_m, o.to_m) for o in wall.openings)
    out, s = [], -thickness_m / 2
    for a, b in cuts:
        if a > s + 1e-6:
            out.append((s, a))
        s = max(s, b)
    end = length + thickness_m / 2
    if end > s + 1e-6:
        out.append((s, end))
    return out


def wall_pieces(house: House) -> list[tuple[Wall, float, float]]:
    """Every solid stretch of every wall: (wall, from_m, to_m)."""
    return [(w, a, b) for w in house.walls for a, b in solid_intervals(w, house.wall_thickness_m)]


def _wall_rows(house: House) -> list[tuple]:
    t, h = house.wall_thickness_m, house.wall_height_m
    rows = []
    for wall, a, b in wall_pieces(house):
        p0, d, _, yaw = wall_frame(wall)
        mid = p0 + d * (a + b) / 2
        rows.append((*mid, (b - a) / 2, t / 2, yaw, 0.0, h, *EXTERIOR_WALL_RGB))
    return rows


def _door_rows(house: House) -> list[tuple]:
    h = house.wall_height_m
    return [
        (*d.center, d.width_m / 2, DOOR_THICKNESS_M / 2, d.yaw_rad, 0.0, min(2.05, h), *d.rgb) for d in house.doors
    ]


def _furniture_rows(house: House) -> list[tuple]:
    return [
        (*f.center, f.size_m[0] / 2, f.size_m[1] / 2, f.yaw_rad, 0.0, f.size_m[2], *f.rgb) for f in house.furniture
    ]


def collision_boxes(house: House, door_mode: DoorMode) -> Boxes:
    """Everything the agent's body cannot pass: walls, furniture, and door panels when closed."""
    rows = _wall_rows(house) + _furniture_rows(house)
    if door_mode == "closed":
        rows += _door_rows(house)
    return Boxes.from_rows(rows)


def object_boxes(house: House, door_mode: DoorMode) -> Boxes:
    """Furniture, and door panels unless doors are open (walls are drawn face by face by the renderer)."""
    rows = _furniture_rows(house)
    if door_mode != "open":
        rows += _door_rows(house)
    return Boxes.from_rows(rows)


def rotated_house(house: House, angle_rad: float, about_xy: tuple[float, float] | None = None) -> House:
    """The same house turned on the floor by `angle_rad` (counter-clockwise) about `about_xy` (default: the
    centre of its bounds): every point, yaw and the bounds move with it; areas and colours are unchanged.

    A house turned on the floor is the same house, so an agent that builds its map from its own
    observations must explore it as it explores the upright one (tests, and the rotation check of
    docs/frontier.md).
    """
    x0, y0, x1, y1 = house.meta.bounds
    cx, cy = about_xy if about_xy is not None else ((x0 + x1) / 2, (y0 + y1) / 2)
    c, s = math.cos(angle_rad), math.sin(angle_rad)

    def turn(p) -> list[float]:
        dx, dy = p[0] - cx, p[1] - cy
        return [cx + c * dx - s * dy, cy + s * dx + c * dy]

    data = house.model_dump(by_alias=True)
    for room in data["rooms"]:
        room["polygon"] = [turn(p) for p in room["polygon"]]
    for wall in data["walls"]:
        wall["start"], wall["end"] = turn(wall["start"]), turn(wall["end"])
    for item in (*data["doors"], *data["furniture"]):
        item["center"] = turn(item["center"])
        item["yaw_rad"] = item["yaw_rad"] + angle_rad
    corners = np.array([turn(p) for p in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))])
    data["meta"]["bounds"] = (*corners.min(axis=0).tolist(), *corners.max(axis=0).tolist())
    return House.model_validate(data)


def rotated_pose(pose: tuple[float, float, float], house: House, angle_rad: float) -> tuple[float, float, float]:
    """A pose of `house` moved with `rotated_house(house, angle_rad)`."""
    x0, y0, x1, y1 = house.meta.bounds
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    dx, dy = pose[0] - cx, pose[1] - cy
    return (cx + c * dx - s * dy, cy + s * dx + c * dy, math.remainder(pose[2] + angle_rad, 2 * math.pi))


def in_some_room(house: House, x_m: float, y_m: float) -> bool:
    """Whether the point (x_m, y_m) lies inside one of the house's room polygons, or on an edge."""
    import cv2

    point = (float(x_m), float(y_m))
    return any(cv2.pointPolygonTest(np.asarray(room.polygon, np.float32).reshape(-1, 1, 2), point, False) >= 0 for room in house.rooms)
