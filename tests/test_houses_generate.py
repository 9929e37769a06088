"""The procedural house generator: determinism, split statistics, and the plan invariants every house keeps."""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from explorenav.constants import AGENT_RADIUS_M
from explorenav.errors import ExploreNavError
from explorenav.houses.build import DOOR_WIDTH_M
from explorenav.houses.furnish import FURNITURE_RGB, FURNITURE_SIZE_M
from explorenav.houses.generate import (
    AREA_RANGE_M2,
    GENERATOR,
    MAX_GEOMETRY_PIECES,
    PAPER_MEAN_AREA_M2,
    ROOM_RGB,
    SPLITS,
    generate_house,
    generate_split,
    house_seed,
    target_area_m2,
)
from explorenav.houses.layout import MAX_HOUSE_SIDE_M
from explorenav.houses.raster import house_raster
from explorenav.houses.schema import House, parse_house
from explorenav.io import canonical_json

TOL_M = 2e-3  # the house file stores millimetres and yaw to 1e-3 rad
CLEARANCE_M = 1.0  # furniture-free square in front of and behind every door
PER_SPLIT = 3


@pytest.fixture(scope="module")
def houses() -> list[House]:
    return [h for split in SPLITS for h in generate_split(split, PER_SPLIT)]


def _rect(room) -> tuple[float, float, float, float]:
    xs = [p[0] for p in room.polygon]
    ys = [p[1] for p in room.polygon]
    return min(xs), min(ys), max(xs), max(ys)


def _footprint(f) -> tuple[float, float, float, float]:
    """World AABB of a piece whose yaw is a multiple of pi/2."""
    c, s = abs(math.cos(f.yaw_rad)), abs(math.sin(f.yaw_rad))
    hx, hy = f.size_m[0] / 2, f.size_m[1] / 2
    ex, ey = c * hx + s * hy, s * hx + c * hy
    return f.center[0] - ex, f.center[1] - ey, f.center[0] + ex, f.center[1] + ey


def _overlap(a, b, tol: float) -> bool:
    return a[0] < b[2] - tol and b[0] < a[2] - tol and a[1] < b[3] - tol and b[1] < a[3] - tol


# --- determinism and seeds ----------------------------------------------------


def test_same_arguments_give_the_same_house():
    a, b = generate_house("train", 1), generate_house("train", 1)
    assert a.to_json_dict() == b.to_json_dict()
    assert canonical_json(a.to_json_dict()) == canonical_json(b.to_json_dict())


