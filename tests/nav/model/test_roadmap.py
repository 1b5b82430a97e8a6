"""Route graphs made from the map (rvspec.nav.model.roadmap), checked independently with
shapely and networkx: every edge keeps the footprint and margin clear of the obstacles (the
walls, or the occupied cells' squares), doors are where the route layer finds them, one-way
lanes are crossed only their way, every location is reachable from every start, and the
same map gives the same graph. Tuned on the office; the random halls and grids and the
turtlebot3 world are not."""

from __future__ import annotations

import math
import random
import types
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
import shapely
import yaml

from rvspec.nav.model import roadmap
from rvspec.nav.model.route_graph import graph_from_geojson, graph_to_geojson_text, parse_json_text
from rvspec.nav.model.scenario import ScenarioError, load_scenario, parse_scenario
from rvspec.nav.model.world import World

ROOT = Path(__file__).resolve().parents[3]
OFFICE_GENERATED = ROOT / "scenarios" / "office_generated.yaml"
TB3_MAP = ROOT / "scenarios" / "maps" / "turtlebot3_world.yaml"


@pytest.fixture(scope="module")
def office():
    return load_scenario(OFFICE_GENERATED)


def footprint(sc) -> float:
    return max(r.radius for r in sc.robots) + sc.planner.safety_margin


def wall_geometry(map_spec):
    x0, y0, x1, y1 = map_spec.bounds
    return shapely.union_all([shapely.MultiLineString([list(w) for w in map_spec.walls]),
                              shapely.box(x0, y0, x1, y1).exterior])


def graph_edges_without_locations(graph, locations):
    return [(a, b) for a, b in graph.edges if a not in locations and b not in locations]


def test_office_edges_keep_the_footprint_clear_of_the_walls(office):
    walls = wall_geometry(office.map)
    g = office.graph
    for a, b in graph_edges_without_locations(g, office.map.locations):
        gap = shapely.LineString([g.nodes[a], g.nodes[b]]).distance(walls)
        assert gap > footprint(office), (a, b, gap)


def test_office_doors_are_the_gaps_the_route_layer_finds(office):
    """The seven office doors (wall gaps of 5 dm), each a node the route layer takes for a
    door, at the gap's middle."""
    world = World.from_scenario(office)
    doors = world.doors(1.25)
    gaps = {(7.5, 22.3), (7.5, 35.3), (22.5, 7.5), (53.0, 7.5), (72.5, 35.3), (94.9, 35.3), (94.9, 22.3)}
    found = {tuple(round(v, 6) for v in d.position) for d in doors.values()}
    assert found == gaps
    for name in doors:
        assert office.graph.metadata(name)["kind"] == "door"
        assert office.graph.metadata(name)["width"] == pytest.approx(5.0)


def test_office_lanes_are_crossed_only_their_way(office):
    """Every edge that touches a one-way lane is one-way and heads within 45 degrees of the
    lane's heading (inside it, or into or out of it)."""
    g = office.graph
    edges = set(g.edges)
    touching = 0
    for ow in office.map.oneway.values():
        lane = shapely.union_all([shapely.Polygon(p) for p in ow.polygons])
        h = math.radians(ow.heading_deg)
        for a, b in g.edges:
            (ax, ay), (bx, by) = g.nodes[a], g.nodes[b]
            if not shapely.LineString([(ax, ay), (bx, by)]).intersects(lane):
                continue
            touching += 1
            assert (b, a) not in edges, (a, b)
            cos = ((bx - ax) * math.sin(h) + (by - ay) * math.cos(h)) / math.dist((ax, ay), (bx, by))
            assert cos >= math.sqrt(0.5) - 1e-9, (a, b, ow.name)
    assert touching >= 4 * 3  # four lane pieces, each a chain with a way in and out


def test_office_every_location_reachable_from_every_start(office):
    g = nx.DiGraph(list(office.graph.edges))
    assert nx.is_strongly_connected(g)
    world = World.from_scenario(office)
    walls = world.walls_geometry
    for rb in office.robots:
        seen = [n for n, p in office.graph.nodes.items()
                if not shapely.LineString([rb.start[:2], p]).intersects(walls)]
        assert seen
        for loc in office.map.locations:
            assert any(nx.has_path(g, n, loc) for n in seen)


def test_generation_is_deterministic_and_round_trips(office):
    again = load_scenario(OFFICE_GENERATED).graph
    text = graph_to_geojson_text(office.graph, "office_generated")
    assert graph_to_geojson_text(again, "office_generated") == text
    back = graph_from_geojson(parse_json_text(text, "x"), "x")
    assert back.nodes == office.graph.nodes and back.edges == office.graph.edges
    assert graph_to_geojson_text(back, "office_generated") == text


