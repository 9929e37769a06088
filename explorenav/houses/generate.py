"""Procedural apartments for the train and test splits (generator "explorenav-bsp-v1").

A house is drawn in five steps, all from one numpy Generator seeded by the
house's own seed, so the same (split, index, base_seed) always gives the same
file:

1. Footprint: a rectangle, or an L or T made by dropping corner cells of a
   coarse guillotine (BSP) grid; its area is chosen so that the traversable
   area lands near a per-house target drawn for the split (see
   `target_area_m2`).
2. Rooms: larger houses get one hallway strip through their largest block;
   every block is then split by recursive binary space partition into rooms
   (sides >= 2 m, aspect <= 3, hallways excepted).
3. Types: the largest room is the living room, the kitchen sits next to it,
   the smallest rooms are bathrooms, then a dining room, offices, bedrooms.
   Each type has its own floor and wall colour with a small per-house jitter.
4. Doors: a random spanning tree of the room adjacency graph plus ~20% extra
   edges, one 0.9 m door per edge; there are no exterior doors.
5. Furniture by room type, mostly flush against walls, never in the 1 m door
   clearance squares, and kept only while every door of the room stays
   reachable by the agent's body.

All lengths are metres, areas square metres, angles radians; the plan's
bounding box has its minimum corner at the origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.special import ndtri

from explorenav.constants import AGENT_RADIUS_M, MAP_RES_M
from explorenav.errors import ExploreNavError
from explorenav.houses.build import DOOR_WIDTH_M, RoomRect, WallDraft, add_door, assemble_house, walls_from_rects
from explorenav.houses.schema import House

SPLITS = ("train", "test")
GENERATOR = "explorenav-bsp-v1"
_SPLIT_CODE = {"train": 1, "test": 2}

# Per-house target traversable areas (the paper's 20 train houses average
# 289.7 m^2, 20 test houses 327.9 m^2, spread roughly 100-600 m^2).
PAPER_MEAN_AREA_M2 = {"train": 289.7, "test": 327.9}
AREA_STD_M2 = 110.0
AREA_RANGE_M2 = (100.0, 600.0)
AREA_STRATA = 20  # each block of 20 consecutive indices holds one house per quantile stratum
AREA_TOLERANCE = 0.03  # relative miss of the target that triggers one rescaled regeneration
_FREE_FRACTION = 0.80  # typical traversable / footprint area, walls and furniture removed
_AREA_STREAM = 0xA12EA  # tags the area-permutation seed so it never equals a house seed

MAX_HOUSE_SIDE_M = 38.0  # the paper's coarse map spans 40 m
MAX_GEOMETRY_PIECES = 250  # walls + furniture, bounds rendering cost
WALL_THICKNESS_M = 0.1
WALL_HEIGHT_M = 2.5
PLAN_GRID_M = 0.05  # every wall lies on this grid, which the house raster's cells share

MIN_ROOM_SIDE_M = 2.0
MAX_ROOM_ASPECT = 3.0
_BATHROOM_MAX_M2 = 11.0
_SMALL_CUT_PROB = 0.4  # chance that a split cuts a bathroom-sized room off one end
_MIN_BLOCK_SIDE_M = 4.5
_SHAPED_MIN_FOOTPRINT_M2 = 150.0  # smaller houses are plain rectangles
_MIN_ROOMS = 3
HALLWAY_WIDTH_RANGE_M = (1.2, 1.8)
_HALLWAY_MIN_FOOTPRINT_M2 = 160.0
_HALLWAY_PROB = 0.75
_HALLWAY_SIDE_MIN_M = 2.5  # rooms on each side of the hallway are at least this deep
_LAYOUT_TRIES = 30

DOOR_END_MARGIN_M = 0.3  # door opening to wall end
DOOR_CLEARANCE_M = 1.0  # side of the furniture-free square on each side of a door
_DOOR_MIN_WALL_M = DOOR_WIDTH_M + 2 * DOOR_END_MARGIN_M
EXTRA_DOOR_FRACTION = 0.2
_ANCHOR_DEPTH_M = 0.3  # a door's reachability probe sits this far inside the room

COLOUR_JITTER = 0.04
SIZE_JITTER = 0.10
_WALL_GAP_M = 0.02  # between a flush piece and the wall surface
_PIECE_GAP_M = 0.03  # between two pieces
_FREE_WALL_MARGIN_M = 0.7  # a free-standing piece keeps this walkway to every wall
_SEALED_MARGIN_M2 = 0.05  # reachable area a piece may cut off beyond its own inflated footprint
_PLACEMENT_TRIES = 12

# (floor_rgb, wall_rgb) per room type; floors are far enough apart that the
# per-house jitter never makes two types look alike.
ROOM_RGB: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "living_room": ((0.62, 0.45, 0.30), (0.93, 0.88, 0.76)),  # oak, cream
    "kitchen": ((0.78, 0.78, 0.72), (0.96, 0.92, 0.62)),  # stone, pale yellow
    "dining_room": ((0.50, 0.30, 0.22), (0.94, 0.76, 0.60)),  # walnut, apricot
    "bedroom": ((0.48, 0.54, 0.66), (0.72, 0.82, 0.94)),  # blue carpet, pale blue
    "bathroom": ((0.86, 0.92, 0.95), (0.58, 0.84, 0.80)),  # ice tile, aqua
    "office": ((0.38, 0.44, 0.38), (0.76, 0.88, 0.70)),  # grey-green, pale green
    "hallway": ((0.70, 0.64, 0.56), (0.84, 0.78, 0.88)),  # beige, lilac
}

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


@dataclass(frozen=True)
class _Box:
    """An axis-aligned rectangle, metres."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width_m(self) -> float:
        return self.x1 - self.x0

    @property
    def height_m(self) -> float:
        return self.y1 - self.y0

    @property
    def area_m2(self) -> float:
        return self.width_m * self.height_m

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)

    def inset(self, d_m: float) -> "_Box":
        return _Box(self.x0 + d_m, self.y0 + d_m, self.x1 - d_m, self.y1 - d_m)

    def overlaps(self, other: "_Box", gap_m: float = 0.0) -> bool:
        """True when the two rectangles come closer than gap_m (touching counts as apart when gap_m is 0)."""
        return (
            self.x0 < other.x1 + gap_m
            and other.x0 < self.x1 + gap_m
            and self.y0 < other.y1 + gap_m
            and other.y0 < self.y1 + gap_m
        )

    def contains(self, other: "_Box") -> bool:
        return self.x0 <= other.x0 and self.y0 <= other.y0 and other.x1 <= self.x1 and other.y1 <= self.y1

    def transposed(self) -> "_Box":
        return _Box(self.y0, self.x0, self.y1, self.x1)


