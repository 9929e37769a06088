"""The floor plan of a generated house: footprint, rooms and doors (steps 1, 2 and 4 of
explorenav.houses.generate).

- Footprint: a rectangle, or an L or T made by dropping corner cells of a
  coarse guillotine (BSP) grid, tiled by rectangular blocks (`_footprint_blocks`).
- Rooms: larger houses get one hallway strip through their largest block;
  every block is then split by recursive binary space partition into rooms
  (sides >= MIN_ROOM_SIDE_M, aspect <= MAX_ROOM_ASPECT, hallways excepted);
  `plan_layout` retries until door-wide shared walls connect all rooms.
- Doors: a random spanning tree of the room adjacency graph plus ~20% extra
  edges (`door_edges`), one door per edge cut into its wall (`cut_doors`).

Every wall centre line lies on PLAN_GRID_M; lengths are metres, areas square metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from explorenav.houses.build import DOOR_WIDTH_M, RoomRect, WallDraft, add_door, walls_from_rects

MAX_HOUSE_SIDE_M = 38.0  # the paper's coarse map spans 40 m
WALL_THICKNESS_M = 0.1  # about each wall's centre line
PLAN_GRID_M = 0.05  # every wall lies on this grid, which the house raster's cells share

MIN_ROOM_SIDE_M = 2.0
MAX_ROOM_ASPECT = 3.0
BATHROOM_MAX_M2 = 11.0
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
_DOOR_MIN_WALL_M = DOOR_WIDTH_M + 2 * DOOR_END_MARGIN_M
EXTRA_DOOR_FRACTION = 0.2


@dataclass(frozen=True)
class Box:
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

    def inset(self, d_m: float) -> "Box":
        return Box(self.x0 + d_m, self.y0 + d_m, self.x1 - d_m, self.y1 - d_m)

    def overlaps(self, other: "Box", gap_m: float = 0.0) -> bool:
        """True when the two rectangles come closer than gap_m (touching counts as apart when gap_m is 0)."""
        return (
            self.x0 < other.x1 + gap_m
            and other.x0 < self.x1 + gap_m
            and self.y0 < other.y1 + gap_m
            and other.y0 < self.y1 + gap_m
        )

    def contains(self, other: "Box") -> bool:
        return self.x0 <= other.x0 and self.y0 <= other.y0 and other.x1 <= self.x1 and other.y1 <= self.y1

    def transposed(self) -> "Box":
        return Box(self.y0, self.x0, self.y1, self.x1)


def _snap(v_m: float) -> float:
    """Round to the plan grid; the extra round() keeps e.g. 0.15 from printing as 0.15000000000000002."""
    return round(round(v_m / PLAN_GRID_M) * PLAN_GRID_M, 4)

# --- footprint, hallway, rooms ----------------------------------------------


def _shaped_footprint(rng: np.random.Generator, footprint_m2: float, shape: str) -> list[Box] | None:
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
    blocks = [Box(xs[i], ys[j], xs[i + 1], ys[j + 1]) for i, j in cells]
    if min(min(b.width_m, b.height_m) for b in blocks) < _MIN_BLOCK_SIDE_M:
        return None
    if rng.random() < 0.5:  # houses are as often tall as wide
        blocks = [b.transposed() for b in blocks]
    return blocks


def _footprint_blocks(rng: np.random.Generator, footprint_m2: float) -> list[Box]:
    """Rectangles tiling a rectangular, L- or T-shaped footprint of about footprint_m2."""
    for _ in range(_LAYOUT_TRIES):
        shape = "rect"
        if footprint_m2 >= _SHAPED_MIN_FOOTPRINT_M2:
            shape = str(rng.choice(["rect", "L", "T"], p=[0.35, 0.4, 0.25]))
        blocks = _shaped_footprint(rng, footprint_m2, shape)
        if blocks is not None:
            return blocks
    return _shaped_footprint(rng, footprint_m2, "rect")  # never too thin: sides are >= 8 m for 100 m^2


def _carve_hallway(rng: np.random.Generator, blocks: list[Box]) -> tuple[list[Box], Box | None]:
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
        parts = [Box(b.x0, b.y0, b.x1, y_a), Box(b.x0, y_b, b.x1, b.y1)]
        hall = Box(b.x0, y_a, b.x1, y_b)
    else:
        x_a, x_b = _snap(b.x0 + offset_m), _snap(b.x0 + offset_m + width_m)
        parts = [Box(b.x0, b.y0, x_a, b.y1), Box(x_b, b.y0, b.x1, b.y1)]
        hall = Box(x_a, b.y0, x_b, b.y1)
    return blocks[:big] + parts + blocks[big + 1 :], hall


def _split_rooms(rng: np.random.Generator, block: Box, max_room_m2: float) -> list[Box]:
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
        if other_m * MIN_ROOM_SIDE_M <= BATHROOM_MAX_M2 and rng.random() < _SMALL_CUT_PROB:
            d_m = rng.uniform(MIN_ROOM_SIDE_M, min(length_m - MIN_ROOM_SIDE_M, BATHROOM_MAX_M2 / other_m))
            cut_m = d_m if rng.random() < 0.5 else length_m - d_m
        else:
            cut_m = rng.uniform(max(MIN_ROOM_SIDE_M, 0.3 * length_m), min(length_m - MIN_ROOM_SIDE_M, 0.7 * length_m))
        lo = r.x0 if cut_x else r.y0
        c = min(max(_snap(lo + cut_m), _snap(lo + MIN_ROOM_SIDE_M)), _snap(lo + length_m - MIN_ROOM_SIDE_M))
        if cut_x:
            stack += [Box(r.x0, r.y0, c, r.y1), Box(c, r.y0, r.x1, r.y1)]
        else:
            stack += [Box(r.x0, r.y0, r.x1, c), Box(r.x0, c, r.x1, r.y1)]
    return leaves


@dataclass
class Plan:
    """Room rectangles and the walls between them; cut_doors adds the door openings."""

    rects: list[Box]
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


def plan_layout(rng: np.random.Generator, footprint_m2: float) -> Plan:
    """Room rectangles whose door-wide shared walls connect them all."""
    # Big houses get bigger rooms, which keeps walls + furniture within generate.MAX_GEOMETRY_PIECES.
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
            return Plan(rects, rects.index(hall) if hall is not None else None, walls, door_walls)
    raise RuntimeError(f"no connected layout for a {footprint_m2:.0f} m^2 footprint in {_LAYOUT_TRIES} tries")

# --- doors ------------------------------------------------------------------


def _door_bias(type_a: str, type_b: str) -> float:
    """Lower sorts earlier into the spanning tree: hallways become hubs, the kitchen opens
    onto the living and dining rooms, bathrooms stay leaves."""
    room_bias = {"hallway": -1.0, "living_room": -0.3, "bathroom": 1.0}
    food = {"living_room", "kitchen", "dining_room"}
    pair_bias = -2.0 if type_a != type_b and {type_a, type_b} <= food else 0.0
    return room_bias.get(type_a, 0.0) + room_bias.get(type_b, 0.0) + pair_bias


def door_edges(rng: np.random.Generator, plan: Plan, types: list[str]) -> list[tuple[int, int]]:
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


def cut_doors(rng: np.random.Generator, plan: Plan, edges: list[tuple[int, int]]) -> None:
    """One door per room pair, uniformly along its wall and DOOR_END_MARGIN_M clear of the wall's ends."""
    for door_id, pair in enumerate(edges):
        wi = plan.door_walls[pair]
        lo = DOOR_END_MARGIN_M + DOOR_WIDTH_M / 2
        hi = max(lo, plan.walls[wi].length_m - lo)  # equal on a wall of exactly the minimum length
        along_m = round(rng.uniform(lo, hi), 2)
        add_door(plan.walls, wi, along_m, door_id)

