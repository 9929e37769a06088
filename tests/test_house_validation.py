"""Malformed house geometry: a one-line error naming the file and the element, at load."""

from __future__ import annotations

import json
import math

import pytest
from conftest import box_room, save, two_rooms

from explorenav.errors import ExploreNavError
from explorenav.houses.schema import load_house


def _broken(tmp_path, edit, house=box_room) -> str:
    path = save(house(), tmp_path)
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(ExploreNavError) as err:
        load_house(path)
    message = str(err.value)
    assert "\n" not in message and str(path) in message
    return message


def test_a_stored_area_that_disagrees_with_the_geometry_is_refused(tmp_path):
    message = _broken(tmp_path, lambda d: d["meta"].update(traversable_area_m2=100.0))
    assert "100.0 m²" in message and "15.21 m²" in message


@pytest.mark.parametrize(
    "edit,names",
    [
        (lambda d: d["rooms"][0].update(polygon=[[0, 0], [4, 0], [2, 4]]), "4 corners"),
        (lambda d: d["rooms"][0].update(polygon=[[0, 0], [4, 0], [4, 2], [4, 4], [0, 4], [0, 2]]), "got 6"),
        (lambda d: d["rooms"][0].update(polygon=[[0, 0], [4, 4], [4, 0], [0, 4]]), "self-intersecting"),
        (lambda d: d["walls"][0].update(end=d["walls"][0]["start"]), "zero length"),
        (lambda d: d["walls"][0].update(start=[math.nan, 0.0]), "walls.0.start"),
        (lambda d: d["rooms"][0].update(floor_rgb=[0.5, 1.5, 0.5]), "rooms.0.floor_rgb.1"),
        (lambda d: d["rooms"][0].update(wall_rgb=[-0.1, 0.5, 0.5]), "rooms.0.wall_rgb.0"),
    ],
    ids=["triangle", "hexagon", "bow-tie", "zero-length-wall", "nan", "colour-high", "colour-low"],
)
def test_bad_geometry_is_a_one_line_error(tmp_path, edit, names):
    assert names in _broken(tmp_path, edit)


def test_non_positive_furniture_and_infinite_coordinates(tmp_path):
    piece = {"id": 0, "room": 0, "category": "table", "center": [2.0, 2.0], "size_m": [1.0, 0.0, 0.7], "yaw_rad": 0.0, "rgb": [0.5, 0.5, 0.5]}
    assert "furniture.0.size_m.1" in _broken(tmp_path, lambda d: d["furniture"].append(piece))
    assert "furniture.0.center.0" in _broken(tmp_path, lambda d: d["furniture"].append({**piece, "size_m": [1, 1, 1], "center": [math.inf, 2.0]}))


def test_env_construction_fails_for_a_missing_house(tmp_path):
    import gymnasium

    import explorenav  # noqa: F401 - registers ExploreNav-v0

    with pytest.raises(ExploreNavError, match="house file not found"):
        gymnasium.make("ExploreNav-v0", houses=[str(tmp_path / "missing.json")])


@pytest.mark.parametrize(
    "edit,names",
    [
        (lambda d: d["walls"][0].update(start=["0", "0"]), "walls.0.start.0: Input should be a valid number"),
        (lambda d: d["rooms"][1].update(id=True), "rooms.1.id: Input should be a valid integer"),
        (lambda d: d["doors"][0].update(center=[999, 999]), "door 0: its centre [999.0, 999.0] is"),
        (lambda d: d["walls"][2].update(end=[1e12, 0.0]), "wall 2: point [1000000000000.0, 0.0] lies outside the house's bounds"),
        (lambda d: d["meta"].update(bounds=[0, 0, 1e12, 1e12]), "meta: Value error, bounds [0.0, 0.0, 1000000000000.0, 1000000000000.0] span more than"),
        (lambda d: d.update(id="../../../../../../../tmp/x"), "house id '../../../../../../../tmp/x' cannot name a file"),
        (lambda d: d.update(id=".."), "house id '..' cannot name a file"),
    ],
    ids=["string-coordinates", "boolean-room-id", "door-far-from-its-wall", "wall-end-at-1e12", "huge-bounds", "id-with-path", "id-dotdot"],
)
def test_values_a_lax_reader_would_accept_are_one_line_errors(tmp_path, edit, names):
    """Each names the file and the element; none is read as something else (true as room 1, "0" as 0.0)."""
    assert names in _broken(tmp_path, edit, two_rooms)