def _snap(v_m: float) -> float:
    """Round to the plan grid; the extra round() keeps e.g. 0.15 from printing as 0.15000000000000002."""
    return round(round(v_m / PLAN_GRID_M) * PLAN_GRID_M, 4)


# --- seeds and target areas -------------------------------------------------


def _split_code(split: str) -> int:
    if split not in _SPLIT_CODE:
        raise ExploreNavError(f"unknown house split {split!r} (choose from {', '.join(SPLITS)})")
    return _SPLIT_CODE[split]


def house_seed(split: str, base_seed: int, index: int) -> int:
    """The integer seed of one house; train and test seeds come from different streams."""
    return int(np.random.SeedSequence([base_seed, _split_code(split), index]).generate_state(1)[0])


def target_area_m2(split: str, index: int, base_seed: int = 0) -> float:
    """The traversable area, m^2, that house `index` of `split` is generated for.

    Each block of AREA_STRATA consecutive indices takes the mid-quantiles of a
    log-normal with the split's paper mean and AREA_STD_M2, rescaled so the
    block averages exactly that mean, clipped to AREA_RANGE_M2, in an order
    shuffled by a seed of (base_seed, split, block).
    """
    code = _split_code(split)
    mean_m2 = PAPER_MEAN_AREA_M2[split]
    sigma2 = math.log1p((AREA_STD_M2 / mean_m2) ** 2)
    quantiles = (np.arange(AREA_STRATA) + 0.5) / AREA_STRATA
    areas_m2 = np.exp(math.log(mean_m2) - sigma2 / 2 + math.sqrt(sigma2) * ndtri(quantiles))
    areas_m2 = np.clip(areas_m2 * mean_m2 / areas_m2.mean(), *AREA_RANGE_M2)
    block, k = divmod(index, AREA_STRATA)
    order_rng = np.random.default_rng(np.random.SeedSequence([base_seed, code, block, _AREA_STREAM]))
    return float(areas_m2[order_rng.permutation(AREA_STRATA)[k]])