def test_nodes_are_named_by_position(office):
    names = [n for n in office.graph.nodes if n not in office.map.locations]
    assert names == [f"n{k}" for k in range(1, len(names) + 1)]
    keys = [(round(office.graph.nodes[n][1], 9), round(office.graph.nodes[n][0], 9)) for n in names]
    assert keys == sorted(keys)


# --- maps nobody tuned on ---------------------------------------------------------------

def hall(seed: int):
    """A random hall split by a wall with one door, and a few boxes (walls closed around),
    as raw scenario map data plus two points on either side."""
    rng = random.Random(seed)
    width, height = rng.uniform(40, 70), rng.uniform(25, 45)
    split = rng.uniform(0.35, 0.65) * width
    door_w = rng.uniform(3.2, 7.8)  # between a robot's footprint and 6.4 R (R = 1.25)
    door_y = rng.uniform(door_w / 2 + 4, height - door_w / 2 - 4)
    walls = [[[0, 0], [width, 0], [width, height], [0, height], [0, 0]],
             [[split, 0], [split, door_y - door_w / 2]], [[split, door_y + door_w / 2], [split, height]]]
    for _ in range(rng.randint(1, 3)):
        side = rng.choice([0, 1])
        lo, hi = (3, split - 9) if side == 0 else (split + 3, width - 9)
        if hi <= lo:
            continue
        bx, by = rng.uniform(lo, hi), rng.uniform(3, height - 9)
        s = rng.uniform(2, 6)
        walls.append([[bx, by], [bx + s, by], [bx + s, by + s], [bx, by + s], [bx, by]])
    data = {"bounds": [0, 0, width, height], "walls": walls}
    return data, (split, door_y), door_w


@pytest.mark.parametrize("seed", range(8))
def test_random_halls(seed):
    """Edges clear of the walls by the footprint; the door found as a door in its gap (when
    a footprint with cells to spare fits through it and the hall opens out behind it on both
    sides); both sides joined through it."""
    from rvspec.nav.model.scenario import _parse_map, _Reader

    data, door, door_w = hall(seed)
    m = _parse_map(_Reader("hall"), data)
    radius, margin = 1.25, 0.25
    g = roadmap.generate_graph(m, radius, margin)
    walls = wall_geometry(m)
    for a, b in g.edges:
        assert shapely.LineString([g.nodes[a], g.nodes[b]]).distance(walls) > radius + margin
    assert nx.is_strongly_connected(nx.DiGraph(list(g.edges)))
    res = radius / 5
    # a door when the footprint fits through with cells to spare and the hall opens out on
    # both sides (a box right behind it makes a narrow stretch instead)
    step = door_w + radius
    opens = all(walls.distance(shapely.Point(door[0] + s * step, door[1])) >= 0.75 * door_w for s in (1, -1))
    if door_w > 2 * (radius + margin) + 4 * res and opens:
        doors = World(m, g.nodes).doors(radius)
        at = [d for d in doors.values() if math.dist(d.position, door) < 1e-6]
        assert at, (door, door_w, [d.position for d in doors.values()])
        xs = [p[0] for p in g.nodes.values()]
        assert min(xs) < door[0] < max(xs)  # nodes on both sides, joined (strongly connected)


def grid_map(occupied: np.ndarray, res: float, origin=(0.0, 0.0)):
    occ = types.SimpleNamespace(occupied=occupied, resolution=res, origin=origin)
    h, w = occupied.shape
    bounds = (origin[0], origin[1], origin[0] + w * res, origin[1] + h * res)
    return types.SimpleNamespace(occupancy=occ, walls=(), oneway={}, locations={}, rooms={}, bounds=bounds)


def occupied_squares(occupied: np.ndarray, res: float, origin) -> np.ndarray:
    """The squares of the occupied cells next to a free one (a segment between free points
    that meets the occupied area meets one of these), and every cell beyond the grid's edge."""
    from scipy import ndimage

    framed = np.pad(occupied, 1, constant_values=True)
    edge = framed & ndimage.binary_dilation(~framed, structure=np.ones((3, 3)))
    ii, jj = np.nonzero(edge)
    x = origin[0] + (jj - 1) * res
    y = origin[1] + (ii - 1) * res
    return shapely.box(x, y, x + res, y + res)


def assert_grid_graph_clear(g, occupied, res, origin, width):
    squares = occupied_squares(occupied, res, origin)
    tree = shapely.STRtree(squares)
    for a, b in g.edges:
        line = shapely.LineString([g.nodes[a], g.nodes[b]])
        near = tree.query(line.buffer(width))
        gap = float(shapely.distance(squares[near], line).min()) if len(near) else math.inf
        assert gap > width, (a, b, gap)


