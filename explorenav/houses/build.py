"""Assemble a House from axis-aligned room rectangles.

Generators and tests describe a plan as rectangles; this module derives the
shared walls, cuts door openings and fills in the metadata, so every house
file is built the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from explorenav.houses.raster import house_raster
from explorenav.houses.schema import SCHEMA_NAME, SCHEMA_VERSION, Door, Furniture, House, Meta, Opening, Room, Wall

DOOR_WIDTH_M = 0.9
DEFAULT_DOOR_RGB = (0.55, 0.35, 0.2)


@dataclass
class RoomRect:
    id: int
    type: str
    x0: float
    y0: float
    x1: float
    y1: float
    floor_rgb: tuple[float, float, float]
    wall_rgb: tuple[float, float, float]

    def polygon(self) -> list[tuple[float, float]]:
        return [(self.x0, self.y0), (self.x1, self.y0), (self.x1, self.y1), (self.x0, self.y1)]


@dataclass
class WallDraft:
    start: tuple[float, float]
    end: tuple[float, float]
    rooms: tuple[int, int]  # (left of start→end, right), -1 outside
    openings: list[tuple[int, float, float]] = field(default_factory=list)  # (door id, from_m, to_m)

    @property
    def length_m(self) -> float:
        return math.dist(self.start, self.end)


def _r(v: float) -> float:
    return round(v, 4)


def walls_from_rects(rects: list[RoomRect]) -> list[WallDraft]:
    """Centre-line walls of a rectilinear plan; a wall between two rooms is emitted once."""
    # line key -> list of (a, b, left_room, right_room) along the line's direction (+x or +y)
    lines: dict[tuple[str, float], list[tuple[float, float, int, int]]] = {}
    for r in rects:
        lines.setdefault(("h", _r(r.y0)), []).append((r.x0, r.x1, r.id, -1))  # room above = left of +x
        lines.setdefault(("h", _r(r.y1)), []).append((r.x0, r.x1, -1, r.id))
        lines.setdefault(("v", _r(r.x0)), []).append((r.y0, r.y1, -1, r.id))  # room at +x = right of +y
        lines.setdefault(("v", _r(r.x1)), []).append((r.y0, r.y1, r.id, -1))
    walls: list[WallDraft] = []
    for (axis, coord), spans in sorted(lines.items()):
        cuts = sorted({_r(v) for a, b, _, _ in spans for v in (a, b)})
        run: list[float] | None = None
        run_rooms: tuple[int, int] | None = None
        for a, b in zip(cuts[:-1], cuts[1:]):
            mid = (a + b) / 2
            left = max((lr for s0, s1, lr, _ in spans if s0 < mid < s1 and lr >= 0), default=-1)
            right = max((rr for s0, s1, _, rr in spans if s0 < mid < s1 and rr >= 0), default=-1)
            rooms = (left, right) if (left >= 0 or right >= 0) else None
            if run is not None and rooms == run_rooms and math.isclose(run[1], a):
                run[1] = b
                continue
            if run is not None:
                walls.append(_draft(axis, coord, run, run_rooms))
            run, run_rooms = ([a, b], rooms) if rooms else (None, None)
        if run is not None:
            walls.append(_draft(axis, coord, run, run_rooms))
    return walls


def _draft(axis: str, coord: float, run: list[float], rooms: tuple[int, int]) -> WallDraft:
    if axis == "h":
        return WallDraft((run[0], coord), (run[1], coord), rooms)
    return WallDraft((coord, run[0]), (coord, run[1]), rooms)


def add_door(walls: list[WallDraft], wall_index: int, along_m: float, door_id: int, width_m: float = DOOR_WIDTH_M) -> None:
    """Cut a door opening centred `along_m` metres from the wall's start."""
    walls[wall_index].openings.append((door_id, along_m - width_m / 2, along_m + width_m / 2))


def _mm(v: float) -> float:
    """Metres rounded to the millimetre."""
    return round(float(v), 3)


def _mm2(p) -> tuple[float, float]:
    return (_mm(p[0]), _mm(p[1]))


def _mm3(c) -> tuple[float, float, float]:
    return tuple(round(float(x), 3) for x in c)


def _walls_and_doors(walls: list[WallDraft], door_rgb: tuple[float, float, float]) -> tuple[list[Wall], list[Door]]:
    """The house's walls, with their openings, and a door in each opening (by door id), to the millimetre."""
    wall_objs, door_objs = [], []
    for wid, w in enumerate(walls):
        d = ((w.end[0] - w.start[0]) / w.length_m, (w.end[1] - w.start[1]) / w.length_m)
        ops = []
        for door_id, a, b in sorted(w.openings, key=lambda o: o[1]):
            ops.append(Opening(door=door_id, from_m=_mm(a), to_m=_mm(b)))
            s = (a + b) / 2
            door_objs.append(
                Door(
                    id=door_id,
                    wall=wid,
                    rooms=w.rooms,
                    center=_mm2((w.start[0] + d[0] * s, w.start[1] + d[1] * s)),
                    width_m=_mm(b - a),
                    yaw_rad=_mm(math.atan2(d[1], d[0])),
                    rgb=_mm3(door_rgb),
                )
            )
        wall_objs.append(Wall(id=wid, start=_mm2(w.start), end=_mm2(w.end), rooms=w.rooms, openings=ops))
    door_objs.sort(key=lambda d: d.id)
    return wall_objs, door_objs


def assemble_house(
    house_id: str,
    seed: int,
    split: str,
    generator: str,
    rooms: list[RoomRect],
    walls: list[WallDraft],
    furniture: list[dict],
    wall_height_m: float = 2.5,
    wall_thickness_m: float = 0.1,
    door_rgb: tuple[float, float, float] = DEFAULT_DOOR_RGB,
) -> House:
    """Build and validate a House; coordinates are rounded to the millimetre so files are stable."""
    wall_objs, door_objs = _walls_and_doors(walls, door_rgb)
    room_objs = [
        Room(id=r.id, type=r.type, polygon=[_mm2(p) for p in r.polygon()], floor_rgb=_mm3(r.floor_rgb), wall_rgb=_mm3(r.wall_rgb))
        for r in rooms
    ]

    furn_objs = [
        Furniture(
            id=i,
            room=f["room"],
            category=f["category"],
            center=_mm2(f["center"]),
            size_m=_mm3(f["size_m"]),
            yaw_rad=_mm(f["yaw_rad"]),
            rgb=_mm3(f["rgb"]),
        )
        for i, f in enumerate(furniture)
    ]
    xs = [p[0] for r in rooms for p in r.polygon()]
    ys = [p[1] for r in rooms for p in r.polygon()]
    bounds = (_mm(min(xs)), _mm(min(ys)), _mm(max(xs)), _mm(max(ys)))

    def build(area: float) -> House:
        return House(
            schema=SCHEMA_NAME,
            version=SCHEMA_VERSION,
            id=house_id,
            meta=Meta(seed=seed, split=split, generator=generator, traversable_area_m2=area, bounds=bounds),
            wall_height_m=wall_height_m,
            wall_thickness_m=wall_thickness_m,
            rooms=room_objs,
            walls=wall_objs,
            doors=door_objs,
            furniture=furn_objs,
        )

    draft = build(0.0)
    return build(round(house_raster(draft).traversable_area_m2(), 2))