# --- plan: footprint, hallway, rooms ----------------------------------------


def _shaped_footprint(rng: np.random.Generator, footprint_m2: float, shape: str) -> list[_Box] | None:
    """Rectangles tiling a "rect", "L" or "T" footprint of about footprint_m2; None if a part comes out too thin."""
    aspect = rng.uniform(1.0, 1.6)
    if shape == "rect":
        xcuts, ycuts, dropped = [0.0, 1.0], [0.0, 1.0], []
    elif shape == "L":  # one corner cell of a 2 x 2 grid dropped
        xcuts, ycuts = [0.0, rng.uniform(0.35, 0.65), 1.0], [0.0, rng.uniform(0.35, 0.65), 1.0]
        dropped = [(int(rng.integers(2)), int(rng.integers(2)))]
    else:  # a T: both outer cells of one row of a 3 x 2 grid dropped
        xcuts = [0.0, rng.uniform(0.22, 0.38), rng.uniform(0.62, 0.78), 1.0]
        ycuts = [0.0, rng.uniform(0.4, 0.6), 1.0]
        row = int(rng.integers(2))
        dropped = [(0, row), (2, row)]
    cells = [(i, j) for i in range(len(xcuts) - 1) for j in range(len(ycuts) - 1) if (i, j) not in dropped]
    kept = sum((xcuts[i + 1] - xcuts[i]) * (ycuts[j + 1] - ycuts[j]) for i, j in cells)
    if kept < 0.6:  # a sprawling shape would need too large a bounding box
        return None
    bbox_m2 = footprint_m2 / kept
    width_m = min(math.sqrt(bbox_m2 * aspect), MAX_HOUSE_SIDE_M)
    height_m = min(bbox_m2 / width_m, MAX_HOUSE_SIDE_M)
    xs = [_snap(c * width_m) for c in xcuts]
    ys = [_snap(c * height_m) for c in ycuts]
    blocks = [_Box(xs[i], ys[j], xs[i + 1], ys[j + 1]) for i, j in cells]
    if min(min(b.width_m, b.height_m) for b in blocks) < _MIN_BLOCK_SIDE_M:
        return None
    if rng.random() < 0.5:  # houses are as often tall as wide
        blocks = [b.transposed() for b in blocks]
    return blocks


def _footprint_blocks(rng: np.random.Generator, footprint_m2: float) -> list[_Box]:
    """Rectangles tiling a rectangular, L- or T-shaped footprint of about footprint_m2."""
    for _ in range(_LAYOUT_TRIES):
        shape = "rect"
        if footprint_m2 >= _SHAPED_MIN_FOOTPRINT_M2:
            shape = str(rng.choice(["rect", "L", "T"], p=[0.35, 0.4, 0.25]))
        blocks = _shaped_footprint(rng, footprint_m2, shape)
        if blocks is not None:
            return blocks
    return _shaped_footprint(rng, footprint_m2, "rect")  # never too thin: sides are >= 8 m for 100 m^2


