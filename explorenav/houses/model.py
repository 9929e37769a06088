"""The house file format, version 1 (JSON, one house per file), as typed models.

Coordinates are metres in a right-handed world frame: x east, y north, z up;
yaw is radians counter-clockwise from +x. Walls are centre-line segments of
thickness `wall_thickness_m`; `rooms[0]` of a wall is the room on the left of
start→end, `rooms[1]` the one on the right (-1 means outside the house).
Openings are intervals along the wall in metres from `start`. Room polygons
follow wall centre lines, counter-clockwise.

    {
      "schema": "explorenav.house", "version": 1, "id": "train_000",
      "meta": {"seed": 123, "split": "train", "generator": "...",
               "traversable_area_m2": 287.1, "bounds": [xmin, ymin, xmax, ymax]},
      "wall_height_m": 2.5, "wall_thickness_m": 0.1,
      "rooms": [{"id": 0, "type": "living_room", "polygon": [[x, y], ...],
                 "floor_rgb": [r, g, b], "wall_rgb": [r, g, b]}],
      "walls": [{"id": 0, "start": [x, y], "end": [x, y], "rooms": [0, -1],
                 "openings": [{"door": 0, "from_m": 1.2, "to_m": 2.1}]}],
      "doors": [{"id": 0, "wall": 0, "rooms": [0, 1], "center": [x, y],
                 "width_m": 0.9, "yaw_rad": 0.0, "rgb": [r, g, b]}],
      "furniture": [{"id": 0, "room": 0, "category": "sofa", "center": [x, y],
                     "size_m": [sx, sy, sz], "yaw_rad": 0.0, "rgb": [r, g, b]}]
    }

Colours are floats in [0, 1]. Furniture stands on the floor; `size_m` is the
full box size (x and y in the piece's own frame before `yaw_rad`, z height).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, Strict, model_validator

from explorenav.io import safe_name

SCHEMA_NAME = "explorenav.house"
SCHEMA_VERSION = 1
MAX_SIDE_M = 500.0  # the bounds of a house may span at most this (the generator's are about 25 m): its raster stays small

RoomType = Literal["living_room", "kitchen", "bedroom", "bathroom", "hallway", "dining_room", "office"]
Split = Literal["train", "test", "custom"]
# Strict: a number written as a string ("0") or a boolean is an error, not read as 0.0, or true as id 1
Num = Annotated[float, Strict()]
Id = Annotated[int, Strict()]
Vec2 = tuple[Num, Num]
Unit = Annotated[float, Strict(), Field(ge=0.0, le=1.0)]
PositiveNum = Annotated[float, Strict(), Field(gt=0)]
RGB = tuple[Unit, Unit, Unit]
HouseId = Annotated[str, AfterValidator(lambda v: safe_name(v, "house id"))]  # results files are named after it


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Room(_Strict):
    id: Id
    type: RoomType
    polygon: list[Vec2] = Field(min_length=3)
    floor_rgb: RGB
    wall_rgb: RGB

    @model_validator(mode="after")
    def _convex_quadrilateral(self) -> "Room":
        """The renderer draws a floor as one quad: 4 corners, convex, counter-clockwise or not."""
        if len(self.polygon) != 4:
            raise ValueError(f"room {self.id}: a room polygon must have 4 corners (a convex quadrilateral), got {len(self.polygon)}")
        crosses = []
        for i in range(4):
            (ax, ay), (bx, by), (cx, cy) = self.polygon[i], self.polygon[(i + 1) % 4], self.polygon[(i + 2) % 4]
            crosses.append((bx - ax) * (cy - by) - (by - ay) * (cx - bx))
        if not (all(c > 1e-9 for c in crosses) or all(c < -1e-9 for c in crosses)):
            raise ValueError(f"room {self.id}: polygon {self.polygon} is self-intersecting, concave or degenerate")
        return self


class Opening(_Strict):
    door: Id
    from_m: Num = Field(ge=0)
    to_m: Num

    @model_validator(mode="after")
    def _ordered(self) -> "Opening":
        if self.to_m <= self.from_m:
            raise ValueError(f"opening of door {self.door} has to_m <= from_m")
        return self


class Wall(_Strict):
    id: Id
    start: Vec2
    end: Vec2
    rooms: tuple[Id, Id]
    openings: list[Opening] = []


class Door(_Strict):
    id: Id
    wall: Id
    rooms: tuple[Id, Id]
    center: Vec2
    width_m: PositiveNum
    yaw_rad: Num
    rgb: RGB


class Furniture(_Strict):
    id: Id
    room: Id
    category: str
    center: Vec2
    size_m: tuple[PositiveNum, PositiveNum, PositiveNum]
    yaw_rad: Num
    rgb: RGB


class Meta(_Strict):
    seed: Id
    split: Split
    generator: str
    traversable_area_m2: Num
    bounds: tuple[Num, Num, Num, Num]

    @model_validator(mode="after")
    def _bounds_ordered_and_bounded(self) -> "Meta":
        x0, y0, x1, y1 = self.bounds
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f"bounds {list(self.bounds)} are not [xmin, ymin, xmax, ymax] with min < max")
        if max(x1 - x0, y1 - y0) > MAX_SIDE_M:
            raise ValueError(f"bounds {list(self.bounds)} span more than {MAX_SIDE_M:g} m")
        return self


class House(_Strict):
    schema_: Literal["explorenav.house"] = Field(alias="schema")
    version: Id
    id: HouseId
    meta: Meta
    wall_height_m: PositiveNum
    wall_thickness_m: PositiveNum
    rooms: list[Room] = Field(min_length=1)
    walls: list[Wall]
    doors: list[Door]
    furniture: list[Furniture]

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @model_validator(mode="after")
    def _references(self) -> "House":
        room_ids = {r.id for r in self.rooms}
        wall_ids = {w.id for w in self.walls}
        door_ids = {d.id for d in self.doors}
        for w in self.walls:
            for rid in w.rooms:
                if rid != -1 and rid not in room_ids:
                    raise ValueError(f"wall {w.id} names unknown room {rid}")
            length = math.dist(w.start, w.end)
            if length < 1e-6:
                raise ValueError(f"wall {w.id} has zero length (start = end = {w.start})")
            for o in w.openings:
                if o.door not in door_ids:
                    raise ValueError(f"wall {w.id} has an opening for unknown door {o.door}")
                if o.to_m > length + 1e-6:
                    raise ValueError(f"wall {w.id}: the opening of door {o.door} ends at {o.to_m} m, past the wall's length {length:.3f} m")
            spans = sorted((o.from_m, o.to_m) for o in w.openings)
            for (_, end), (start, _) in zip(spans, spans[1:]):
                if start < end - 1e-6:
                    raise ValueError(f"wall {w.id} has overlapping openings (at {start} m)")
        walls = {w.id: w for w in self.walls}
        for d in self.doors:
            if d.wall not in wall_ids:
                raise ValueError(f"door {d.id} names unknown wall {d.wall}")
            off = _distance_to_segment(d.center, walls[d.wall].start, walls[d.wall].end)
            if off > self.wall_thickness_m:
                raise ValueError(f"door {d.id}: its centre {list(d.center)} is {off:.2f} m from its wall {d.wall}, not on it")
        for f in self.furniture:
            if f.room not in room_ids:
                raise ValueError(f"furniture {f.id} names unknown room {f.room}")
        self._inside_bounds()
        return self

    def _inside_bounds(self) -> None:
        """Every point of the house lies within meta.bounds (with a wall's thickness to spare): a wall end at
        1e12 m would otherwise be rastered, or a door drawn far from every room."""
        x0, y0, x1, y1 = self.meta.bounds
        slack = self.wall_thickness_m
        points = [(f"room {r.id}", p) for r in self.rooms for p in r.polygon]
        points += [(f"wall {w.id}", p) for w in self.walls for p in (w.start, w.end)]
        points += [(f"door {d.id}", d.center) for d in self.doors] + [(f"furniture {f.id}", f.center) for f in self.furniture]
        for name, (x, y) in points:
            if not (x0 - slack <= x <= x1 + slack and y0 - slack <= y <= y1 + slack):
                raise ValueError(f"{name}: point {[x, y]} lies outside the house's bounds {list(self.meta.bounds)}")

    def to_json_dict(self) -> dict:
        return self.model_dump(mode="json", by_alias=True)


def _distance_to_segment(p: Vec2, a: Vec2, b: Vec2) -> float:
    """Metres from point p to the segment a-b."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = min(1.0, max(0.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)))
    return math.dist(p, (ax + t * dx, ay + t * dy))