@pytest.mark.parametrize("seed", range(6))
def test_random_grids(seed):
    """Random occupancy grids (boxes and discs on a frame): edges clear of every occupied
    cell's square by the footprint, checked with shapely alone."""
    rng = np.random.default_rng(seed)
    h, w = rng.integers(60, 120), rng.integers(60, 120)
    res = float(rng.choice([0.05, 0.1]))
    occ = np.zeros((h, w), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    ii, jj = np.mgrid[0:h, 0:w]
    for _ in range(rng.integers(3, 9)):
        ci, cj, r = rng.integers(0, h), rng.integers(0, w), rng.integers(2, 9)
        if rng.random() < 0.5:
            occ |= (ii - ci) ** 2 + (jj - cj) ** 2 <= r * r
        else:
            occ[max(ci - r, 0):ci + r, max(cj - 2, 0):cj + 2 * r] = True
    origin = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)))
    radius, margin = 0.2 * res / 0.05, 0.05
    g = roadmap.generate_graph(grid_map(occ, res, origin), radius, margin)
    if g.edges:
        assert_grid_graph_clear(g, occ, res, origin, radius + margin)


def test_turtlebot3_world_generated_graph_is_clear_and_connected():
    from rvspec.nav.model.occupancy import load_occupancy

    occ = load_occupancy(TB3_MAP)
    m = grid_map(occ.occupied, occ.resolution, occ.origin)
    g = roadmap.generate_graph(m, 0.1, 0.05)
    assert len(g.nodes) >= 10
    assert nx.is_strongly_connected(nx.DiGraph(list(g.edges)))
    assert_grid_graph_clear(g, occ.occupied, occ.resolution, occ.origin, 0.15)


def test_a_narrow_corridor_is_a_passage():
    """Two halls on a grid joined by a corridor 4 dm wide and 20 dm long (narrower than
    6.4 R): nodes at its two mouths, 3 R out in the halls, joined by an edge along it."""
    res = 0.25
    occ = np.ones((80, 240), dtype=bool)  # 60 x 20 dm
    occ[4:76, 4:80] = False  # west hall
    occ[4:76, 160:236] = False  # east hall
    occ[32:48, 80:160] = False  # the corridor, y 8..12, x 20..40
    g = roadmap.generate_graph(grid_map(occ, res), 1.25, 0.25)
    passages = sorted((n for n in g.nodes if g.metadata(n)["kind"] == "passage"), key=lambda n: g.nodes[n][0])
    assert len(passages) == 2
    (xa, ya), (xb, yb) = g.nodes[passages[0]], g.nodes[passages[1]]
    assert 12 < xa < 20 and 40 < xb < 48 and abs(ya - 10) < 0.5 and abs(yb - 10) < 0.5
    assert g.metadata(passages[0])["width"] <= 4.0 + 2 * res
    path = nx.shortest_path(nx.DiGraph(list(g.edges)), passages[0], passages[1])
    assert len(path) == 2  # one straight edge through the corridor
    assert_grid_graph_clear(g, occ, res, (0.0, 0.0), 1.5)


def test_a_map_without_room_for_a_graph_is_an_error(tmp_path):
    data = yaml.safe_load(OFFICE_GENERATED.read_text())
    data["robot_defaults"]["radius"] = 3.0  # wider than every door and the hallway's lanes
    data["robots"] = [{"name": "G1", "start": [20, 46, 90], "mission": "M1"}]
    for key in ("trajectory", "route", "mission"):
        data["specs"][key]["file"] = str(ROOT / "specs" / Path(data["specs"][key]["file"]).name)
    with pytest.raises(ScenarioError, match=r"map.locations.A: unreachable|map.locations.\w+: no point"):
        parse_scenario(data, file="s.yaml")


def test_thinning_keeps_the_parts_and_leaves_lines():
    rng = np.random.default_rng(3)
    from scipy import ndimage

    for _ in range(5):
        mask = ndimage.binary_opening(rng.random((80, 90)) < 0.55, iterations=2)
        skel = roadmap.thin(mask)
        assert not (skel & ~mask).any()
        eight = np.ones((3, 3))
        _, before = ndimage.label(mask, structure=eight)
        _, after = ndimage.label(skel, structure=eight)
        assert after == before
        # one cell wide: no 2 x 2 block of skeleton cells
        blocks = skel[:-1, :-1] & skel[1:, :-1] & skel[:-1, 1:] & skel[1:, 1:]
        assert not blocks.any()
