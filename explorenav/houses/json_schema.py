"""The JSON Schema of house files (`explorenav houses schema`), from the format's models (explorenav.houses.model)."""

from __future__ import annotations

from explorenav.houses.model import SCHEMA_VERSION, House


def house_json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a house file, from the models above (`explorenav houses schema`).

    It states the file's shape, types and ranges; what a schema cannot state is in its descriptions and is
    checked on load (explorenav.houses.schema.parse_house): ids that walls, doors, openings and furniture
    name must exist, openings fit their wall without overlapping, a room is a convex quadrilateral, and the
    stored traversable area matches the one measured from the geometry within 1%.
    """
    schema = House.model_json_schema(by_alias=True)
    notes = {
        ("House", "version"): f"the format's version: {SCHEMA_VERSION}",
        ("House", "rooms"): "floor areas; each a convex quadrilateral (4 corners) on wall centre lines, metres",
        ("House", "walls"): "centre-line segments of thickness wall_thickness_m; outer walls have room -1 on their outer side",
        ("Wall", "rooms"): "[room on the left of start->end, room on the right]; -1 is outside the house",
        ("Wall", "openings"): "doorways, as intervals along the wall in metres from its start, not overlapping",
        ("Meta", "traversable_area_m2"): "floor area the agent's body can reach; must match the geometry's within 1% (run `explorenav houses stats`)",
        ("Meta", "bounds"): "[xmin, ymin, xmax, ymax] of the house, metres",
        ("Room", "floor_rgb"): "colour, each channel in [0, 1]",
        ("Furniture", "size_m"): "full box size: x and y in the piece's frame before yaw_rad, z its height; metres",
    }
    for (model, prop), text in notes.items():
        node = schema if model == "House" else schema["$defs"][model]
        node["properties"][prop]["description"] = text
    schema["properties"]["version"]["const"] = SCHEMA_VERSION
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        **schema,
        "title": f"ExploreNav house file, version {SCHEMA_VERSION}",
        "description": "One house: metres, radians counter-clockwise from +x, x east, y north (docs/python.md). "
        "Also checked on load: named ids exist, openings fit their walls, rooms are convex quadrilaterals, "
        "and meta.traversable_area_m2 is within 1% of the measured area.",
    }
