"""Tiny hand-built houses for fast, exact tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from explorenav.houses.build import RoomRect, add_door, assemble_house, walls_from_rects
from explorenav.io import canonical_json, write_text_atomic

GREY = (0.7, 0.7, 0.7)
WHITE = (0.9, 0.9, 0.9)


def box_room(width_m: float = 4.0, depth_m: float = 4.0, furniture: list[dict] | None = None):
    """One room [0, width] x [0, depth]; walls 0.1 m thick on the boundary (inner faces 0.05 m inside)."""
    rects = [RoomRect(0, "living_room", 0.0, 0.0, width_m, depth_m, GREY, WHITE)]
    return assemble_house("box", 0, "custom", "test", rects, walls_from_rects(rects), furniture or [])


def two_rooms(door_y_m: float = 1.5, name: str = "two_rooms"):
    """Rooms [0,4]x[0,3] and [4,8]x[0,3] joined by a 0.9 m door in the wall x = 4, centred at y = `door_y_m`."""
    rects = [
        RoomRect(0, "living_room", 0.0, 0.0, 4.0, 3.0, GREY, WHITE),
        RoomRect(1, "bedroom", 4.0, 0.0, 8.0, 3.0, (0.5, 0.4, 0.3), (0.6, 0.7, 0.9)),
    ]
    walls = walls_from_rects(rects)
    shared = next(i for i, w in enumerate(walls) if min(w.rooms) >= 0)
    add_door(walls, shared, door_y_m, door_id=0)
    return assemble_house(name, 0, "custom", "test", rects, walls, [])


def save(house, directory: Path) -> Path:
    path = directory / f"{house.id}.json"
    write_text_atomic(path, canonical_json(house.to_json_dict()))
    return path


@pytest.fixture
def box_path(tmp_path) -> Path:
    return save(box_room(), tmp_path)


@pytest.fixture
def two_rooms_path(tmp_path) -> Path:
    return save(two_rooms(), tmp_path)


def two_house_split(root: Path, split: str) -> Path:
    """root/houses/SPLIT holding two tiny houses (two_rooms, box); returns that folder."""
    houses = root / "houses" / split
    houses.mkdir(parents=True)
    save(two_rooms(), houses)
    save(box_room(), houses)
    return houses


@pytest.fixture
def bench_set(tmp_path):
    """A two-house test split (two_rooms, box) under tmp_path/houses/test and its episode set: (tmp_path, episodes)."""
    from explorenav.tasks.episodes import ensure_episode_set

    return tmp_path, ensure_episode_set(tmp_path / "episodes.json", two_house_split(tmp_path, "test"))


def cli_error(args: list) -> str:
    """The one-line ExploreNavError that `explorenav ARGS` stops with (fails the test on anything else)."""
    from typer.testing import CliRunner

    from explorenav.cli import app
    from explorenav.errors import ExploreNavError

    r = CliRunner().invoke(app, [str(a) for a in args])
    assert isinstance(r.exception, ExploreNavError), r.output
    assert "\n" not in str(r.exception)
    return str(r.exception)


def assert_figure_files(out, name: str) -> list[dict]:
    """OUT/NAME.png and .pdf are images of their format, and OUT/NAME.csv holds the drawn numbers (a header and
    at least one row); returns the rows."""
    import csv

    assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{name}.png"
    assert (out / f"{name}.pdf").read_bytes()[:5] == b"%PDF-", f"{name}.pdf"
    with open(out / f"{name}.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows and all(k for k in rows[0]), f"{name}.csv"
    return rows