def _carve_hallway(rng: np.random.Generator, blocks: list[_Box]) -> tuple[list[_Box], _Box | None]:
    """Cut a hallway strip along the long axis of the largest block, if it is deep enough."""
    big = max(range(len(blocks)), key=lambda i: blocks[i].area_m2)
    b = blocks[big]
    width_m = _snap(rng.uniform(*HALLWAY_WIDTH_RANGE_M))
    along_x = b.width_m >= b.height_m
    depth_m = b.height_m if along_x else b.width_m
    if depth_m < width_m + 2 * _HALLWAY_SIDE_MIN_M:
        return blocks, None
    offset_m = _snap(rng.uniform(_HALLWAY_SIDE_MIN_M, depth_m - width_m - _HALLWAY_SIDE_MIN_M))
    if along_x:
        y_a, y_b = _snap(b.y0 + offset_m), _snap(b.y0 + offset_m + width_m)
        parts = [_Box(b.x0, b.y0, b.x1, y_a), _Box(b.x0, y_b, b.x1, b.y1)]
        hall = _Box(b.x0, y_a, b.x1, y_b)
    else:
        x_a, x_b = _snap(b.x0 + offset_m), _snap(b.x0 + offset_m + width_m)
        parts = [_Box(b.x0, b.y0, x_a, b.y1), _Box(x_b, b.y0, b.x1, b.y1)]
        hall = _Box(x_a, b.y0, x_b, b.y1)
    return blocks[:big] + parts + blocks[big + 1 :], hall


def _split_rooms(rng: np.random.Generator, block: _Box, max_room_m2: float) -> list[_Box]:
    """Recursive binary space partition of one block into room rectangles."""
    leaves, stack = [], [block]
    while stack:
        r = stack.pop()
        long_m, short_m = max(r.width_m, r.height_m), min(r.width_m, r.height_m)
        must = r.area_m2 > max_room_m2 or long_m > MAX_ROOM_ASPECT * short_m
        # Mid-sized rooms split at random, so room areas spread instead of all nearing the maximum.
        want = rng.random() < 0.4 * (r.area_m2 - 14.0) / (max_room_m2 - 14.0)
        if long_m < 2 * MIN_ROOM_SIDE_M or not (must or want):
            leaves.append(r)
            continue
        cut_x = r.width_m >= r.height_m  # cutting across the long side keeps rooms compact
        if short_m >= 2 * MIN_ROOM_SIDE_M and long_m < 1.25 * short_m and rng.random() < 0.3:
            cut_x = not cut_x
        length_m, other_m = (r.width_m, r.height_m) if cut_x else (r.height_m, r.width_m)
        if other_m * MIN_ROOM_SIDE_M <= _BATHROOM_MAX_M2 and rng.random() < _SMALL_CUT_PROB:
            d_m = rng.uniform(MIN_ROOM_SIDE_M, min(length_m - MIN_ROOM_SIDE_M, _BATHROOM_MAX_M2 / other_m))
            cut_m = d_m if rng.random() < 0.5 else length_m - d_m
        else:
            cut_m = rng.uniform(max(MIN_ROOM_SIDE_M, 0.3 * length_m), min(length_m - MIN_ROOM_SIDE_M, 0.7 * length_m))
        lo = r.x0 if cut_x else r.y0
        c = min(max(_snap(lo + cut_m), _snap(lo + MIN_ROOM_SIDE_M)), _snap(lo + length_m - MIN_ROOM_SIDE_M))
        if cut_x:
            stack += [_Box(r.x0, r.y0, c, r.y1), _Box(c, r.y0, r.x1, r.y1)]
        else:
            stack += [_Box(r.x0, r.y0, r.x1, c), _Box(r.x0, c, r.x1, r.y1)]
    return leaves


@dataclass
class _Plan:
    rects: list[_Box]
    hallway: int | None  # index into rects
    walls: list[WallDraft]
    door_walls: dict[tuple[int, int], int]  # room pair (low id first) -> the longest wall a door fits in


def _door_walls(walls: list[WallDraft]) -> dict[tuple[int, int], int]:
    """For each pair of rooms sharing a wall a door fits in (_DOOR_MIN_WALL_M), the longest such wall."""
    best: dict[tuple[int, int], int] = {}
    for i, w in enumerate(walls):
        a, b = w.rooms
        if a < 0 or b < 0 or w.length_m < _DOOR_MIN_WALL_M - 1e-9:
            continue
        pair = (min(a, b), max(a, b))
        if pair not in best or w.length_m > walls[best[pair]].length_m:
            best[pair] = i
    return best


class _UnionFind:
    def __init__(self, n: int):
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, a: int, b: int) -> bool:
        """Join the sets of a and b; False when they were already one."""
        ra, rb = self.find(a), self.find(b)
        self.parent[ra] = rb
        return ra != rb


