"""The simulator end to end. The 600 s office run is checked from its written trajectories
by geometry of its own (shapely), not by the monitors that drove it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml

from rvspec.nav.model.scenario import ScenarioError, load_scenario
from rvspec.nav.sim.simulate import Simulation, run_scenario

OFFICE = Path(__file__).resolve().parents[3] / "scenarios" / "office.yaml"

# the missions as sequences of location sets, for counting rounds independently
MISSIONS = {
    "M1": ([], [{"C"}, {"B", "D"}, {"A"}]),
    "M2": ([], [{"A"}, {"B"}, {"C"}]),
    "M3": ([{"A"}], [{"D"}, {"B"}, {"C"}]),
    "M4": ([], [{"A"}, {"B"}, {"C", "D"}]),
}


def _entries(track, locations):
    """(row index, location) each time the robot's centre enters a location disc."""
    xy = np.array([(r[1], r[2]) for r in track])
    out = []
    for name, disc in locations.items():
        inside = shapely.contains_xy(disc, xy[:, 0], xy[:, 1])
        starts = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1
        if inside[0]:
            starts = np.insert(starts, 0, 0)
        out += [(int(i), name) for i in starts]
    return sorted(out)


def _rounds(names, mission):
    prefix, cycle = MISSIONS[mission]
    steps = prefix + cycle
    k = done = 0
    for name in names:
        if name in steps[k]:
            k += 1
            if k == len(steps):
                done += 1
                k = len(prefix)
    return done


@pytest.fixture(scope="module")
def geometry(office):
    walls = shapely.MultiLineString([list(w) for w in office.map.walls])
    lanes = {n: (shapely.union_all([shapely.Polygon(p) for p in ow.polygons]), ow.heading_deg)
             for n, ow in office.map.oneway.items()}
    locations = {n: shapely.Point(loc.center).buffer(loc.radius, quad_segs=64)
                 for n, loc in office.map.locations.items()}
    return walls, lanes, locations


