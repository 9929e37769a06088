"""Furniture for the rooms of a generated house (step 5 of explorenav.houses.generate).

Each room type has a program of pieces (_ROOM_FURNITURE; hallways get a shoe
rack or a plant per started 8 m). A piece has a semantic colour per category
(FURNITURE_RGB) and a nominal size (FURNITURE_SIZE_M) jittered by SIZE_JITTER;
it stands flush against a wall, beside or in front of an earlier piece, or
free in the interior. A placement is kept only if it stays inside the room,
out of the door clearance squares (door_clearance_rects), clear of the other
pieces, and every door of the room stays reachable by the agent's body
(_Reachability); each piece gets _PLACEMENT_TRIES random placements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from explorenav.constants import AGENT_RADIUS_M, MAP_RES_M
from explorenav.houses.build import RoomRect, WallDraft
from explorenav.houses.layout import WALL_THICKNESS_M, Box

DOOR_CLEARANCE_M = 1.0  # side of the furniture-free square on each side of a door
_ANCHOR_DEPTH_M = 0.3  # a door's reachability probe sits this far inside the room

SIZE_JITTER = 0.10
_WALL_GAP_M = 0.02  # between a flush piece and the wall surface
_PIECE_GAP_M = 0.03  # between two pieces
_FREE_WALL_MARGIN_M = 0.7  # a free-standing piece keeps this walkway to every wall
_SEALED_MARGIN_M2 = 0.05  # reachable area a piece may cut off beyond its own inflated footprint
_PLACEMENT_TRIES = 12

# Semantic colours: a category always has this rgb, in every house.
FURNITURE_RGB: dict[str, tuple[float, float, float]] = {
    "bed": (0.85, 0.20, 0.25),  # red
    "wardrobe": (0.45, 0.25, 0.10),  # dark brown
    "nightstand": (0.95, 0.60, 0.10),  # orange
    "desk": (0.20, 0.35, 0.85),  # blue
    "sofa": (0.15, 0.60, 0.30),  # green
    "armchair": (0.60, 0.85, 0.20),  # lime
    "coffee_table": (0.80, 0.55, 0.85),  # lavender
    "tv_stand": (0.10, 0.10, 0.10),  # black
    "bookshelf": (0.55, 0.15, 0.55),  # purple
    "counter": (0.00, 0.55, 0.55),  # teal
    "fridge": (0.30, 0.80, 0.95),  # cyan
    "kitchen_table": (0.90, 0.40, 0.60),  # pink
    "dining_table": (0.50, 0.05, 0.05),  # maroon
    "cabinet": (0.70, 0.70, 0.10),  # olive
    "bathtub": (0.10, 0.20, 0.45),  # navy
    "toilet": (1.00, 1.00, 1.00),  # white
    "sink": (0.40, 0.40, 0.90),  # periwinkle
    "office_chair": (0.95, 0.30, 0.05),  # vermilion
    "shoe_rack": (0.35, 0.50, 0.10),  # moss
    "plant": (0.05, 0.40, 0.10),  # dark green
}

# Nominal box sizes (x, y, height) in the piece's own frame; against a wall
# the piece's x runs along the wall, unless it stands "across" (see below).
FURNITURE_SIZE_M: dict[str, tuple[float, float, float]] = {
    "bed": (2.0, 1.6, 0.55),
    "wardrobe": (1.2, 0.6, 2.0),
    "nightstand": (0.5, 0.45, 0.55),
    "desk": (1.2, 0.6, 0.75),
    "sofa": (2.1, 0.9, 0.85),
    "armchair": (0.85, 0.85, 0.9),
    "coffee_table": (1.1, 0.6, 0.45),
    "tv_stand": (1.6, 0.45, 0.6),
    "bookshelf": (0.9, 0.35, 1.8),
    "counter": (2.4, 0.6, 0.9),
    "fridge": (0.7, 0.7, 1.8),
    "kitchen_table": (1.2, 0.8, 0.75),
    "dining_table": (1.8, 0.9, 0.75),
    "cabinet": (1.2, 0.45, 1.0),
    "bathtub": (1.7, 0.75, 0.6),
    "toilet": (0.45, 0.7, 0.75),
    "sink": (0.6, 0.5, 0.85),
    "office_chair": (0.6, 0.6, 1.0),
    "shoe_rack": (0.8, 0.35, 0.5),
    "plant": (0.4, 0.4, 1.2),
}
_ACROSS_WALL = ("bed",)  # head against the wall: the piece's x points into the room

# What each room type holds, in placement order: (category, how, probability).
# how: "wall" flush against a random wall; "beside:<c>" flush next to the last
# <c>; "front:<c>" in front of the last <c>; "free" anywhere in the interior
# away from walls; "center" near the room centre.
_ROOM_FURNITURE: dict[str, tuple[tuple[str, str, float], ...]] = {
    "bedroom": (
        ("bed", "wall", 1.0),
        ("nightstand", "beside:bed", 0.8),
        ("nightstand", "beside:bed", 0.4),
        ("wardrobe", "wall", 0.8),
        ("desk", "wall", 0.35),
    ),
    "living_room": (
        ("sofa", "wall", 1.0),
        ("coffee_table", "front:sofa", 0.9),
        ("tv_stand", "wall", 0.8),
        ("armchair", "wall", 0.6),
        ("armchair", "wall", 0.3),
        ("bookshelf", "wall", 0.6),
    ),
    "kitchen": (("counter", "wall", 1.0), ("fridge", "wall", 1.0), ("kitchen_table", "free", 0.6)),
    "dining_room": (("dining_table", "center", 1.0), ("cabinet", "wall", 0.8)),
    "bathroom": (("bathtub", "wall", 0.7), ("toilet", "wall", 1.0), ("sink", "wall", 1.0)),
    "office": (("desk", "wall", 1.0), ("office_chair", "front:desk", 0.9), ("bookshelf", "wall", 0.8)),
}  # hallways: a shoe rack or a plant against a wall per started 8 m of length, see _room_program
_FRONT_GAP_M = {"coffee_table": 0.45, "office_chair": 0.1}  # from the piece it faces
_HALLWAY_PIECE_SPACING_M = 8.0

# Yaw that turns a piece's +y towards the room when it stands against that wall.
_FRONT_YAW_RAD = {"S": 0.0, "N": math.pi, "W": -math.pi / 2, "E": math.pi / 2}
_INWARD = {"S": (0.0, 1.0), "N": (0.0, -1.0), "W": (1.0, 0.0), "E": (-1.0, 0.0)}


def door_clearance_rects(center: tuple[float, float], yaw_rad: float) -> list[tuple[float, float, float, float]]:
    """The two furniture-free squares (xmin, ymin, xmax, ymax), metres, on either side of a door.

    Each is DOOR_CLEARANCE_M on a side, centred on the door along its wall and
    reaching DOOR_CLEARANCE_M from the wall centre line; doors lie on axis-aligned
    walls, so `yaw_rad` is a multiple of pi/2.
    """
    cx, cy = center
    h = DOOR_CLEARANCE_M / 2
    if abs(math.sin(yaw_rad)) < 0.5:  # wall along x
        return [(cx - h, cy - DOOR_CLEARANCE_M, cx + h, cy), (cx - h, cy, cx + h, cy + DOOR_CLEARANCE_M)]
    return [(cx - DOOR_CLEARANCE_M, cy - h, cx, cy + h), (cx, cy - h, cx + DOOR_CLEARANCE_M, cy + h)]


# --- placement --------------------------------------------------------------


class _Reachability:
    """Cells of one room where the agent's centre fits, kept connected as pieces are added.

    Conservative against `house_raster(...).reachable()`: a cell fits only if
    its centre is farther than the agent radius from the wall surfaces and from
    every piece's box, so if the door probes stay in one component here, the
    house raster connects them too. Cells lie on the house raster's grid.
    """

    def __init__(self, interior: Box, anchors_xy: list[tuple[float, float]]):
        res, r = MAP_RES_M, AGENT_RADIUS_M + 1e-6
        self.xs = (np.arange(math.floor(interior.x0 / res), math.ceil(interior.x1 / res)) + 0.5) * res
        self.ys = (np.arange(math.floor(interior.y0 / res), math.ceil(interior.y1 / res)) + 0.5) * res
        in_x = (self.xs > interior.x0 + r) & (self.xs < interior.x1 - r)
        in_y = (self.ys > interior.y0 + r) & (self.ys < interior.y1 - r)
        self.fits = in_y[:, None] & in_x[None, :]
        self.anchors = [(int(np.abs(self.ys - y).argmin()), int(np.abs(self.xs - x).argmin())) for x, y in anchors_xy]
        labels, _ = ndimage.label(self.fits)
        self.component = labels == labels[self.anchors[0]]

    def try_add(self, box: Box) -> bool:
        """Block the cells the box keeps the agent out of, unless that disconnects a door or seals a pocket."""
        r = AGENT_RADIUS_M + 1e-6
        bx = (self.xs >= box.x0 - r) & (self.xs <= box.x1 + r)
        by = (self.ys >= box.y0 - r) & (self.ys <= box.y1 + r)
        blocked = by[:, None] & bx[None, :]
        fits = self.fits & ~blocked
        labels, _ = ndimage.label(fits)
        ids = {int(labels[a]) for a in self.anchors}
        if len(ids) != 1 or 0 in ids:
            return False
        component = labels == ids.pop()
        sealed_m2 = float((self.component & ~blocked & ~component).sum()) * MAP_RES_M**2
        if sealed_m2 > _SEALED_MARGIN_M2:
            return False
        self.fits, self.component = fits, component
        return True


@dataclass(frozen=True)
class _Piece:
    category: str
    center: tuple[float, float]
    box: Box  # world footprint
    size_m: tuple[float, float, float]
    yaw_rad: float
    side: str | None  # the wall it stands against, None when free-standing


def _jittered_size(rng: np.random.Generator, category: str) -> tuple[float, float, float]:
    """The nominal size with each side scaled within +-SIZE_JITTER, in millimetres as the file stores it."""
    base = np.asarray(FURNITURE_SIZE_M[category])
    return tuple(round(float(v), 3) for v in base * rng.uniform(1 - SIZE_JITTER, 1 + SIZE_JITTER, 3))


def _piece(category: str, center: tuple[float, float], size_m, yaw_rad: float, side: str | None) -> _Piece:
    """A piece whose yaw is a multiple of pi/2; the centre is rounded as the house file will store it."""
    cx, cy = round(center[0], 3), round(center[1], 3)
    quarter = abs(math.sin(yaw_rad)) > 0.5
    hx, hy = (size_m[1] / 2, size_m[0] / 2) if quarter else (size_m[0] / 2, size_m[1] / 2)
    box = Box(cx - hx, cy - hy, cx + hx, cy + hy)
    return _Piece(category, (cx, cy), box, size_m, math.remainder(yaw_rad, 2 * math.pi), side)


def _against_wall(
    rng: np.random.Generator, interior: Box, category: str, size_m, side: str, along_m: float | None = None
) -> _Piece | None:
    """A piece flush against one wall of the interior, at `along_m` (its centre) or at random."""
    across = category in _ACROSS_WALL
    length_m, depth_m = (size_m[1], size_m[0]) if across else (size_m[0], size_m[1])
    yaw = _FRONT_YAW_RAD[side] + (math.pi / 2 if across else 0.0)
    g = _WALL_GAP_M
    horizontal = side in ("S", "N")
    lo, hi = (interior.x0, interior.x1) if horizontal else (interior.y0, interior.y1)
    d_lo, d_hi = (interior.y0, interior.y1) if horizontal else (interior.x0, interior.x1)
    if length_m + 2 * g > hi - lo or depth_m + 2 * g > d_hi - d_lo:
        return None
    if along_m is None:
        along_m = rng.uniform(lo + g + length_m / 2, hi - g - length_m / 2)
    depth_c = d_lo + g + depth_m / 2 if side in ("S", "W") else d_hi - g - depth_m / 2
    center = (along_m, depth_c) if horizontal else (depth_c, along_m)
    return _piece(category, center, size_m, yaw, side)


def _candidate(
    rng: np.random.Generator, interior: Box, category: str, how: str, placed: list[_Piece]
) -> _Piece | None:
    """One random placement of a new piece of `category` as `how` says (see _ROOM_FURNITURE); None if it cannot fit."""
    size_m = _jittered_size(rng, category)
    if how == "wall":
        return _against_wall(rng, interior, category, size_m, str(rng.choice(list(_FRONT_YAW_RAD))))
    if how in ("free", "center"):
        # Long side along the room's long side, mostly.
        quarter = (interior.height_m > interior.width_m) != (rng.random() < 0.2)
        half_x, half_y = (size_m[1] / 2, size_m[0] / 2) if quarter else (size_m[0] / 2, size_m[1] / 2)
        m = _FREE_WALL_MARGIN_M
        if interior.width_m < 2 * (half_x + m) or interior.height_m < 2 * (half_y + m):
            return None
        if how == "free":
            cx = rng.uniform(interior.x0 + m + half_x, interior.x1 - m - half_x)
            cy = rng.uniform(interior.y0 + m + half_y, interior.y1 - m - half_y)
        else:
            cx, cy = interior.center
            cx += rng.uniform(-1, 1) * min(0.3, interior.width_m / 2 - m - half_x)
            cy += rng.uniform(-1, 1) * min(0.3, interior.height_m / 2 - m - half_y)
        return _piece(category, (cx, cy), size_m, math.pi / 2 if quarter else 0.0, None)
    relation, target_category = how.split(":")
    target = next((p for p in reversed(placed) if p.category == target_category), None)
    if target is None or target.side is None:
        return None
    if relation == "beside":
        horizontal = target.side in ("S", "N")
        t_lo, t_hi = (target.box.x0, target.box.x1) if horizontal else (target.box.y0, target.box.y1)
        half_len = size_m[0] / 2
        along_m = t_hi + _PIECE_GAP_M + half_len + 0.01 if rng.random() < 0.5 else t_lo - _PIECE_GAP_M - half_len - 0.01
        return _against_wall(rng, interior, category, size_m, target.side, along_m)
    # "front": on the target's inward normal, facing the same way.
    nx, ny = _INWARD[target.side]
    t_depth = target.box.height_m if target.side in ("S", "N") else target.box.width_m
    offset_m = t_depth / 2 + _FRONT_GAP_M[category] + size_m[1] / 2
    tx, ty = target.box.center
    return _piece(category, (tx + nx * offset_m, ty + ny * offset_m), size_m, _FRONT_YAW_RAD[target.side], None)


def _room_program(rng: np.random.Generator, room_type: str, rect: Box) -> list[tuple[str, str]]:
    """The (category, how) pieces this room will try to hold, in order."""
    if room_type == "hallway":
        n = 1 + int(max(rect.width_m, rect.height_m) // _HALLWAY_PIECE_SPACING_M)
        return [(str(rng.choice(["shoe_rack", "plant"])), "wall") for _ in range(n)]
    return [(c, how) for c, how, p in _ROOM_FURNITURE[room_type] if rng.random() < p]


def _furnish_room(
    rng: np.random.Generator, room: RoomRect, doors: list[tuple[tuple[float, float], float]], budget: int
) -> list[dict]:
    """Furniture dicts for one room, at most `budget`; doors are (centre, yaw_rad) of the doors in its walls."""
    rect = Box(room.x0, room.y0, room.x1, room.y1)
    interior = rect.inset(WALL_THICKNESS_M / 2)
    keep_out = [Box(*c) for center, yaw in doors for c in door_clearance_rects(center, yaw)]
    anchors = []
    for (cx, cy), yaw in doors:  # a probe just inside the room in front of each door
        rx, ry = rect.center
        if abs(math.sin(yaw)) < 0.5:
            anchors.append((cx, cy + math.copysign(_ANCHOR_DEPTH_M, ry - cy)))
        else:
            anchors.append((cx + math.copysign(_ANCHOR_DEPTH_M, rx - cx), cy))
    reach = _Reachability(interior, anchors)
    inside = interior.inset(_WALL_GAP_M / 2)  # slack for the rounding of yaw in the house file
    placed: list[_Piece] = []
    for category, how in _room_program(rng, room.type, rect):
        if len(placed) >= budget:
            break
        for _ in range(_PLACEMENT_TRIES):
            p = _candidate(rng, interior, category, how, placed)
            if p is None:
                continue
            if not inside.contains(p.box) or any(p.box.overlaps(k) for k in keep_out):
                continue
            if any(p.box.overlaps(q.box, _PIECE_GAP_M) for q in placed) or not reach.try_add(p.box):
                continue
            placed.append(p)
            break
    return [
        {
            "room": room.id,
            "category": p.category,
            "center": p.center,
            "size_m": p.size_m,
            "yaw_rad": p.yaw_rad,
            "rgb": FURNITURE_RGB[p.category],
        }
        for p in placed
    ]


def furnish_rooms(rng: np.random.Generator, rooms: list[RoomRect], walls: list[WallDraft], budget: int) -> list[dict]:
    """Furniture dicts for every room in order, at most `budget` in all; the doors are the openings in `walls`."""
    doors_of_room: list[list[tuple[tuple[float, float], float]]] = [[] for _ in rooms]
    for w in walls:
        yaw = math.atan2(w.end[1] - w.start[1], w.end[0] - w.start[0])
        for _, a, b in w.openings:
            s = (a + b) / 2 / w.length_m
            center = (w.start[0] + (w.end[0] - w.start[0]) * s, w.start[1] + (w.end[1] - w.start[1]) * s)
            for rid in w.rooms:
                doors_of_room[rid].append((center, yaw))
    furniture: list[dict] = []
    for room in rooms:
        furniture += _furnish_room(rng, room, doors_of_room[room.id], budget - len(furniture))
    return furniture
