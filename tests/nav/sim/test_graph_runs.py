"""Runs on route graphs from Nav2 (GeoJSON) and graphs made from the map, each checked by a
check of its own that uses none of rvspec's world code: shapely distances from the recorded
positions to the wall lines, or to the squares of the occupied cells read from the map's
image; robot-to-robot centre distances; headings inside the one-way lanes.

Default suite: 20 s of each scenario. Under `-m deep`: 600 s, with the rounds asked of them
(the office with a generated graph, on walls and on a grid: at least 3 per robot).
"""

from __future__ import annotations

import csv
import itertools
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import shapely

from rvspec.nav.model.occupancy import load_occupancy
from rvspec.nav.model.route_graph import graph_from_geojson, graph_to_geojson_text, parse_json_text
from rvspec.nav.model.scenario import load_scenario
from rvspec.nav.sim.simulate import run_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
# the lanes' heading bands of specs/safety.rv (going_east, going_west): within 15 degrees
LANE_BAND = 15.0


def obstacles(scenario):
    """The obstacles as shapely geometry, built here from the scenario's own data: the wall
    lines, or the squares of the occupied cells (of the map's image, read again) that touch a
    free cell, and the frame around the grid."""
    if scenario.map.occupancy is None:
        x0, y0, x1, y1 = scenario.map.bounds
        return shapely.union_all([shapely.MultiLineString([list(w) for w in scenario.map.walls]),
                                  shapely.box(x0, y0, x1, y1).exterior])
    from scipy import ndimage

    occ = load_occupancy(scenario.map.occupancy.path)
    framed = np.pad(occ.occupied, 1, constant_values=True)
    edge = framed & ndimage.binary_dilation(~framed, structure=np.ones((3, 3)))
    ii, jj = np.nonzero(edge)
    res, (ox, oy) = occ.resolution, occ.origin
    x, y = ox + (jj - 1) * res, oy + (ii - 1) * res
    return shapely.union_all(shapely.box(x, y, x + res, y + res))


def independent_check(scenario, out: Path) -> dict:
    walls = obstacles(scenario)
    radius = {r.name: r.radius for r in scenario.robots}
    margin = scenario.planner.safety_margin
    lanes = {name: (shapely.union_all([shapely.Polygon(p) for p in ow.polygons]), ow.heading_deg)
             for name, ow in scenario.map.oneway.items()}
    by_time = defaultdict(list)
    was_inside: dict[tuple[str, str], bool] = {}
    least = math.inf
    contacts = breaches = wrong_way = 0
    with open(out / "trajectories.csv", newline="") as f:
        for row in csv.DictReader(f):
            x, y, h = float(row["x"]), float(row["y"]), float(row["heading_deg"])
            name = row["robot"]
            gap = walls.distance(shapely.Point(x, y)) - radius[name]
            least = min(least, gap)
            contacts += gap <= 0
            breaches += gap < margin
            for lane_name, (lane, heading) in lanes.items():
                inside = lane.contains(shapely.Point(x, y))
                # OWE/OWW: `going since entered`: the heading binds from the step after the
                # robot entered (at the entering step itself `since` holds by its right side)
                if inside and was_inside.get((name, lane_name)):
                    wrong_way += abs((h - heading + 180) % 360 - 180) >= LANE_BAND
                was_inside[(name, lane_name)] = inside
            by_time[row["time"]].append((name, x, y))
    robot_contacts = robot_breaches = 0
    for group in by_time.values():
        for (a, ax, ay), (b, bx, by) in itertools.combinations(group, 2):
            d = math.dist((ax, ay), (bx, by)) - radius[a] - radius[b]
            robot_contacts += d <= 0
            robot_breaches += d < margin
    return {"contacts": contacts + robot_contacts, "margin_breaches": breaches + robot_breaches,
            "wrong_way": wrong_way, "least_wall_gap": least}


def _run(name, tmp_path, duration):
    path = SCENARIOS / f"{name}.yaml"
    metrics = run_scenario(path, duration=duration, out_dir=tmp_path, progress=False)
    check = independent_check(load_scenario(path), tmp_path)
    assert check["contacts"] == 0 and check["margin_breaches"] == 0 and check["wrong_way"] == 0, check
    assert all(m["violations"] == 0 for m in metrics["robots"].values()), metrics
    return metrics, check


@pytest.mark.parametrize("name", ["turtlebot3_world", "turtlebot3_world_generated", "office_generated",
                                  "office_grid_generated"])
def test_short_runs_are_clean(tmp_path, name):
    _run(name, tmp_path, 20)


def test_generated_grid_graph_round_trips():
    sc = load_scenario(SCENARIOS / "turtlebot3_world_generated.yaml")
    assert sc.graph.origin == "generated"
    text = graph_to_geojson_text(sc.graph, sc.name)
    back = graph_from_geojson(parse_json_text(text, "x"), "x")
    assert back.nodes == sc.graph.nodes and back.edges == sc.graph.edges
    assert graph_to_geojson_text(back, sc.name) == text


@pytest.mark.deep
@pytest.mark.parametrize("name", ["office_generated", "office_grid_generated"])
def test_office_generated_600_s(tmp_path, name):
    metrics, _ = _run(name, tmp_path, None)
    assert all(m["rounds"] >= 3 for m in metrics["robots"].values()), metrics


@pytest.mark.deep
@pytest.mark.parametrize("name", ["turtlebot3_world", "turtlebot3_world_generated"])
def test_turtlebot3_world_600_s(tmp_path, name):
    metrics, _ = _run(name, tmp_path, None)
    assert all(m["rounds"] >= 1 for m in metrics["robots"].values()), metrics
