"""The geodesic planner: distances against geometry, unreachable goals, obstacle-free paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from explorenav.mapping.grid import GridSpec
from explorenav.planning import distance_field, geodesic_distance_m, inflate, max_pool, path_from_field, plan_path


def _grid(res_m: float, size_m: float = 5.0) -> tuple[GridSpec, np.ndarray, np.ndarray]:
    n = int(round(size_m / res_m))
    spec = GridSpec(0.0, 0.0, res_m, n, n)
    xs, ys = np.meshgrid(*spec.cell_centers())
    return spec, xs, ys


def _l_wall(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """An L: a bar x in [2.0, 2.2], y in [1.0, 4.0], and a foot y in [1.0, 1.2], x in [2.0, 4.0]."""
    bar = (xs > 2.0) & (xs < 2.2) & (ys > 1.0) & (ys < 4.0)
    foot = (ys > 1.0) & (ys < 1.2) & (xs > 2.0) & (xs < 4.0)
    return bar | foot


def _centre(spec: GridSpec, xy) -> tuple[float, float]:
    return spec.cell_center(*(int(v) for v in spec.world_to_cell(*xy)))


def _segments_clear(path, traversable, spec, step_m=0.002) -> bool:
    for (x0, y0), (x1, y1) in zip(path, path[1:]):
        t = np.linspace(0.0, 1.0, int(math.dist((x0, y0), (x1, y1)) / step_m) + 2)
        r, c = spec.world_to_cell(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
        if not traversable[r, c].all():
            return False
    return True


@pytest.mark.parametrize("res_m", [0.05, 0.1])
def test_distance_around_l_wall_matches_geometry(res_m):
    spec, xs, ys = _grid(res_m)
    traversable = ~_l_wall(xs, ys)
    start, goal = (3.0, 2.5), (1.0, 2.5)  # inside the L's corner, and across its bar
    s, g = _centre(spec, start), _centre(spec, goal)
    # Cell centres stay half a cell off the wall, so the path bends round the bar's top end
    # at corners grown by res/2: up to (2.2 + h, 4 + h), across to (2 - h, 4 + h), down.
    h = res_m / 2
    analytic_m = math.dist(s, (2.2 + h, 4.0 + h)) + (0.2 + 2 * h) + math.dist((2.0 - h, 4.0 + h), g)
    assert geodesic_distance_m(traversable, spec, start, goal) == pytest.approx(analytic_m, abs=res_m)
    # With no wall the field is the straight-line distance.
    open_m = geodesic_distance_m(np.ones(spec.shape, bool), spec, start, goal)
    assert open_m == pytest.approx(math.dist(s, g), abs=res_m)


def test_path_follows_the_geodesic_and_never_crosses_the_wall():
    spec, xs, ys = _grid(0.05)
    traversable = ~_l_wall(xs, ys)
    path = plan_path(traversable, spec, (3.0, 2.5), (1.0, 2.5))
    assert path[0] == _centre(spec, (3.0, 2.5)) and path[-1] == _centre(spec, (1.0, 2.5))
    assert max(y for _, y in path) > 4.0  # it went round the bar's end
    assert _segments_clear(path, traversable, spec)
    length_m = sum(math.dist(a, b) for a, b in zip(path, path[1:]))
    # An 8-connected polyline is at most ~8% longer than the geodesic it follows.
    geodesic_m = geodesic_distance_m(traversable, spec, (3.0, 2.5), (1.0, 2.5))
    assert geodesic_m <= length_m <= 1.09 * geodesic_m


def test_unreachable_goal_gives_none_and_inf():
    spec, xs, ys = _grid(0.1)
    box = (np.abs(xs - 2.5) < 1.0) & (np.abs(ys - 2.5) < 1.0)
    ring = box & ~((np.abs(xs - 2.5) < 0.8) & (np.abs(ys - 2.5) < 0.8))
    traversable = ~ring
    inside, outside = (2.5, 2.5), (0.5, 0.5)
    assert plan_path(traversable, spec, outside, inside) is None
    assert geodesic_distance_m(traversable, spec, outside, inside) == math.inf
    assert plan_path(traversable, spec, outside, (20.0, 0.5)) is None  # off the grid
    assert plan_path(traversable, spec, (2.5, 1.6), inside) is None  # start on the wall
    field = distance_field(traversable, spec, outside)
    assert np.isinf(field[~traversable]).all()
    assert np.isfinite(field[spec.world_to_cell(4.5, 4.5)])


def test_paths_on_random_clutter_are_clear_and_end_at_the_source():
    rng = np.random.default_rng(0)
    for _ in range(20):
        spec = GridSpec(0.0, 0.0, 0.1, 40, 50)
        traversable = rng.random(spec.shape) > 0.35
        start = spec.cell_center(*np.argwhere(traversable)[0])
        field = distance_field(traversable, spec, start)
        for r, c in np.argwhere(np.isfinite(field))[::37]:
            path = path_from_field(field, spec, spec.cell_center(r, c))
            assert path is not None and path[0] == start and path[-1] == spec.cell_center(r, c)
            assert _segments_clear(path, traversable, spec)


def test_band_limited_field_is_exact_inside_the_band():
    spec, xs, ys = _grid(0.1)
    traversable = ~_l_wall(xs, ys)
    full = distance_field(traversable, spec, (3.0, 2.5))
    band = distance_field(traversable, spec, (3.0, 2.5), max_dist_m=1.5)
    inside = np.isfinite(band)
    assert np.array_equal(inside, full <= 1.5)
    assert np.allclose(band[inside], full[inside])


def test_inflate_and_max_pool():
    spec = GridSpec(0.0, 0.0, 0.05, 21, 21)
    occupied = np.zeros(spec.shape, bool)
    occupied[10, 10] = True
    grown = inflate(occupied, spec, 0.15)
    assert grown[10, 13] and not grown[10, 14] and grown[12, 12] and not grown[13, 12]  # radius 3 cells
    assert not inflate(np.zeros(spec.shape, bool), spec, 0.15).any()
    pooled, coarse = max_pool(occupied, spec, 2)
    assert pooled.shape == (11, 11) and coarse.res_m == 0.1 and coarse.origin_x_m == 0.0
    assert pooled[5, 5] and pooled.sum() == 1