def _connected(n: int, pairs) -> bool:
    """Whether the n rooms form one component under the given pairs."""
    sets = _UnionFind(n)
    return n - sum(sets.union(a, b) for a, b in pairs) == 1


def _layout(rng: np.random.Generator, footprint_m2: float) -> _Plan:
    """Room rectangles whose door-wide shared walls connect them all."""
    # Big houses get bigger rooms, which keeps walls + furniture within MAX_GEOMETRY_PIECES.
    max_room_m2 = float(np.clip(rng.uniform(28.0, 36.0) * math.sqrt(footprint_m2 / 300.0), 26.0, 44.0))
    for _ in range(_LAYOUT_TRIES):
        blocks = _footprint_blocks(rng, footprint_m2)
        hall = None
        if footprint_m2 >= _HALLWAY_MIN_FOOTPRINT_M2 and rng.random() < _HALLWAY_PROB:
            blocks, hall = _carve_hallway(rng, blocks)
        leaves = [r for b in blocks for r in _split_rooms(rng, b, max_room_m2)]
        rects = sorted(leaves + ([hall] if hall is not None else []), key=lambda r: (r.y0, r.x0))
        if len(rects) < _MIN_ROOMS:
            continue
        probe = [RoomRect(i, "bedroom", r.x0, r.y0, r.x1, r.y1, (0, 0, 0), (0, 0, 0)) for i, r in enumerate(rects)]
        walls = walls_from_rects(probe)
        door_walls = _door_walls(walls)
        if _connected(len(rects), door_walls):
            return _Plan(rects, rects.index(hall) if hall is not None else None, walls, door_walls)
    raise RuntimeError(f"no connected layout for a {footprint_m2:.0f} m^2 footprint in {_LAYOUT_TRIES} tries")


# --- room types and doors ---------------------------------------------------


