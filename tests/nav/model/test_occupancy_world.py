"""A world on an occupancy grid: the distance bound is safe against brute force over the
occupied squares, sight lines are conservative, the map index labels as the exact test does,
doors are found, and the scenario checks hold on grids."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rvspec.nav.model.occupancy import (
    GridObstacles,
    OccupancyMap,
    load_occupancy,
    occupied_geometry,
)
from rvspec.nav.model.scenario import ScenarioError, load_scenario, parse_scenario
from rvspec.nav.model.world import World
from rvspec.nav.sim.audit import Obstacles
from rvspec.nav.trajectory.labelling import Labeller, MovingObstacles

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"


def grid_of(occupied, res=0.1, origin=(0.0, 0.0)) -> OccupancyMap:
    occupied = np.asarray(occupied, dtype=bool)
    return OccupancyMap(Path("test.yaml"), Path("test.pgm"), res, origin,
                        np.where(occupied, 100, 0).astype(np.int8), occupied)


def brute_distance(grid: OccupancyMap, x, y) -> np.ndarray:
    """Exact distance from each point to the union of the occupied squares and the grid's
    outside, over every occupied cell (its own arithmetic: no transform, no tree)."""
    res = grid.resolution
    ox, oy = grid.origin
    ii, jj = np.nonzero(grid.occupied)
    lo_x, lo_y = ox + jj * res, oy + ii * res
    px, py = np.asarray(x)[:, None], np.asarray(y)[:, None]
    dx = np.maximum(np.maximum(lo_x - px, px - (lo_x + res)), 0.0)
    dy = np.maximum(np.maximum(lo_y - py, py - (lo_y + res)), 0.0)
    d = np.sqrt(dx * dx + dy * dy).min(axis=1) if ii.size else np.full(px.shape[0], np.inf)
    x0, y0, x1, y1 = grid.bounds
    px, py = px[:, 0], py[:, 0]
    inside = (px > x0) & (px < x1) & (py > y0) & (py < y1)
    to_edge = np.minimum.reduce([px - x0, x1 - px, py - y0, y1 - py])
    return np.where(inside, np.minimum(d, to_edge), 0.0)


grids = st.builds(
    lambda cells, res, ox, oy: grid_of(np.array(cells), res, (ox, oy)),
    st.integers(3, 14).flatmap(lambda h: st.integers(3, 14).flatmap(
        lambda w: st.lists(st.lists(st.booleans(), min_size=w, max_size=w), min_size=h, max_size=h))),
    st.sampled_from([0.03, 0.1, 0.125, 1.0]),
    st.floats(-5, 5), st.floats(-5, 5),
)


@settings(max_examples=80, deadline=None)
@given(grid=grids, seed=st.integers(0, 2**32 - 1))
def test_distance_bound_is_safe_and_within_a_cell_diagonal(grid, seed):
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = grid.bounds
    pad = 2 * grid.resolution
    x = rng.uniform(x0 - pad, x1 + pad, 400)
    y = rng.uniform(y0 - pad, y1 + pad, 400)
    # and points on cell edges and corners, where the cell a point falls in changes
    ex = x0 + rng.integers(0, grid.shape[1] + 1, 100) * grid.resolution
    ey = y0 + rng.integers(0, grid.shape[0] + 1, 100) * grid.resolution
    x, y = np.concatenate([x, ex, ex]), np.concatenate([y, ey, y[:100]])
    obstacles = GridObstacles(grid)
    bound = obstacles.distance(x, y)
    exact = brute_distance(grid, x, y)
    assert (bound <= exact + 1e-9).all()  # never more than the true distance
    # on the grid (off it the bound keeps falling with the distance from the grid's edge cell)
    on = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
    assert (exact[on] - bound[on] <= math.sqrt(2) * grid.resolution + 1e-9).all()
    scalar = np.array([obstacles.distance_to(a, b) for a, b in zip(x[:50], y[:50], strict=True)])
    assert np.allclose(scalar, bound[:50], rtol=0, atol=1e-12)
    # the audit's distances (a shapely tree of squares) are the exact ones
    assert np.allclose(Obstacles_for(grid).distance(np.column_stack([x, y])), exact, atol=1e-9)


def Obstacles_for(grid):
    class _Scenario:
        class map:
            occupancy = grid
    return Obstacles(_Scenario)


@settings(max_examples=60, deadline=None)
@given(grid=grids, seed=st.integers(0, 2**32 - 1))
def test_sight_test_never_misses_an_occupied_square(grid, seed):
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = grid.bounds
    x = rng.uniform(x0, x1, 200)
    y = rng.uniform(y0, y1, 200)
    goal = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
    got = GridObstacles(grid).crosses(x, y, goal)
    area = occupied_geometry(grid)
    lines = shapely.linestrings(np.stack([np.column_stack([x, y]), np.tile(goal, (200, 1))], axis=1))
    exact = shapely.intersects(lines, area)
    assert (got | ~exact).all()  # every line meeting a square is found


def test_occupied_geometry_is_the_union_of_the_squares():
    rng = np.random.default_rng(3)
    occ = rng.random((30, 40)) < 0.3
    grid = grid_of(occ, 0.5, (1.0, -2.0))
    ii, jj = np.nonzero(occ)
    squares = shapely.union_all(shapely.box(1 + jj * 0.5, -2 + ii * 0.5, 1 + (jj + 1) * 0.5, -2 + (ii + 1) * 0.5))
    area = occupied_geometry(grid)
    assert area.is_valid
    assert shapely.symmetric_difference(area, squares).area < 1e-9


@pytest.fixture(scope="module")
def office_grid():
    return load_scenario(SCENARIOS / "office_grid.yaml")


@pytest.fixture(scope="module")
def grid_world(office_grid):
    return World.from_scenario(office_grid)


def test_office_grid_is_the_office_rasterised(office_grid):
    office = load_scenario(SCENARIOS / "office.yaml")
    grid = office_grid.map.occupancy
    radius = office.robots[0].radius
    assert grid.resolution <= radius / 10
    # every wall point is in an occupied square, so the grid's obstacles cover the walls
    walls = shapely.MultiLineString([list(w) for w in office.map.walls])
    pts = shapely.get_coordinates(shapely.segmentize(walls, grid.resolution / 4))
    assert (Obstacles(office_grid).distance(pts) == 0).all()
    assert office_grid.graph == office.graph and office_grid.robots == office.robots
    assert office_grid.map.locations == office.map.locations and office_grid.map.walls == ()


def test_map_index_labels_as_the_exact_test(grid_world):
    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 104, (200, 100))
    y = rng.uniform(-1, 59, (200, 100))
    lab = Labeller(grid_world, radius=1.25, margin=0.25, clearance_cap=3.0)
    labels = lab.label(x, y, np.zeros(x.shape), grid_world.walls, list(grid_world.regions.values()),
                       MovingObstacles.none(100))
    exact = grid_world.walls.distance(x, y) - 1.25 <= 0.25
    assert np.array_equal(labels.dangerously_close, exact)
    assert labels.dangerously_close.any() and not labels.dangerously_close.all()
    for k in range(0, 200 * 100, 997):
        i, j = divmod(k, 100)
        obs = lab.observe(x[i, j], y[i, j], 0.0, [])
        assert (obs["dangerously_close"] == {"obstacles"}) == bool(exact[i, j])


def test_grid_doors_are_the_offices_doors(grid_world, office_grid):
    vector = World.from_scenario(load_scenario(SCENARIOS / "office.yaml")).doors(1.25)
    doors = grid_world.doors(1.25)
    assert set(doors) == set(vector)
    for name, door in doors.items():
        v = vector[name]
        assert abs(abs(door.normal[0] * v.normal[0] + door.normal[1] * v.normal[1]) - 1) < 1e-9
        # narrower by the rasterised walls and the bound's slack, never wider
        assert v.width - 4 * office_grid.map.occupancy.resolution <= door.width <= v.width


def _office_grid_data():
    return yaml.safe_load((SCENARIOS / "office_grid.yaml").read_text())


def _parse(data):
    return parse_scenario(data, file=str(SCENARIOS / "office_grid.yaml"), base_dir=SCENARIOS)


@pytest.mark.parametrize("change, where, words", [
    (lambda d: d["map"].update(walls=[[[0, 0], [1, 1]]]), "map.walls", "not allowed with map.occupancy"),
    (lambda d: d["map"].update(bounds=[0, 0, 1, 1]), "map.bounds", "not allowed with map.occupancy"),
    (lambda d: d["map"].update(occupancy="maps/none.yaml"), "map.occupancy", "none.yaml: cannot read"),
    (lambda d: d["map"].update(occupancy=3), "map.occupancy", "expected the path"),
    (lambda d: d["map"].update(unknown="maybe"), "map.unknown", "expected 'occupied' or 'free'"),
    (lambda d: d["robots"][0].update(start=[40.05, 50, 0]), "robots[0].start", "is in an obstacle"),
    (lambda d: d["robots"][0].update(start=[41.3, 50, 0]), "robots[0].start", "from an occupied cell"),
    (lambda d: d["map"]["locations"].update(E={"center": [40.1, 45], "radius": 0.5}),
     "map.locations.E.center", "from the occupied cells: a robot (radius 1.25) cannot stand at it"),
    (lambda d: d["map"]["locations"].update(E={"center": [41.5, 45], "radius": 0.1}), "map.locations.E",
     "no point of it"),
])
def test_grid_scenario_errors_are_located(change, where, words):
    data = _office_grid_data()
    change(data)
    with pytest.raises(ScenarioError) as e:
        _parse(data)
    msg = str(e.value)
    assert f"office_grid.yaml: {where}:" in msg and words in msg, msg


def test_unreachable_location_and_walled_in_start_on_a_grid(tmp_path):
    # a closed box in the middle of an open grid: a location in it is cut off from the graph
    occ = np.zeros((100, 100), dtype=bool)
    occ[40:60, 40] = occ[40:60, 59] = occ[40, 40:60] = occ[59, 40:60] = True
    from tests.nav.model.test_occupancy import write_map, write_pgm

    write_pgm(tmp_path / "map.pgm", np.where(occ[::-1], 0, 254))
    write_map(tmp_path, resolution=0.1, origin="[0.0, 0.0, 0.0]")
    data = _office_grid_data()
    data["map"] = {"occupancy": "map.yaml", "locations": {"A": {"center": [2, 2], "radius": 0.5},
                                                          "B": {"center": [5, 5], "radius": 0.5}}}
    # B, in the box, only leads away: no way over the graph to it
    data["graph"] = {"nodes": {"A": "location", "B": "location", "N": [2, 8]}, "twoway": [["A", "N"]],
                     "directed": [["B", "N"]]}
    data["robots"] = [{"name": "G1", "start": [8, 8, 0], "mission": "M1"}]
    data["robot_defaults"] = {"radius": 0.2, "max_speed": 0.5, "max_accel": 0.5, "max_turn_rate": 120,
                              "max_turn_accel": 240}
    data["planner"].update(safety_margin=0.05, clearance_cap=0.3, waypoint_radius=0.25, grid_resolution=0.1)
    data["specs"] = {k: dict(v, file=str(SCENARIOS / v["file"])) for k, v in data["specs"].items()}
    data["specs"]["mission"]["missions"] = ["M1"]
    data["specs"]["mission"].pop("titles")
    with pytest.raises(ScenarioError, match=r"s.yaml: map.locations.B: unreachable for robots\[0\]"):
        parse_scenario(data, file="s.yaml", base_dir=tmp_path)
    data["graph"]["twoway"].append(["N", "B"])
    data["graph"].pop("directed")
    data["map"]["locations"]["B"]["center"] = [8, 2]
    assert parse_scenario(data, file="s.yaml", base_dir=tmp_path).map.occupancy.shape == (100, 100)
    data["robots"][0]["start"] = [5, 5, 0]  # inside the closed box
    with pytest.raises(ScenarioError, match=r"s.yaml: robots\[0\].start: \(5.0, 5.0\) is walled in"):
        parse_scenario(data, file="s.yaml", base_dir=tmp_path)


def test_unknown_free_opens_unknown_cells(tmp_path):
    from tests.nav.model.test_occupancy import write_map, write_pgm

    write_pgm(tmp_path / "map.pgm", [[205] * 6, [254] * 6])
    occupied = load_occupancy(write_map(tmp_path)).occupied
    free = load_occupancy(write_map(tmp_path), unknown="free").occupied
    assert occupied[1].all() and not free.any()
