"""Procedural houses: the file format, generation, rasters and drawings.

Generation: `generate.generate_house(split, index, seed)` draws the floor
plan (`layout`: footprint, rooms, doors), the room types and the furniture
(`furnish`), and assembles the House with `build`.
"""

from explorenav.houses.geometry import DOOR_MODES, DoorMode
from explorenav.houses.schema import House, house_files, load_house, parse_house

__all__ = ["DOOR_MODES", "DoorMode", "House", "house_files", "load_house", "parse_house"]
