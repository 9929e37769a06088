"""`oracle`: FrontierAgent (explorenav.agents.frontier_tuned) planning on the true house layout, an upper
reference for map-based exploration. Not the oracle demonstrator of explorenav.demos.demonstrator."""

from __future__ import annotations

from explorenav.agents.frontier_tuned import FrontierAgent
from explorenav.houses.world import World
from explorenav.navigation import PLAN_FACTOR
from explorenav.planning.geodesic import max_pool


class OracleAgent(FrontierAgent):
    """FrontierAgent planning on the true house layout (inflated) instead of its map: an upper reference.

    Targets still come from its own coverage map, built from pose estimates as
    FrontierAgent's is. The true layout is in world coordinates, so the two
    agree only while the estimate is exact (noise_eta = 0), the setting it is
    meant for. `world`'s door mode must match the env's.
    """

    name = "oracle"
    world_aligned = True  # it plans on the true layout, in the house's frame

    def __init__(self, world: World, seed: int = 0):
        super().__init__(seed)
        self.world = world

    def reset(self, obs, info) -> None:
        super().reset(obs, info)
        spec = self.map.occupancy.spec
        raster = self.world.raster(spec)
        self.map.layout_occupied, _ = max_pool(raster.occupied, spec, PLAN_FACTOR)
