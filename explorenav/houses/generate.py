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

This module holds the seeds and target areas, step 3 and the assembly
(`generate_house`); steps 1, 2 and 4 are in explorenav.houses.layout, step 5
in explorenav.houses.furnish.

All lengths are metres, areas square metres, angles radians; the plan's
bounding box has its minimum corner at the origin.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtri

from explorenav.errors import ExploreNavError
from explorenav.houses.build import RoomRect, assemble_house
from explorenav.houses.furnish import furnish_rooms
from explorenav.houses.layout import BATHROOM_MAX_M2, WALL_THICKNESS_M, Plan, cut_doors, door_edges, plan_layout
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

MAX_GEOMETRY_PIECES = 250  # walls + furniture, bounds rendering cost
WALL_HEIGHT_M = 2.5

COLOUR_JITTER = 0.04  # per channel, drawn once per house and room type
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


# --- room types -------------------------------------------------------------


def _assign_types(rng: np.random.Generator, plan: Plan) -> list[str]:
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
    for i in by_area[:1] + [i for i in by_area[1:n_bath] if area[i] <= BATHROOM_MAX_M2]:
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


# --- the house --------------------------------------------------------------


def _build(house_id: str, split: str, seed: int, footprint_m2: float) -> House:
    """The whole house from a fresh Generator on `seed`, for a footprint of about footprint_m2."""
    rng = np.random.default_rng(seed)
    jitter = {t: rng.uniform(-COLOUR_JITTER, COLOUR_JITTER, (2, 3)) for t in ROOM_RGB}  # one draw per type, fixed order
    plan = plan_layout(rng, footprint_m2)
    types = _assign_types(rng, plan)
    rooms = []
    for i, (r, t) in enumerate(zip(plan.rects, types)):
        floor_rgb, wall_rgb = (
            tuple(float(v) for v in np.clip(np.asarray(base) + j, 0.0, 1.0)) for base, j in zip(ROOM_RGB[t], jitter[t])
        )
        rooms.append(RoomRect(i, t, r.x0, r.y0, r.x1, r.y1, floor_rgb, wall_rgb))
    cut_doors(rng, plan, door_edges(rng, plan, types))
    furniture = furnish_rooms(rng, rooms, plan.walls, MAX_GEOMETRY_PIECES - len(plan.walls))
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
