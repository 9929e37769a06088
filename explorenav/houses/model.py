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

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, model_validator

SCHEMA_NAME = "explorenav.house"
SCHEMA_VERSION = 1

RoomType = Literal["living_room", "kitchen", "bedroom", "bathroom", "hallway", "dining_room", "office"]
Split = Literal["train", "test", "custom"]
Vec2 = tuple[float, float]
Unit = Annotated[float, Field(ge=0.0, le=1.0)]
RGB = tuple[Unit, Unit, Unit]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Room(_Strict):
    id: int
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
    door: int
    from_m: float = Field(ge=0)
    to_m: float

    @model_validator(mode="after")
    def _ordered(self) -> "Opening":
        if self.to_m <= self.from_m:
            raise ValueError(f"opening of door {self.door} has to_m <= from_m")
        return self


class Wall(_Strict):
    id: int
    start: Vec2
    end: Vec2
    rooms: tuple[int, int]
    openings: list[Opening] = []


class Door(_Strict):
    id: int
    wall: int
    rooms: tuple[int, int]
    center: Vec2
    width_m: float = Field(gt=0)
    yaw_rad: float
    rgb: RGB


class Furniture(_Strict):
    id: int
    room: int
    category: str
    center: Vec2
    size_m: tuple[PositiveFloat, PositiveFloat, PositiveFloat]
    yaw_rad: float
    rgb: RGB


class Meta(_Strict):
    seed: int
    split: Split
    generator: str
    traversable_area_m2: float
    bounds: tuple[float, float, float, float]


class House(_Strict):
    schema_: Literal["explorenav.house"] = Field(alias="schema")
    version: int
    id: str
    meta: Meta
    wall_height_m: float = Field(gt=0)
    wall_thickness_m: float = Field(gt=0)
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
        for d in self.doors:
            if d.wall not in wall_ids:
                raise ValueError(f"door {d.id} names unknown wall {d.wall}")
        for f in self.furniture:
            if f.room not in room_ids:
                raise ValueError(f"furniture {f.id} names unknown room {f.room}")
        return self

    def to_json_dict(self) -> dict:
        return self.model_dump(mode="json", by_alias=True)
