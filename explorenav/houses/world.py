"""World: a house together with how its doors behave, the pair every simulator, map and planner of one
episode is built from."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from explorenav.houses.geometry import Boxes, DoorMode, collision_boxes, object_boxes
from explorenav.houses.model import House
from explorenav.houses.raster import HouseRaster, house_raster
from explorenav.houses.schema import load_house
from explorenav.mapping.grid import GridSpec


@dataclass(frozen=True)
class World:
    """A house and its door mode (open: no panel; passable: drawn, not solid; closed: drawn and solid).

    Frozen, and nothing is cached: each method computes afresh what it returns.
    """

    house: House
    door_mode: DoorMode = "open"

    @classmethod
    def load(cls, path: str | Path, door_mode: DoorMode = "open") -> World:
        """The house file at `path` (houses.schema.load_house) with `door_mode`."""
        return cls(load_house(path), door_mode)

    def collision_boxes(self) -> Boxes:
        """What the agent's body cannot pass (houses.geometry.collision_boxes)."""
        return collision_boxes(self.house, self.door_mode)

    def object_boxes(self) -> Boxes:
        """What the renderer draws besides walls, floors and ceilings (houses.geometry.object_boxes)."""
        return object_boxes(self.house, self.door_mode)

    def raster(self, spec: GridSpec | None = None) -> HouseRaster:
        """The true free space on `spec` (None: the house's bounds + 0.5 m at MAP_RES_M; houses.raster.house_raster)."""
        return house_raster(self.house, self.door_mode, spec)