def _assign_types(rng: np.random.Generator, plan: _Plan) -> list[str]:
    """A room type per rectangle: living room largest, kitchen beside it, smallest rooms bathrooms."""
    n = len(plan.rects)
    area = [r.area_m2 for r in plan.rects]
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for a, b in plan.door_walls:
        neighbours[a].append(b)
        neighbours[b].append(a)
    types: list[str | None] = [None] * n
    if plan.hallway is not None:
        types[plan.hallway] = "hallway"

    def free(ids) -> list[int]:
        return [i for i in ids if types[i] is None]

    living = max(free(range(n)), key=lambda i: (area[i], -i))
    types[living] = "living_room"
    kitchen_target_m2 = rng.uniform(9.0, 16.0)
    near = [i for i in free(neighbours[living]) if area[i] >= 6.0] or [i for i in free(range(n)) if area[i] >= 6.0]
    if near:
        kitchen = min(near, key=lambda i: (abs(area[i] - kitchen_target_m2), i))
        types[kitchen] = "kitchen"
        near_food = free(neighbours[living] + neighbours[kitchen])
    else:
        near_food = free(neighbours[living])
    by_area = sorted(free(range(n)), key=lambda i: (area[i], i))
    n_bath = 1 + (len(by_area) - 1) // 6
    # The smallest rooms, as long as they are bathroom-sized; every house gets one.
    for i in by_area[:1] + [i for i in by_area[1:n_bath] if area[i] <= _BATHROOM_MAX_M2]:
        types[i] = "bathroom"
    dining = [i for i in free(near_food) if area[i] >= 8.0]
    if dining and len(free(range(n))) >= 3 and rng.random() < 0.7:
        types[int(rng.choice(dining))] = "dining_room"
    offices, max_offices = 0, max(2, n // 8)
    for i in free(range(n)):
        if area[i] < 6.0:  # too small to sleep in
            types[i] = "bathroom"
        elif offices < max_offices and rng.random() < 0.25:
            types[i] = "office"
            offices += 1
        else:
            types[i] = "bedroom"
    return types


def _door_bias(type_a: str, type_b: str) -> float:
    """Lower sorts earlier into the spanning tree: hallways become hubs, the kitchen opens
    onto the living and dining rooms, bathrooms stay leaves."""
    room_bias = {"hallway": -1.0, "living_room": -0.3, "bathroom": 1.0}
    food = {"living_room", "kitchen", "dining_room"}
    pair_bias = -2.0 if type_a != type_b and {type_a, type_b} <= food else 0.0
    return room_bias.get(type_a, 0.0) + room_bias.get(type_b, 0.0) + pair_bias


def _door_edges(rng: np.random.Generator, plan: _Plan, types: list[str]) -> list[tuple[int, int]]:
    """Room pairs that get a door: a random spanning tree plus ~EXTRA_DOOR_FRACTION more."""
    pairs = sorted(plan.door_walls)
    keys = [rng.random() + _door_bias(types[a], types[b]) for a, b in pairs]
    sets = _UnionFind(len(plan.rects))
    tree, others = [], []
    for k in np.argsort(keys, kind="stable"):
        a, b = pairs[k]
        if sets.union(a, b):
            tree.append(pairs[k])
        elif "bathroom" not in (types[a], types[b]):
            others.append(pairs[k])
    n_extra = min(len(others), round(EXTRA_DOOR_FRACTION * len(tree)))
    extra = [others[k] for k in sorted(rng.permutation(len(others))[:n_extra])]
    return tree + extra


def _cut_doors(rng: np.random.Generator, plan: _Plan, edges: list[tuple[int, int]]) -> None:
    """One door per room pair, uniformly along its wall and DOOR_END_MARGIN_M clear of the wall's ends."""
    for door_id, pair in enumerate(edges):
        wi = plan.door_walls[pair]
        lo = DOOR_END_MARGIN_M + DOOR_WIDTH_M / 2
        hi = max(lo, plan.walls[wi].length_m - lo)  # equal on a wall of exactly the minimum length
        along_m = round(rng.uniform(lo, hi), 2)
        add_door(plan.walls, wi, along_m, door_id)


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


# --- furniture --------------------------------------------------------------


class _Reachability:
    """Cells of one room where the agent's centre fits, kept connected as pieces are added.

    Conservative against `house_raster(...).reachable()`: a cell fits only if
    its centre is farther than the agent radius from the wall surfaces and from
    every piece's box, so if the door probes stay in one component here, the
    house raster connects them too. Cells lie on the house raster's grid.
    """

    def __init__(self, interior: _Box, anchors_xy: list[tuple[float, float]]):
        res, r = MAP_RES_M, AGENT_RADIUS_M + 1e-6
        self.xs = (np.arange(math.floor(interior.x0 / res), math.ceil(interior.x1 / res)) + 0.5) * res
        self.ys = (np.arange(math.floor(interior.y0 / res), math.ceil(interior.y1 / res)) + 0.5) * res
        in_x = (self.xs > interior.x0 + r) & (self.xs < interior.x1 - r)
        in_y = (self.ys > interior.y0 + r) & (self.ys < interior.y1 - r)
        self.fits = in_y[:, None] & in_x[None, :]
        self.anchors = [(int(np.abs(self.ys - y).argmin()), int(np.abs(self.xs - x).argmin())) for x, y in anchors_xy]
        labels, _ = ndimage.label(self.fits)
        self.component = labels == labels[self.anchors[0]]

    def try_add(self, box: _Box) -> bool:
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
    box: _Box  # world footprint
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
    box = _Box(cx - hx, cy - hy, cx + hx, cy + hy)
    return _Piece(category, (cx, cy), box, size_m, math.remainder(yaw_rad, 2 * math.pi), side)


def _against_wall(
    rng: np.random.Generator, interior: _Box, category: str, size_m, side: str, along_m: float | None = None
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
    rng: np.random.Generator, interior: _Box, category: str, how: str, placed: list[_Piece]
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


def _room_program(rng: np.random.Generator, room_type: str, rect: _Box) -> list[tuple[str, str]]:
    """The (category, how) pieces this room will try to hold, in order."""
    if room_type == "hallway":
        n = 1 + int(max(rect.width_m, rect.height_m) // _HALLWAY_PIECE_SPACING_M)
        return [(str(rng.choice(["shoe_rack", "plant"])), "wall") for _ in range(n)]
    return [(c, how) for c, how, p in _ROOM_FURNITURE[room_type] if rng.random() < p]


def _furnish_room(
    rng: np.random.Generator, room: RoomRect, doors: list[tuple[tuple[float, float], float]], budget: int
) -> list[dict]:
    """Furniture dicts for one room, at most `budget`; doors are (centre, yaw_rad) of the doors in its walls."""
    rect = _Box(room.x0, room.y0, room.x1, room.y1)
    interior = rect.inset(WALL_THICKNESS_M / 2)
    keep_out = [_Box(*c) for center, yaw in doors for c in door_clearance_rects(center, yaw)]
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


# --- the house --------------------------------------------------------------


def _build(house_id: str, split: str, seed: int, footprint_m2: float) -> House:
    """The whole house from a fresh Generator on `seed`, for a footprint of about footprint_m2."""
    rng = np.random.default_rng(seed)
    jitter = {t: rng.uniform(-COLOUR_JITTER, COLOUR_JITTER, (2, 3)) for t in ROOM_RGB}  # one draw per type, fixed order
    plan = _layout(rng, footprint_m2)
    types = _assign_types(rng, plan)
    rooms = []
    for i, (r, t) in enumerate(zip(plan.rects, types)):
        floor_rgb, wall_rgb = (
            tuple(float(v) for v in np.clip(np.asarray(base) + j, 0.0, 1.0)) for base, j in zip(ROOM_RGB[t], jitter[t])
        )
        rooms.append(RoomRect(i, t, r.x0, r.y0, r.x1, r.y1, floor_rgb, wall_rgb))
    _cut_doors(rng, plan, _door_edges(rng, plan, types))
    doors_of_room: list[list[tuple[tuple[float, float], float]]] = [[] for _ in rooms]
    for w in plan.walls:
        yaw = math.atan2(w.end[1] - w.start[1], w.end[0] - w.start[0])
        for _, a, b in w.openings:
            s = (a + b) / 2 / w.length_m
            center = (w.start[0] + (w.end[0] - w.start[0]) * s, w.start[1] + (w.end[1] - w.start[1]) * s)
            for rid in w.rooms:
                doors_of_room[rid].append((center, yaw))
    furniture: list[dict] = []
    for room in rooms:
        budget = MAX_GEOMETRY_PIECES - len(plan.walls) - len(furniture)
        furniture += _furnish_room(rng, room, doors_of_room[room.id], budget)
    return assemble_house(
        house_id,
        seed,
        split,
        GENERATOR,
        rooms,
        plan.walls,
        furniture,
        wall_height_m=WALL_HEIGHT_M,
        wall_thickness_m=WALL_THICKNESS_M,
    )


def generate_house(split: str, index: int, base_seed: int = 0) -> House:
    """House `index` of `split` (id f"{split}_{index:03d}"), the same for the same arguments.

    The footprint is sized for `target_area_m2(split, index, base_seed)`; when the
    measured traversable area misses it by more than AREA_TOLERANCE, the house is
    regenerated once from the same seed with the footprint rescaled by the miss,
    and the closer of the two is kept.
    """
    if index < 0:
        raise ExploreNavError(f"house index must be >= 0, got {index}")
    seed = house_seed(split, base_seed, index)
    target_m2 = target_area_m2(split, index, base_seed)
    house_id = f"{split}_{index:03d}"
    footprint_m2 = target_m2 / _FREE_FRACTION
    house = _build(house_id, split, seed, footprint_m2)
    miss = house.meta.traversable_area_m2 / target_m2
    if abs(miss - 1) > AREA_TOLERANCE:
        rescaled = _build(house_id, split, seed, footprint_m2 / miss)
        # A rescaled footprint can flip size-dependent layout choices; keep whichever house is closer.
        if abs(rescaled.meta.traversable_area_m2 / target_m2 - 1) < abs(miss - 1):
            house = rescaled
    return house


def generate_split(split: str, count: int, base_seed: int = 0) -> list[House]:
    """Houses 0 .. count-1 of `split`."""
    if count < 0:
        raise ExploreNavError(f"house count must be >= 0, got {count}")
    return [generate_house(split, i, base_seed) for i in range(count)]