def test_house_does_not_depend_on_hash_seed():
    code = (
        "from explorenav.houses.generate import generate_house; from explorenav.io import canonical_json; "
        "import sys; sys.stdout.write(canonical_json(generate_house('test', 2).to_json_dict()))"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out == canonical_json(generate_house("test", 2).to_json_dict())


def test_different_index_or_base_seed_gives_a_different_house():
    a = generate_house("train", 0).to_json_dict()
    assert generate_house("train", 1).to_json_dict()["rooms"] != a["rooms"]
    assert generate_house("train", 0, base_seed=7).to_json_dict()["rooms"] != a["rooms"]


def test_train_and_test_seeds_are_disjoint():
    train = [house_seed("train", 0, i) for i in range(20)]
    test = [house_seed("test", 0, i) for i in range(20)]
    assert len(set(train)) == len(set(test)) == 20
    assert not set(train) & set(test)


def test_unknown_split_and_bad_counts_are_refused():
    with pytest.raises(ExploreNavError, match="split"):
        generate_house("val", 0)
    with pytest.raises(ExploreNavError, match="index"):
        generate_house("train", -1)
    with pytest.raises(ExploreNavError, match="count"):
        generate_split("train", -1)


def test_openings_outside_their_wall_are_refused(tmp_path):
    from explorenav.houses.schema import load_house

    data = generate_house("train", 0).to_json_dict()
    wall = next(w for w in data["walls"] if w["openings"])
    length = float(np.hypot(wall["end"][0] - wall["start"][0], wall["end"][1] - wall["start"][1]))
    bad = copy.deepcopy(data)
    next(w for w in bad["walls"] if w["id"] == wall["id"])["openings"][0]["to_m"] = length + 0.5
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(ExploreNavError, match=f"wall {wall['id']}: the opening of door .* past the wall's length") as err:
        load_house(path)
    assert "\n" not in str(err.value)
    overlap = copy.deepcopy(data)
    w = next(w for w in overlap["walls"] if w["id"] == wall["id"])
    w["openings"].append({**w["openings"][0], "from_m": w["openings"][0]["from_m"] + 0.01})
    with pytest.raises(ExploreNavError, match="overlapping openings"):
        parse_house(overlap, "overlap.json")


# --- split statistics ---------------------------------------------------------


def test_target_areas_match_the_paper_means():
    for split in SPLITS:
        targets = [target_area_m2(split, i) for i in range(20)]
        assert np.mean(targets) == pytest.approx(PAPER_MEAN_AREA_M2[split], rel=0.01)
        assert AREA_RANGE_M2[0] <= min(targets) and max(targets) <= AREA_RANGE_M2[1]
        assert max(targets) - min(targets) > 300.0  # spread like the paper's houses
    assert np.mean([target_area_m2("test", i) for i in range(20)]) > np.mean(
        [target_area_m2("train", i) for i in range(20)]
    )


def test_houses_land_near_their_target_area(houses):
    for h in houses:
        index = int(h.id.split("_")[1])
        assert h.meta.traversable_area_m2 == pytest.approx(target_area_m2(h.meta.split, index), rel=0.10)


def test_test_houses_are_larger_on_average(houses):
    area = {s: np.mean([h.meta.traversable_area_m2 for h in houses if h.meta.split == s]) for s in SPLITS}
    targets = {s: np.mean([target_area_m2(s, i) for i in range(PER_SPLIT)]) for s in SPLITS}
    # Only a handful of houses are generated here, so compare against their own targets' order.
    assert (area["test"] > area["train"]) == (targets["test"] > targets["train"])


# --- per-house invariants -----------------------------------------------------


def test_metadata_and_validation(houses):
    for h in houses:
        split, index = h.id.split("_")
        assert split == h.meta.split and len(index) == 3
        assert h.meta.seed == house_seed(split, 0, int(index))
        assert h.meta.generator == GENERATOR
        assert parse_house(h.to_json_dict()) == h
        assert len(h.rooms) >= 3
        assert len(h.walls) + len(h.furniture) <= MAX_GEOMETRY_PIECES
        xmin, ymin, xmax, ymax = h.meta.bounds
        assert xmax - xmin <= MAX_HOUSE_SIDE_M and ymax - ymin <= MAX_HOUSE_SIDE_M


def test_rooms_tile_the_plan_with_sane_shapes(houses):
    for h in houses:
        rects = [_rect(r) for r in h.rooms]
        for (r, (x0, y0, x1, y1)) in zip(h.rooms, rects):
            short, long = sorted((x1 - x0, y1 - y0))
            if r.type == "hallway":
                assert 1.2 - 1e-6 <= short <= 1.8 + 1e-6 and long >= 3.0 * short, (h.id, r.id)
            else:
                assert short >= 2.0 - 1e-6 and long <= 3.0 * short + 1e-6, (h.id, r.id)
        for a, b in itertools.combinations(rects, 2):
            assert not _overlap(a, b, 1e-6), h.id
        types = [r.type for r in h.rooms]
        assert types.count("living_room") == 1
        areas = {r.id: (x1 - x0) * (y1 - y0) for r, (x0, y0, x1, y1) in zip(h.rooms, rects)}
        living = next(r.id for r in h.rooms if r.type == "living_room")
        assert areas[living] == max(a for r, a in zip(h.rooms, areas.values()) if r.type != "hallway")


def test_room_colours_tell_types_apart(houses):
    for h in houses:
        by_type: dict[str, set] = {}
        for r in h.rooms:
            base_floor, base_wall = ROOM_RGB[r.type]
            assert np.abs(np.subtract(r.floor_rgb, base_floor)).max() <= 0.04 + 1e-3
            assert np.abs(np.subtract(r.wall_rgb, base_wall)).max() <= 0.04 + 1e-3
            by_type.setdefault(r.type, set()).add((r.floor_rgb, r.wall_rgb))
        assert all(len(c) == 1 for c in by_type.values()), h.id  # one jitter per type and house
    floors = list(ROOM_RGB.values())
    for (fa, _), (fb, _) in itertools.combinations(floors, 2):
        assert np.linalg.norm(np.subtract(fa, fb)) > 0.15


def test_doors_join_two_rooms_away_from_wall_ends(houses):
    for h in houses:
        walls = {w.id: w for w in h.walls}
        assert h.doors
        for d in h.doors:
            w = walls[d.wall]
            assert min(w.rooms) >= 0, f"{h.id}: exterior door {d.id}"
            assert d.width_m == pytest.approx(DOOR_WIDTH_M)
            length = math.dist(w.start, w.end)
            (opening,) = [o for o in w.openings if o.door == d.id]
            assert opening.from_m >= 0.3 - 1e-3 and opening.to_m <= length - 0.3 + 1e-3


def test_every_room_is_reachable(houses):
    for h in houses:
        raster = house_raster(h)
        reach = raster.reachable()
        xs, ys = raster.spec.cell_centers()
        for r in h.rooms:
            x0, y0, x1, y1 = _rect(r)
            inside = ((ys > y0) & (ys < y1))[:, None] & ((xs > x0) & (xs < x1))[None, :]
            assert (reach & inside).any(), f"{h.id}: room {r.id} ({r.type}) is cut off"
        # Furniture seals off no region the agent would fit in, beyond slivers.
        fits = raster.clearance_m() > AGENT_RADIUS_M
        assert (fits & ~reach).sum() * raster.spec.res_m**2 < 0.5, h.id


def test_furniture_stays_in_its_room_and_out_of_door_clearances(houses):
    for h in houses:
        assert h.furniture
        rooms = {r.id: r for r in h.rooms}
        half_t = h.wall_thickness_m / 2
        keep_out = []
        for d in h.doors:
            cx, cy = d.center
            if abs(math.sin(d.yaw_rad)) < 0.5:  # wall along x
                keep_out += [(cx - 0.5, cy - CLEARANCE_M, cx + 0.5, cy), (cx - 0.5, cy, cx + 0.5, cy + CLEARANCE_M)]
            else:
                keep_out += [(cx - CLEARANCE_M, cy - 0.5, cx, cy + 0.5), (cx, cy - 0.5, cx + CLEARANCE_M, cy + 0.5)]
        boxes = []
        for f in h.furniture:
            assert math.isclose(math.remainder(f.yaw_rad, math.pi / 2), 0.0, abs_tol=1e-3)
            assert f.rgb == FURNITURE_RGB[f.category]
            nominal = FURNITURE_SIZE_M[f.category]
            assert all(0.9 - 1e-3 <= s / n <= 1.1 + 1e-3 for s, n in zip(f.size_m, nominal))
            fx0, fy0, fx1, fy1 = box = _footprint(f)
            x0, y0, x1, y1 = _rect(rooms[f.room])
            assert fx0 >= x0 + half_t - TOL_M and fx1 <= x1 - half_t + TOL_M, (h.id, f.id)
            assert fy0 >= y0 + half_t - TOL_M and fy1 <= y1 - half_t + TOL_M, (h.id, f.id)
            assert not any(_overlap(box, k, TOL_M) for k in keep_out), (h.id, f.id, f.category)
            boxes.append(box)
        for a, b in itertools.combinations(boxes, 2):
            assert not _overlap(a, b, TOL_M), h.id


def test_furniture_matches_room_types(houses):
    expected = {
        "bedroom": {"bed", "wardrobe", "nightstand", "desk"},
        "living_room": {"sofa", "armchair", "coffee_table", "tv_stand", "bookshelf"},
        "kitchen": {"counter", "fridge", "kitchen_table"},
        "dining_room": {"dining_table", "cabinet"},
        "bathroom": {"bathtub", "toilet", "sink"},
        "office": {"desk", "bookshelf", "office_chair"},
        "hallway": {"shoe_rack", "plant"},
    }
    for h in houses:
        room_type = {r.id: r.type for r in h.rooms}
        for f in h.furniture:
            assert f.category in expected[room_type[f.room]], (h.id, f.category, room_type[f.room])
    assert len(set(FURNITURE_RGB.values())) == len(FURNITURE_RGB)
