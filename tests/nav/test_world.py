"""Map geometry: the vectorised hot-path tests agree with shapely; distance fields."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from rvspec.nav.labelling import Labeller, MovingObstacles
from rvspec.nav.world import DistanceField, World, points_in_polygon


@pytest.fixture(scope="module")
def world(office):
    return World.from_scenario(office)


@pytest.fixture(scope="module")
def points():
    rng = np.random.default_rng(1)
    x = rng.uniform(-2, 104.4, 20000)
    y = rng.uniform(-2, 59.6, 20000)
    return x, y


def test_regions_agree_with_shapely(world, points):
    x, y = points
    for name, region in world.regions.items():
        ours = region.contains(x, y)
        exact = shapely.contains_xy(region.geometry, x, y)
        if region.kind == "location":
            # the shapely disc is a polygon: compare away from its boundary only
            d = np.hypot(x - region.center[0], y - region.center[1])
            keep = np.abs(d - region.radius) > 0.05
            assert np.array_equal(ours[keep], exact[keep]), name
        else:
            assert np.array_equal(ours, exact), name
        assert ours.any(), name


def test_polygon_test_without_bbox_is_the_same(world, points):
    x, y = points
    west = world.regions["westway"]
    assert np.array_equal(points_in_polygon(x, y, west.edges), points_in_polygon(x, y, west.edges, west.bbox))


def test_wall_distance_agrees_with_shapely(world, points):
    x, y = points
    exact = shapely.distance(world.walls_geometry, shapely.points(x, y))
    assert np.allclose(world.walls.distance(x, y), exact, atol=1e-9)


def test_map_index_labels_are_exact(world, points):
    x, y = points
    lab = Labeller(world, radius=1.25, margin=0.25, clearance_cap=3.0)
    shape = (200, 100)
    xs, ys = x.reshape(shape), y.reshape(shape)
    labels = lab.label(xs, ys, np.zeros(shape), world.walls, list(world.regions.values()), MovingObstacles.none(100))
    gap = shapely.distance(world.walls_geometry, shapely.points(xs, ys)) - 1.25
    assert np.array_equal(labels.dangerously_close, gap <= 0.25)
    near = gap <= 0.25  # where the margin may be touched the clearance is exact
    assert np.allclose(labels.clearance[near], gap[near])
    # elsewhere the clearance (a heuristic) is read off the map index, within its slack
    assert np.abs(labels.clearance - gap).max() <= world.index.slack + 1e-9
    for name, region in world.regions.items():
        assert np.array_equal(labels.inside[name], region.contains(xs, ys)), name


def test_observe_matches_rollout_labels(world):
    lab = Labeller(world, radius=1.25, margin=0.25, clearance_cap=3.0)
    rng = np.random.default_rng(2)
    for _ in range(300):
        x, y, h = rng.uniform(0, 102.4), rng.uniform(0, 57.6), rng.uniform(0, 2 * math.pi)
        ox, oy = x + rng.uniform(-4, 4), y + rng.uniform(-4, 4)
        state = lab.observe(x, y, h, [(ox, oy, 1.25)])
        obstacles = MovingObstacles(np.array([[ox]]), np.array([[oy]]), np.array([1.25]))
        labels = lab.label(np.array([[x]]), np.array([[y]]), np.array([[h]]), world.walls,
                           list(world.regions.values()), obstacles)
        assert state["inside"] == {n for n, a in labels.inside.items() if a[0, 0]}
        assert state["outside"] == set(world.region_names) - state["inside"]
        assert (state["dangerously_close"] == {"obstacles"}) == bool(labels.dangerously_close[0, 0])
        assert state["orientation"] == pytest.approx(math.degrees(h) % 360)


def test_doors_are_found(world):
    doors = world.doors(1.25)
    assert set(doors) == {"D1", "D2", "D3", "D4", "D5", "D6A", "D6B"}
    assert doors["D5"].normal in ((1.0, 0.0), (-1.0, 0.0), (1.0, -0.0), (-1.0, -0.0))
    assert all(d.width == pytest.approx(5.0) for d in doors.values())


def test_distance_field_goes_round_walls(world):
    field = DistanceField(world, (80, 10), 0.5, 0.6)  # A, in R6
    # in sight: the straight line
    assert float(field(80, 18)) == pytest.approx(8.0, abs=0.05)
    # from R2, above the wall, the way round through a door is longer than the straight line
    assert float(field(80, 25)) > 15 + 10
    # from the corridor west of D6A, through the door
    through = math.dist((50.75, 7.5), (53, 7.5)) + math.dist((53, 7.5), (80, 10))
    assert float(field(50.75, 7.5)) == pytest.approx(through, rel=0.02)
    way = field.way_and_distance(np.array(80.0), np.array(18.0))
    assert way[1] == pytest.approx(-1.0, abs=1e-3)  # straight south


def test_distance_field_respects_one_way_lanes(world):
    # N15 is inside the left eastway: from N13 (same lane) the way runs east ...
    field = DistanceField(world, (31.75, 25.15), 0.5, 0.6)
    way = field.way_and_distance(np.array(20.0), np.array(25.15))
    assert way[0] == pytest.approx(1.0, abs=1e-3)
    # ... and from the westway above, it does not cut straight down through the lanes
    assert float(field(25.0, 32.0)) > math.dist((25, 32), (31.75, 25.15)) + 5


@pytest.mark.parametrize("goal", [(31.75, 25.15), (80.0, 10.0), (72.5, 35.3), (7.5, 22.5)])
def test_distance_field_dijkstra_matches_bellman_ford_sweeps(world, goal):
    # the fields are scipy's Dijkstra over the grid graph with the one-way move costs; plain
    # Bellman-Ford sweeps over the whole grid (the fields' former method) must reach the
    # same numbers, and the same unreachable cells
    grid = world.field_grid(0.5, 0.6)
    seeds = grid.seeds(goal)
    start = np.full(grid.gx.shape, np.inf)
    start[seeds] = np.hypot(grid.gx[seeds] - goal[0], grid.gy[seeds] - goal[1])
    fast = grid.shortest(seeds, start)
    full = np.full((grid.ny + 2, grid.nx + 2), np.inf)
    full[1:-1, 1:-1] = start
    ny, nx = grid.ny, grid.nx
    while True:
        best = full[1:-1, 1:-1].copy()
        for di, dj, cost in grid.moves:
            np.minimum(best, full[1 + di : ny + 1 + di, 1 + dj : nx + 1 + dj] + cost, out=best)
        best[grid.blocked] = np.inf
        if np.array_equal(best, full[1:-1, 1:-1]):
            break
        full[1:-1, 1:-1] = best
    slow = full[1:-1, 1:-1]
    assert np.array_equal(np.isfinite(fast), np.isfinite(slow))
    finite = np.isfinite(slow)
    assert finite.sum() > 1000
    assert np.abs(fast[finite] - slow[finite]).max() < 1e-9
