"""Procedural houses: the file format, generation, rasters and drawings."""

from explorenav.houses.geometry import DOOR_MODES, DoorMode
from explorenav.houses.schema import House, house_files, load_house, parse_house

__all__ = ["DOOR_MODES", "DoorMode", "House", "house_files", "load_house", "parse_house"]
