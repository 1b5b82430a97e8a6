"""Map geometry: the vectorised hot-path tests agree with shapely; distance fields."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from rvspec.nav.model.world import DistanceField, World, points_in_polygon
from rvspec.nav.trajectory.labelling import Labeller, MovingObstacles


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


def _crosses_walls_all_pairs(x, y, goal, walls):
    """The sight test over every (point, wall) pair at once: the reference of `_crosses_walls`."""
    gx, gy = goal
    ax, ay, ex, ey = walls.ax, walls.ay, walls.dx, walls.dy
    bx, by = ax + ex, ay + ey
    goal_side = (bx - ax) * (gy - ay) - (by - ay) * (gx - ax)
    px, py = x[:, None], y[:, None]
    dx, dy = gx - px, gy - py
    s1 = dx * (ay - py) - dy * (ax - px)
    s2 = dx * (by - py) - dy * (bx - px)
    s3 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    return ((s1 * s2 <= 0) & (s3 * goal_side <= 0)).any(axis=1)


def test_sight_test_one_wall_at_a_time_is_the_all_pairs_test(world):
    from rvspec.nav.model.world import SegmentSet, _crosses_walls

    grid = world.field_grid(0.5, 0.6)
    rng = np.random.default_rng(4)
    goals = list(world.nodes.values())[::6] + [tuple(rng.uniform((0, 0), (104, 59))) for _ in range(2)]
    # a wall's own end points and points on its line: the collinear cases, where the test's
    # "<= 0" counts touching as crossing
    ax, ay, bx, by = world.walls.segments[3]
    goals += [(ax, ay), (bx, by), (2 * bx - ax, 2 * by - ay)]
    for goal in goals:
        got = _crosses_walls(grid.free_x, grid.free_y, goal, world.walls)
        assert np.array_equal(got, _crosses_walls_all_pairs(grid.free_x, grid.free_y, goal, world.walls)), goal
    # points exactly on a wall's line, a grid of integers with walls along it
    walls = SegmentSet(np.array([(0.0, 0.0, 4.0, 0.0), (6.0, 0.0, 9.0, 0.0), (2.0, -3.0, 2.0, 3.0)]))
    xs, ys = (a.ravel().astype(float) for a in np.meshgrid(np.arange(-2, 12), np.arange(-4, 5)))
    for goal in [(5.0, 0.0), (0.0, 0.0), (11.0, 0.0), (2.0, 1.0), (3.0, -2.0)]:
        assert np.array_equal(_crosses_walls(xs, ys, goal, walls), _crosses_walls_all_pairs(xs, ys, goal, walls))


def test_distance_fields_with_the_grid_rows_built_once_are_the_graph_from_scratch(world):
    # the grid graph's rows are kept between fields: the same distances, bit for bit, as
    # Dijkstra on the graph put together from the move edges for each goal
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    grid = world.field_grid(0.5, 0.6)
    n = grid.gx.size
    src, dst, w = grid._edges
    for goal in [(31.75, 25.15), (80.0, 10.0), (7.5, 22.5)]:
        seeds = grid.seeds(goal)
        start = np.full(grid.gx.shape, np.inf)
        start[seeds] = np.hypot(grid.gx[seeds] - goal[0], grid.gy[seeds] - goal[1])
        cells = np.flatnonzero(seeds)
        graph = csr_matrix(
            (np.concatenate([w, start.ravel()[cells] + 1.0]),
             (np.concatenate([src, np.full(cells.size, n)]), np.concatenate([dst, cells]))),
            shape=(n + 1, n + 1),
        )
        scratch = (dijkstra(graph, directed=True, indices=n)[:n] - 1.0).reshape(grid.gx.shape)
        assert np.array_equal(grid.shortest(seeds, start), scratch)


def _interpolate_per_axis(field, grids, x, y, lane=None):
    """Bilinear reading with x and y worked out one after the other (the reference of the
    fields' `_interpolate`, which does both axes in one array)."""
    fx = np.minimum(np.maximum((np.asarray(x, dtype=float) - field.x0) / field.res, 0.0), field.nx - 1.000001)
    fy = np.minimum(np.maximum((np.asarray(y, dtype=float) - field.y0) / field.res, 0.0), field.ny - 1.000001)
    shape = fx.shape
    fx, fy = fx.ravel(), fy.ravel()
    i, j = fy.astype(np.intp), fx.astype(np.intp)
    ty, tx = fy - i, fx - j
    corners = (i * field.nx + j) + np.array([0, 1, field.nx, field.nx + 1])[:, None]
    sx, sy = 1 - tx, 1 - ty
    w = np.stack([sx * sy, tx * sy, sx * ty, tx * ty])
    if lane is not None:
        same = field.lane_code.ravel()[corners] == np.ravel(lane)
        masked = w * same
        total = masked.sum(axis=0)
        ok = total > 0
        w = np.where(ok, masked / np.where(ok, total, 1.0), w)
    flat = grids.reshape(grids.shape[:-2] + (-1,))
    return (flat[..., corners] * w).sum(axis=-2).reshape(grids.shape[:-2] + shape)


def test_field_reading_is_the_per_axis_reading_bit_for_bit(world):
    field = DistanceField(world, (31.75, 25.15), 0.5, 0.6)
    rng = np.random.default_rng(6)
    x = rng.uniform(-3, 107, (40, 9))
    y = rng.uniform(-3, 62, (40, 9))
    lane = world.lane_code(x, y)
    assert np.array_equal(field(x, y), _interpolate_per_axis(field, field.grid, x, y))
    assert np.array_equal(field.way_and_distance(x, y, lane), _interpolate_per_axis(field, field.way, x, y, lane))
    assert float(field(20.0, 25.15)) == float(_interpolate_per_axis(field, field.grid, 20.0, 25.15))


def _distance_points_outer(segs, x, y):
    """`SegmentSet.distance` with the points as the outer axis and the minimum over an inner
    axis of segments (its former layout): the reference of the segments-outer one."""
    px = np.asarray(x, dtype=float)[..., None]
    py = np.asarray(y, dtype=float)[..., None]
    rx = px - segs.ax
    ry = py - segs.ay
    t = np.minimum(np.maximum((rx * segs.dx + ry * segs.dy) * segs.inv_length2, 0.0), 1.0)
    ex = rx - t * segs.dx
    ey = ry - t * segs.dy
    return np.sqrt(np.min(ex * ex + ey * ey, axis=-1))


def test_wall_distance_with_segments_outer_is_the_points_outer_layout_bit_for_bit(world, points):
    x, y = points
    rng = np.random.default_rng(4)
    for segs in (world.walls, world.walls_near(46.0, 28.0, 12.0), world.walls.subset(np.array([3]))):
        for shape in ((2000,), (40, 10), (1,), (0,)):
            k = int(np.prod(shape))
            px, py = x[:k].reshape(shape), y[:k].reshape(shape)
            got = segs.distance(px, py)
            assert got.shape == shape and got.tobytes() == _distance_points_outer(segs, px, py).tobytes()
        # on a wall's end and on a wall itself (distance 0)
        a = segs.segments[int(rng.integers(len(segs)))]
        px = np.array([a[0], 0.5 * (a[0] + a[2])])
        py = np.array([a[1], 0.5 * (a[1] + a[3])])
        assert segs.distance(px, py).tobytes() == _distance_points_outer(segs, px, py).tobytes()


def test_wall_subset_is_the_segments_picked(world):
    pick = np.array([0, 5, 7, len(world.walls) - 1])
    part = world.walls.subset(pick)
    for name in ("segments", "ax", "ay", "dx", "dy", "inv_length2"):
        assert np.array_equal(getattr(part, name), getattr(world.walls, name)[pick]), name
    again = part.subset(np.array([1, 3]))
    assert np.array_equal(again.segments, world.walls.segments[pick[[1, 3]]])


def _polygon_points_outer(x, y, edges, bbox):
    """`points_in_polygon` with the parity over an inner axis of edges (its former layout)."""
    shape = np.shape(x)
    px, py = np.ravel(x), np.ravel(y)
    out = np.zeros(px.size, dtype=bool)
    idx = np.flatnonzero((px >= bbox[0]) & (px <= bbox[2]) & (py >= bbox[1]) & (py <= bbox[3]))
    px, py = px[idx, None], py[idx, None]
    x1, y1, x2, y2 = edges[:, 0], edges[:, 1], edges[:, 2], edges[:, 3]
    dy = y2 - y1
    slope = np.where(dy != 0, (x2 - x1) / np.where(dy != 0, dy, 1.0), 0.0)
    out[idx] = np.bitwise_xor.reduce(((y1 > py) != (y2 > py)) & (px < x1 + (py - y1) * slope), axis=1)
    return out.reshape(shape)


def test_polygon_test_with_edges_outer_is_the_points_outer_layout(world, points):
    x, y = points
    for region in world.regions.values():
        if region.edges is None:
            continue
        # the polygon's own vertices are among the points
        px = np.concatenate([x[:3000], region.edges[:, 0]]).reshape(-1, 1)
        py = np.concatenate([y[:3000], region.edges[:, 1]]).reshape(-1, 1)
        assert np.array_equal(region.contains(px, py), _polygon_points_outer(px, py, region.edges, region.bbox))


def test_map_cells_are_the_per_axis_computation(world, points):
    index = world.index
    x, y = points
    # on and just off every edge of the grid, and far off it
    xe = index.x0 + index.res * np.array([-1e-9, 0.0, index.nx - 1e-9, index.nx, -50.0, 1e3, 0.5])
    ye = index.y0 + index.res * np.array([-1e-9, 0.0, index.ny - 1e-9, index.ny, -50.0, 1e3, 0.5])
    ex, ey = (a.ravel() for a in np.meshgrid(xe, ye))
    for px, py in ((x, y), (ex, ey), (x[:300].reshape(30, 10), y[:300].reshape(30, 10))):
        i = np.floor((py - index.y0) / index.res).astype(np.intp)
        j = np.floor((px - index.x0) / index.res).astype(np.intp)
        ok = (i >= 0) & (i < index.ny) & (j >= 0) & (j < index.nx)
        want = np.where(ok, i * index.nx + j, -1)
        got = index.cells(px, py)
        assert got.shape == want.shape and np.array_equal(got, want)
        assert all(index.cell(float(a), float(b)) == c for a, b, c in zip(px.ravel()[:200], py.ravel()[:200],
                                                                          got.ravel()[:200], strict=True))


def test_one_point_wall_distance_is_the_array_distance_bit_for_bit(world, points, monkeypatch):
    x, y = points
    segs = world.walls
    ends = segs.segments[:, :2]
    px = np.concatenate([x[:1500], ends[:, 0], [-1e6, 1e6]])
    py = np.concatenate([y[:1500], ends[:, 1], [0.0, 0.0]])
    want = segs.distance(px, py)
    assert [segs.distance_to(float(a), float(b)) for a, b in zip(px, py, strict=True)] == want.tolist()
    assert world.walls.subset(np.array([], dtype=int)).distance_to(1.0, 2.0) == math.inf
    monkeypatch.setattr(type(segs), "SCALAR_LIMIT", 0)  # the numpy path of large maps
    assert [segs.distance_to(float(a), float(b)) for a, b in zip(px[:50], py[:50], strict=True)] == want[:50].tolist()


@pytest.mark.parametrize("goal", [(31.75, 25.15), (80.0, 10.0), (7.5, 22.5)])
def test_field_reading_of_one_point_is_the_array_reading_bit_for_bit(world, goal):
    # one point given as Python numbers is read on Python floats (`_read_point`): the same
    # number as the array path, with and without a lane, on and off the grid, near lane edges
    field = DistanceField(world, goal, 0.5, 0.6)
    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-3, 107, 400), rng.uniform(8, 36, 400), np.arange(0, 102.5, 0.5)])
    y = np.concatenate([rng.uniform(-3, 62, 400), rng.uniform(20, 37, 400), np.full(205, 28.8)])
    lanes = world.lane_code(x, y)
    grid = field._interpolate(field.grid, x, y)
    by_lane = field._interpolate(field.grid, x, y, lanes)
    for k in range(x.size):
        px, py = float(x[k]), float(y[k])
        one = field(px, py)
        assert one.__class__ is np.float64 and one == grid[k] and np.signbit(one) == np.signbit(grid[k])
        for lane in (int(lanes[k]), 1, 2):
            expected = by_lane[k] if lane == lanes[k] else field._interpolate(field.grid, x[k:k + 1], y[k:k + 1],
                                                                              np.array([lane]))[0]
            assert field(px, py, lane) == expected
    assert field(40, 30) == field._interpolate(field.grid, np.array([40.0]), np.array([30.0]))[0]
