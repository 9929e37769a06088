"""Shortest paths and geodesic distances on traversability grids."""

from explorenav.planning.geodesic import (
    distance_field,
    geodesic_distance_m,
    inflate,
    max_pool,
    path_from_field,
    plan_path,
)

__all__ = ["distance_field", "geodesic_distance_m", "inflate", "max_pool", "path_from_field", "plan_path"]
