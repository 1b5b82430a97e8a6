"""The scenario schema: the office file matches the paper, bad files give clear errors."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import shapely
import yaml

from rvspec.nav.model.scenario import ScenarioError, load_scenario, parse_scenario

OFFICE = Path(__file__).resolve().parents[3] / "scenarios" / "office.yaml"

# docs/office-map.md, by figure id
FIGURE_IDS = {
    "01": "D1", "02": "D4", "03": "D5", "04": "D6A", "05": "D2", "06": "D3", "07": "D6B",
    "08": "N08", "09": "N09", "10": "N10", "11": "N11", "12": "N12", "13": "N13", "14": "N14",
    "15": "N15", "a": "A", "b": "B", "c": "C", "d": "D",
}
DIRECTED = ("14->12 12->01 12->13 12->02 02->13 13->15 15->09 09->11 11->07 04->14 04->09 15->14 "
            "08->14 10->08 11->10 08->09 06->10 11->06 10->05 05->08 08->04 01->13 07->10 15->04")
TWO_WAY = "01-02 02-03 04-07 07-06 01-d 05-b 07-a 04-a 03-c"


def test_office_graph_is_the_papers(office):
    expected = set()
    for e in DIRECTED.split():
        a, b = e.split("->")
        expected.add((FIGURE_IDS[a], FIGURE_IDS[b]))
    for e in TWO_WAY.split():
        a, b = e.split("-")
        expected |= {(FIGURE_IDS[a], FIGURE_IDS[b]), (FIGURE_IDS[b], FIGURE_IDS[a])}
    assert set(office.graph.edges) == expected
    assert len(office.graph.edges) == 24 + 2 * 9
    assert office.graph.nodes["N12"] == (13.25, 31.65)
    assert office.graph.nodes["D6B"] == (94.9, 22.5)
    assert office.graph.nodes["A"] == (80.0, 10.0)


def test_office_map_is_the_papers(office):
    m = office.map
    assert m.bounds == (0, 0, 102.4, 57.6)
    walls = shapely.MultiLineString([list(w) for w in m.walls])
    # the doors are gaps 5 wide: their centres are free, their jambs are walls
    for centre, along in [((7.5, 22.3), (1, 0)), ((22.5, 7.5), (0, 1)), ((7.5, 35.3), (1, 0)),
                          ((53, 7.5), (0, 1)), ((94.9, 22.3), (1, 0)), ((72.5, 35.3), (1, 0)),
                          ((94.9, 35.3), (1, 0))]:
        assert walls.distance(shapely.Point(centre)) == pytest.approx(2.5, abs=1e-9)
        jamb = (centre[0] + 2.5 * along[0], centre[1] + 2.5 * along[1])
        assert walls.distance(shapely.Point(jamb)) < 1e-9
    assert {k: (v.center, v.radius) for k, v in m.locations.items()} == {
        "A": ((80, 10), 5), "B": ((70, 50), 5), "C": ((32, 15), 5), "D": ((30, 45), 5)}
    assert set(m.rooms) == {"R1", "R2", "R3", "R4", "R5", "R6"}
    east = shapely.union_all([shapely.Polygon(p) for p in m.oneway["eastway"].polygons])
    west = shapely.union_all([shapely.Polygon(p) for p in m.oneway["westway"].polygons])
    assert m.oneway["eastway"].heading_deg == 90 and m.oneway["westway"].heading_deg == 270
    assert east.area == pytest.approx((25 + 12) / 2 * 6.5 + (34.4 + 21.4) / 2 * 6.5)
    # the notch under D2 is not westway
    assert not west.contains(shapely.Point(72.5, 34.0))
    assert west.contains(shapely.Point(72.5, 31.0))
    # rooms are where the figure puts their labels
    for name, (x, y) in {"R1": (5, 52.6), "R2": (58, 52.6), "R3": (97.4, 52.6), "R6": (97.4, 5),
                         "R5": (35, 5), "R4": (5, 5)}.items():
        assert shapely.Polygon(m.rooms[name]).contains(shapely.Point(x, y))


def test_office_robots_and_specs(office):
    assert [(r.name, r.mission) for r in office.robots] == [
        ("G1", "M1"), ("G2", "M2"), ("G3", "M3"), ("G4", "M4")]
    starts = [r.start[:2] for r in office.robots]
    assert len(set(starts)) == 4
    assert office.trajectory_spec.names[:3] == ("CA", "OWE", "OWW")
    assert office.route_spec.names == ("ND", "SP")
    assert office.mission_spec.names == ("M1", "M2", "M3", "M4")
    assert office.mission_spec.titles["M1"] == "(C;(B|D);A)*"
    assert office.planner.velocity_grid == (5, 9)


def _office_data():
    return yaml.safe_load(OFFICE.read_text())


def _error(tmp_path: Path, data, name="x.yaml") -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, check_files=False)
    return str(info.value)


def test_error_names_file_key_path_and_problem(tmp_path):
    data = _office_data()
    data["robots"][2]["start"] = "abc"
    msg = _error(tmp_path, data)
    assert msg == f"{tmp_path / 'x.yaml'}: robots[2].start: expected [x, y, heading_deg], got 'abc'"


@pytest.mark.parametrize(
    "change, expected",
    [
        (lambda d: d["graph"]["directed"].append(["N14", "N99"]), "graph.directed[24]: unknown node 'N99'"),
        (lambda d: d["robots"][0].update(mission="M9"), "robots[0].mission: 'M9' is not one of"),
        (lambda d: d["robots"][1].update(speed=3), "robots[1].speed: unknown key"),
        (lambda d: d["robots"][1].update(start=[40.2, 10, 0]), "robots[1].start: (40.2, 10.0) is 0.20 from a wall"),
        (lambda d: d["robots"][1].update(start=[20.5, 50, 0]), "robots[1].start: overlaps robots[0] (G1)"),
        (lambda d: d["map"]["rooms"].update(R7=[[0, 0], [1, 1]]), "map.rooms.R7: expected a list of at least 3"),
        (lambda d: d["map"]["rooms"].update(R7=[[0, 0], [2, 2], [2, 0], [0, 2]]), "map.rooms.R7: not a simple polygon"),
        (lambda d: d["simulation"].update(time_step=0), "simulation.time_step: must be > 0, got 0"),
        (lambda d: d["planner"].update(velocity_grid=[5]), "planner.velocity_grid: expected [angular_steps, forward_steps]"),
        (lambda d: d["map"]["walls"][0].append([200, 0]), "map.walls[0][5]: point (200.0, 0.0) is outside map.bounds"),
        (lambda d: d.pop("robots"), "robots: missing"),
        (lambda d: d["map"]["locations"]["A"].update(radius="big"), "map.locations.A.radius: expected a number, got 'big'"),
        (lambda d: d["graph"]["nodes"].update(E="location"), "graph.nodes.E: 'location' but there is no map.locations.E"),
    ],
)
def test_errors(tmp_path, change, expected):
    data = copy.deepcopy(_office_data())
    change(data)
    msg = _error(tmp_path, data)
    assert msg.startswith(str(tmp_path / "x.yaml") + ": ")
    assert expected in msg


def test_unreadable_and_invalid_yaml(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.yaml")
    msg = _error(tmp_path, "name: [unclosed\n")
    assert "invalid YAML at line" in msg
    assert "expected a mapping" in _error(tmp_path, "- just\n- a list\n")


def test_missing_spec_file_is_reported(tmp_path):
    data = _office_data()
    for layer in ("trajectory", "route", "mission"):
        data["specs"][layer]["file"] = str(OFFICE.parent / data["specs"][layer]["file"])
    data["specs"]["route"]["file"] = "nowhere.rv"
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=r"specs\.route\.file: no such file"):
        load_scenario(path)


def test_parse_defaults_and_headings(tmp_path):
    data = _office_data()
    data["robots"][0]["start"] = [20, 50, -90]
    del data["planner"]
    sc = parse_scenario(data, file="mem.yaml", base_dir=OFFICE.parent)
    assert sc.robots[0].start[2] == 270.0
    assert sc.planner.velocity_grid == (5, 9)
    assert math.isclose(sc.robots[0].radius, 1.25)


def _office_with(change, tmp_path=None):
    data = yaml.safe_load(OFFICE.read_text())
    change(data)
    return parse_scenario(data, file="office.yaml", base_dir=OFFICE.parent)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["map"]["locations"]["A"].update(center=[200, 10]),
     r"office.yaml: map.locations.A.center: \[200.0, 10.0\] is outside map.bounds"),
    (lambda d: d["map"]["locations"]["A"].update(center=[80, 1.4], radius=0.1),
     r"office.yaml: map.locations.A: no point of it is farther than .* no robot can get into it"),
    (lambda d: d["map"]["locations"]["A"].update(center=[80, 0.3], radius=5),
     r"office.yaml: map.locations.A.center: \[80.0, 0.3\] is 0.3 from the walls: a robot "
     r"\(radius 1.25\) cannot stand at it"),
    (lambda d: d["graph"]["nodes"].update(N08=[61.25, 70]),
     r"office.yaml: graph.nodes.N08: \(61.25, 70.0\) is outside map.bounds"),
    (lambda d: (d["map"]["walls"].append([[58, 44], [68, 44], [68, 54], [58, 54], [58, 44]]),
                d["robots"][0].update(start=[63, 49, 0])),
     r"office.yaml: robots\[0\].start: \(63.0, 49.0\) is walled in: no graph node can be reached"),
    (lambda d: d["graph"].update(twoway=[e for e in d["graph"]["twoway"] if "A" not in e]),
     r"office.yaml: map.locations.A: unreachable for robots\[0\] \(G1\)"),
])
def test_semantic_errors_name_the_key(change, message):
    with pytest.raises(ScenarioError, match=message):
        _office_with(change)


def test_a_layer_spec_reading_what_its_layer_never_gives(tmp_path):
    def route_reads_ca(d):
        d["specs"]["route"] = {"file": "../specs/safety.rv", "properties": ["CA"]}
    sc = _office_with(route_reads_ca)
    from rvspec.nav.sim.simulate import Simulation

    with pytest.raises(ScenarioError, match=r"office.yaml: specs.route.properties\[0\]: CA reads "
                                            r"'dangerously_close', which the route layer does not "
                                            r"provide"):
        Simulation(sc)


def test_a_key_given_twice_is_an_error(tmp_path):
    text = OFFICE.read_text().replace("  seed: 7", "  seed: 7\n  seed: 8")
    path = tmp_path / "twice.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"twice.yaml: simulation.seed: key given twice, at "
                                            r"line \d+, column 3 and first at line \d+, column 3"):
        load_scenario(path, check_files=False)
