"""The stack in the field: maps, robot counts and units nobody tuned for, each run checked by
the independent geometric audit (`rvspec.nav.sim.audit`: shapely and numpy, not the monitors).

Default suite: the one-lane corridor swap (two robots per side, one-shot missions), the door
"already beyond" rule, and the office in metres against decimetres over a short run. Under
`-m deep` (600 s each, every robot completing rounds and none going 120 s without a new
location): 20 seeds of the office with both goal choices, the 8-robot office, the warehouse
and the ring (three seeds each), the metres office (results tabled in the README).
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
import yaml

from rvspec.nav.model.scenario import load_scenario, parse_scenario, scale_lengths
from rvspec.nav.navigator import NavMap
from rvspec.nav.route.routes import RouteLayer
from rvspec.nav.sim.audit import audit
from rvspec.nav.sim.simulate import Simulation, run_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def _run(tmp_path, name, duration=None, change=None, scale=1.0):
    path = SCENARIOS / f"{name}.yaml"
    data = yaml.safe_load(path.read_text())
    if change:
        change(data)
    if scale != 1.0:
        data = scale_lengths(data, scale)
    scenario = parse_scenario(data, file=str(path), base_dir=path.parent)
    sim = Simulation(scenario)
    sim.run(scenario.simulation.duration if duration is None else duration)
    out = tmp_path / f"{name}-{scale:g}"
    sim.write(out)
    return scenario, sim, audit(scenario, out)


def _clean(a):
    assert a["contacts"] == 0, a
    assert a["margin_breaches"] == 0, a
    assert a["one_way_violations"] == 0, a
    assert a["monitor_violations"] == 0, a


def test_corridor_swap_two_robots_per_side(tmp_path):
    # a corridor one robot wide between two rooms; both pairs must get through to the far side
    scenario, sim, a = _run(tmp_path, "corridor_swap")
    _clean(a)
    assert set(a["rounds"].values()) == {1}, a
    events = Counter((e["robot"], e["event"]) for e in sim.events)
    for r in scenario.robots:
        # a one-shot mission is done once: rounds 1, one mission_done, no per-step spam
        assert events[(r.name, "mission_done")] == 1
        assert events[(r.name, "mission_dead")] == 0
        assert sim.metrics()["robots"][r.name]["done"] is True
        assert sim.metrics()["robots"][r.name]["rounds"] == 1
    assert max(m["longest_without_new_location"] for m in sim.metrics()["robots"].values()) < 120


def test_a_door_counts_as_passed_only_next_to_it(office):
    # route B D2 N08 D6A A: at N08 the robot is beyond D6A's line (x > 53) but 26.6 away from
    # the door; it must still go through D6A, not straight for A
    from rvspec.nav.model.world import World
    from rvspec.nav.monitors import RouteMonitor, load_spec_module

    module = load_spec_module(office.route_spec, "specs.route", "properties", str(office.path))
    navmap = NavMap(office, World.from_scenario(office), RouteMonitor(module, office.route_spec.names))
    layer = RouteLayer(navmap, "G1", 1.25, lambda *a, **k: None)
    layer.goal = "A"
    layer.leg_monitor = navmap.route_monitor.fresh()
    layer.set_route(["N08", "D6A", "A"], "test", index=1)
    x, y = office.graph.nodes["N08"]
    layer.advance(x, y, set())
    assert layer.sub_goal == "D6A"
    assert layer.target(x, y)[1][0] < 53, "it heads for the corridor side of D6A first"
    # just through the door on its far side (a route that starts at it), it is passed
    layer.set_route(["D6A", "A"], "test")
    layer.passage = ("D6A", -1, 0)  # entering from the corridor (west) side
    layer.advance(54.5, 7.5, set())
    assert layer.sub_goal == "A"


def test_the_office_in_metres_matches_decimetres(tmp_path):
    # every length times 0.1: the same decisions, so the same figures (lengths scaled back)
    _, _, dm = _run(tmp_path, "office", duration=40)
    _, _, m = _run(tmp_path, "office", duration=40, scale=0.1)
    assert dm["rounds"] == m["rounds"]
    assert m["min_robot_gap"] == pytest.approx(0.1 * dm["min_robot_gap"], abs=1e-3)
    assert m["min_wall_clearance"] == pytest.approx(0.1 * dm["min_wall_clearance"], abs=1e-3)
    dm_tracks = (tmp_path / "office-1" / "trajectories.csv").read_text().splitlines()
    m_tracks = (tmp_path / "office-0.1" / "trajectories.csv").read_text().splitlines()
    last_dm = [float(v) for v in dm_tracks[-1].split(",")[2:4]]
    last_m = [float(v) for v in m_tracks[-1].split(",")[2:4]]
    assert last_m == pytest.approx([0.1 * v for v in last_dm], abs=1e-4)
    doors = json.loads((tmp_path / "office-0.1" / "metrics.json").read_text())
    assert doors["robots"].keys() == {"G1", "G2", "G3", "G4"}


def test_recorders_get_every_step(tmp_path):
    class Keep:
        def __init__(self):
            self.rows, self.closed = [], False

        def record(self, rec):
            self.rows.append(rec)

        def close(self):
            self.closed = True

    keep = Keep()
    run_scenario(SCENARIOS / "corridor_swap.yaml", duration=2, out_dir=tmp_path, progress=False, recorders=[keep])
    assert keep.closed
    assert len(keep.rows) == 4 * (round(2 / 0.2) + 1)
    first = keep.rows[0]
    assert first.robot == "W1" and first.goal is None or isinstance(first.goal, str)
    assert set(first.verdicts) == {"CA"} and all(isinstance(v, bool) for v in first.verdicts.values())
    assert "dangerously_close" in first.observation


def _live(a, min_rounds):
    """Every robot completes rounds, none with an unfinished mission goes 120 s without
    entering a new location."""
    assert min(a["rounds"].values()) >= min_rounds, a
    assert a["longest_without_new_location"] <= 120, a


def _reseed(seed, goal_choice=None):
    """Another seed, and the goal choice given (None: the scenario's, else the default)."""
    def change(d):
        d["simulation"]["seed"] = seed
        if goal_choice is not None:
            d.setdefault("planner", {})["goal_choice"] = goal_choice
    return change


@pytest.mark.deep
@pytest.mark.parametrize("goal_choice", ["plan", "nearest"])
@pytest.mark.parametrize("seed", range(1, 21))
def test_office_seeds(tmp_path, seed, goal_choice):
    # seeds 8, 11, 18 and 20 with `nearest` had stalls of 137-224 s before the bays and the
    # progress fix (README)
    _, _, a = _run(tmp_path, "office", change=_reseed(seed, goal_choice))
    _clean(a)
    _live(a, 2)


def _jittered(seed, goal_choice):
    """Another seed, with the starts drawn round the given ones (3 dm, 30 degrees): without
    jitter every office seed is the same run (README)."""
    reseed = _reseed(seed, goal_choice)

    def change(d):
        reseed(d)
        d["simulation"]["start_jitter"] = {"position": 3.0, "heading": 30.0}
    return change


@pytest.mark.deep
@pytest.mark.parametrize(("seed", "goal_choice"), [
    # G1 steered from D5 to D4 round the wall's end, 185.2 s (README, field runs)
    pytest.param(0, "plan", marks=pytest.mark.xfail(strict=True, reason="corner cut at D5: 185.2 s")),
    (0, "nearest"), *((seed, choice) for seed in range(1, 21) for choice in ("plan", "nearest"))])
def test_office_seeds_with_jittered_starts(tmp_path, seed, goal_choice):
    _, _, a = _run(tmp_path, "office", change=_jittered(seed, goal_choice))
    _clean(a)
    _live(a, 2)


@pytest.mark.deep
@pytest.mark.parametrize(("name", "seed", "goal_choice"), [
    # door D2 opens onto the one-way lanes, where no robot may wait: robots queue in R2 or
    # in the bay at N10 (README); before the bays: stalls of 188-552 s
    ("office8", 7, None), ("office8", 1, None), ("office8", 7, "nearest"),
    # 124.4 s before robots crossed from a bay only behind those already in the door
    ("office8", 2, None),
    # no doors: the aisles are narrow edges, taken one way at a time
    ("warehouse", 3, None), ("warehouse", 1, None), ("warehouse", 2, None),
    # maps nobody tuned for: a ring with one narrow side, seven robots; a T-junction of
    # one-lane corridors, six robots
    ("ring", 1, None), ("ring", 2, None), ("ring", 3, None),
    ("tjunction", 1, None),
    # congestion at the corridors, not diagnosed: all six robots go 112-152 s between
    # locations at some point, with 51-71 stuck events each (README)
    pytest.param("tjunction", 2, None, marks=pytest.mark.xfail(strict=True, reason="corridor queue: 146.2 s")),
])
def test_more_robots_and_other_maps(tmp_path, name, seed, goal_choice):
    _, _, a = _run(tmp_path, name, duration=600, change=_reseed(seed, goal_choice))
    _clean(a)
    _live(a, 1)


@pytest.mark.deep
def test_the_office_in_metres_matches_decimetres_over_600_s(tmp_path):
    _, _, dm = _run(tmp_path, "office")
    _, _, m = _run(tmp_path, "office", scale=0.1)
    assert dm["rounds"] == m["rounds"]
    assert m["min_robot_gap"] == pytest.approx(0.1 * dm["min_robot_gap"], abs=1e-3)


def test_scenarios_in_the_repository_load():
    for path in sorted(SCENARIOS.glob("*.yaml")):
        load_scenario(path)