def test_outputs_are_written(office_run, office):
    out, metrics, tracks = office_run
    assert set(tracks) == {"G1", "G2", "G3", "G4"}
    with open(out / "trajectories.csv") as f:
        assert f.readline().strip() == "time,robot,x,y,heading_deg,v,omega"
    steps = round(600 / office.simulation.time_step)
    assert all(len(t) == steps + 1 for t in tracks.values())
    assert all(0 <= r[3] < 360 for t in tracks.values() for r in t)
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    kinds = {e["event"] for e in events}
    assert {"goal", "route", "reached", "round"} <= kinds
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk["robots"] == metrics["robots"]
    for name, m in metrics["robots"].items():
        assert set(m) >= {"rounds", "distance", "min_wall_clearance", "min_robot_distance",
                          "violations", "brakes"}, name
    png = (out / "trajectories.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000


def test_every_robot_completes_several_rounds(office_run, office, geometry):
    _, metrics, tracks = office_run
    _, _, locations = geometry
    for robot in office.robots:
        names = [n for _, n in _entries(tracks[robot.name], locations)]
        assert _rounds(names, robot.mission) >= 2, (robot.name, names)
        assert metrics["robots"][robot.name]["rounds"] >= 2


def test_no_collision_and_no_close_call(office_run, office, geometry):
    _, metrics, tracks = office_run
    walls, _, _ = geometry
    margin = office.planner.safety_margin
    radius = {r.name: r.radius for r in office.robots}
    for name, track in tracks.items():
        # no collision along the whole path (samples joined by straight chords) ...
        path = shapely.LineString([(r[1], r[2]) for r in track])
        assert walls.distance(path) > radius[name], name
        # ... and at every control step the footprint grown by the margin is clear (CA)
        points = shapely.points([(r[1], r[2]) for r in track])
        assert shapely.distance(walls, points).min() > radius[name] + margin, name
    names = sorted(tracks)
    xy = {n: np.array([(r[1], r[2]) for r in tracks[n]]) for n in names}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            gap = np.hypot(*(xy[a] - xy[b]).T).min()
            assert gap > radius[a] + radius[b] + margin, (a, b, gap)
    assert all(m["violations"] == 0 for m in metrics["robots"].values())


def test_one_way_lanes_are_obeyed(office_run, geometry):
    _, _, tracks = office_run
    _, lanes, _ = geometry
    entered = 0
    for name, track in tracks.items():
        xy = np.array([(r[1], r[2]) for r in track])
        heading = np.array([r[3] for r in track])
        for lane, direction in lanes.values():
            inside = shapely.contains_xy(lane, xy[:, 0], xy[:, 1])
            staying = inside[1:] & inside[:-1]
            off = np.abs((heading[1:] - direction + 180) % 360 - 180)
            assert (off[staying] < 15).all(), name
            entered += int((inside[1:] & ~inside[:-1]).sum())
    assert entered > 20, "the robots do use the lanes"


def test_nd_never_d6a_from_d_to_a(office_run, geometry):
    _, _, tracks = office_run
    _, _, locations = geometry
    door = shapely.LineString([(53, 5), (53, 10)])
    legs = 0
    for track in tracks.values():
        entries = _entries(track, locations)
        for (i, a), (j, b) in zip(entries[:-1], entries[1:], strict=True):
            if (a, b) == ("D", "A"):
                legs += 1
                leg = shapely.LineString([(r[1], r[2]) for r in track[i : j + 1]])
                assert not leg.intersects(door)
    assert legs >= 1, "some robot went from D to A"


def test_runs_are_deterministic(tmp_path):
    run_scenario(OFFICE, duration=20, out_dir=tmp_path / "a", progress=False)
    run_scenario(OFFICE, duration=20, out_dir=tmp_path / "b", progress=False)
    for f in ("trajectories.csv", "events.jsonl"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()


def _variant(tmp_path, robots, duration):
    data = yaml.safe_load(OFFICE.read_text())
    for layer in ("trajectory", "route", "mission"):
        data["specs"][layer]["file"] = str(OFFICE.parent / data["specs"][layer]["file"])
    data["robots"] = robots
    data["simulation"]["duration"] = duration
    path = tmp_path / "variant.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_scenario(path)


def test_two_robots_meeting_in_a_door_do_not_deadlock(tmp_path):
    # G1 in R4 bound for C (through D5), G2 in R5 bound for A (out through D5): they meet in D5
    sc = _variant(tmp_path, [
        {"name": "G1", "start": [16.0, 7.5, 90], "mission": "M1"},
        {"name": "G2", "start": [29.0, 7.5, 270], "mission": "M2"},
    ], 90)
    sim = Simulation(sc)
    g1, g2 = sim.robots
    passed = {}
    while sim.time < 90 and len(passed) < 2:
        sim.step()
        if "C" in g1.inside:
            passed.setdefault("G1", sim.time)
        if "R4" in g2.inside or "R5" not in g2.inside and g2.x < 22.5:
            passed.setdefault("G2", sim.time)
    assert set(passed) == {"G1", "G2"}, [e for e in sim.events if e["event"] != "brake"]
    assert all(r.violations == 0 for r in sim.robots)
    assert math.dist((g1.x, g1.y), (g2.x, g2.y)) > 2.5


def test_bad_scenario_is_a_scenario_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    with pytest.raises(ScenarioError, match="bad.yaml: graph: missing"):
        run_scenario(bad, out_dir=tmp_path / "out", progress=False)


def test_violation_events_carry_explanations_and_the_picture_marks_them(tmp_path):
    # a trajectory property every step of G1 in R4 violates (it is inside R4, going north)
    spec = tmp_path / "away.rv"
    spec.write_text("property AWAY = not inside(R4) or orientation > 400\n")
    data = yaml.safe_load(OFFICE.read_text())
    for layer in ("trajectory", "route", "mission"):
        data["specs"][layer]["file"] = str(OFFICE.parent / data["specs"][layer]["file"])
    data["specs"]["trajectory"] = {"file": str(spec), "properties": ["AWAY"]}
    data["robots"] = [{"name": "G1", "start": [16.0, 7.5, 90], "mission": "M1"}]
    data["simulation"]["duration"] = 1.0
    path = tmp_path / "variant.yaml"
    path.write_text(yaml.safe_dump(data))
    run_scenario(path, out_dir=tmp_path / "out", progress=False)
    events = [json.loads(line) for line in (tmp_path / "out" / "events.jsonl").open()]
    bad = [e for e in events if e["event"] == "violation"]
    assert bad and all(e["properties"] == ["AWAY"] for e in bad)
    proof = bad[0]["explanations"]["AWAY"]
    assert proof["formula"] == "not inside(R4) or orientation > 400" and not proof["value"]
    left, right = proof["children"]
    assert left["children"][0]["atom"] and "R4" in left["children"][0]["values"]["inside"]
    assert right["atom"] and right["values"] == {"orientation": pytest.approx(90, abs=5)}
    # the picture: one red marker per violation event on G1's panel
    from rvspec.nav.sim import plot

    drawn = []
    real = plot.plt.Axes.plot

    def spy(ax, *args, **kw):
        if kw.get("marker") == "X":
            drawn.append(len(args[0]))
        return real(ax, *args, **kw)

    sim = Simulation(load_scenario(path))
    for _ in range(5):
        sim.step()
    plot.plt.Axes.plot = spy
    try:
        plot.plot_trajectories(sim, tmp_path / "p.png")
    finally:
        plot.plt.Axes.plot = real
    assert drawn == [sum(e["event"] == "violation" for e in sim.events)] and drawn[0] > 0
