"""Reading house files: the format's models (explorenav.houses.model), validated and measured on load.

A file is checked against the schema, then its stored traversable area against
the one measured from its geometry (the simulator's raster): a file whose
numbers disagree is refused with a one-line error naming both.
"""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import ValidationError

from explorenav.errors import ExploreNavError, describe_validation_error
from explorenav.houses.model import SCHEMA_NAME, SCHEMA_VERSION, Door, Furniture, House, Meta, Opening, Room, Wall
from explorenav.houses.raster import house_raster

AREA_TOLERANCE = 0.01  # a stored traversable area may differ from the measured one by 1%

__all__ = ["AREA_TOLERANCE", "Door", "Furniture", "House", "Meta", "Opening", "Room", "SCHEMA_NAME", "SCHEMA_VERSION", "Wall",
           "house_files", "load_house", "parse_house"]  # fmt: skip


def parse_house(data: object, source: str = "<house>") -> House:
    """Validate a decoded JSON object as a house; errors name `source`."""
    if not isinstance(data, dict):
        raise ExploreNavError(f"{source}: not a house file (top level is not a JSON object)")
    if data.get("schema") != SCHEMA_NAME:
        raise ExploreNavError(f"{source}: not a house file (schema is {data.get('schema')!r}, want {SCHEMA_NAME!r})")
    if data.get("version") != SCHEMA_VERSION:
        raise ExploreNavError(
            f"{source}: unsupported house schema version {data.get('version')!r} (this ExploreNav reads {SCHEMA_VERSION})"
        )
    try:
        house = House.model_validate(data)
    except ValidationError as err:
        raise ExploreNavError(f"{source}: invalid house: {describe_validation_error(err)}") from None
    measured = house_raster(house).traversable_area_m2()
    stored = house.meta.traversable_area_m2
    if abs(stored - measured) > AREA_TOLERANCE * max(measured, 1e-9):
        raise ExploreNavError(
            f"{source}: meta.traversable_area_m2 is {stored} m² but the geometry gives {measured:.2f} m² (more than {AREA_TOLERANCE:.0%} apart)"
        )
    return house


def load_house(path: str | Path) -> House:
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ExploreNavError(f"{path}: house file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as err:
        raise ExploreNavError(f"{path}: cannot read house file ({err.__class__.__name__})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ExploreNavError(f"{path}: malformed JSON at line {err.lineno} column {err.colno}: {err.msg}") from None
    return parse_house(data, str(path))


def house_files(directory: str | Path) -> list[Path]:
    """The house files of a split directory, in id order."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ExploreNavError(f"{directory}: no such house directory (run `explorenav houses generate`)")
    files = sorted(directory.glob("*.json"))
    if not files:
        raise ExploreNavError(f"{directory}: contains no house files (run `explorenav houses generate`)")
    return files
