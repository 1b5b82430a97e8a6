"""`simulation.start_jitter`: seeded starts drawn round the given ones, each as valid as a start
must be (checked here with shapely, independently of the simulator's own tests), the same for a
seed and different across seeds; without it the starts are exactly the given ones."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import shapely
import yaml

from rvspec.nav.model.scenario import ScenarioError, parse_scenario, scale_lengths
from rvspec.nav.sim import simulate
from rvspec.nav.sim.simulate import Simulation

ROOT = Path(__file__).resolve().parents[3]
OFFICE = ROOT / "scenarios" / "office.yaml"
RAW = yaml.safe_load(OFFICE.read_text())


def scenario(seed=7, jitter=None, data=None):
    d = yaml.safe_load(yaml.safe_dump(data or RAW))
    d["simulation"]["seed"] = seed
    if jitter is not None:
        d["simulation"]["start_jitter"] = jitter
    return parse_scenario(d, file=str(OFFICE), base_dir=OFFICE.parent)


def starts(sim):
    return [(r.x, r.y, math.degrees(r.heading)) for r in sim.robots]


def test_without_jitter_the_starts_are_the_given_ones_and_no_start_event():
    for jitter in (None, {"position": 0, "heading": 0}):
        sim = Simulation(scenario(jitter=jitter))
        assert starts(sim) == [(r.start[0], r.start[1], r.start[2]) for r in sim.scenario.robots]
        assert not [e for e in sim.events if e["event"] == "start"]


def test_jittered_starts_are_valid_seeded_and_differ_across_seeds():
    walls = shapely.MultiLineString([list(w) for w in RAW["map"]["walls"]])
    rooms = {k: shapely.Polygon(p) for k, p in RAW["map"]["rooms"].items()}
    margin = RAW["planner"]["safety_margin"]
    seen = set()
    for seed in range(6):
        sim = Simulation(scenario(seed, {"position": 3.0, "heading": 30}))
        again = Simulation(scenario(seed, {"position": 3.0, "heading": 30}))
        assert starts(sim) == starts(again)  # a seed gives one start
        events = {e["robot"]: e for e in sim.events if e["event"] == "start"}
        for r, (x, y, h) in zip(sim.scenario.robots, starts(sim), strict=True):
            x0, y0, h0 = r.start
            e = events[r.name]
            assert (e["x"], e["y"]) == (round(x, 6), round(y, 6)) and e["drawn"]
            assert math.dist((x, y), (x0, y0)) <= 3.0 + 1e-9
            assert abs(h - h0) <= 30 + 1e-9
            assert walls.distance(shapely.Point(x, y)) > r.radius + margin
            assert {k for k, p in rooms.items() if p.contains(shapely.Point(x, y))} == \
                {k for k, p in rooms.items() if p.contains(shapely.Point(x0, y0))}
        for a, b in zip(sim.robots, sim.robots[1:], strict=False):
            assert math.dist((a.x, a.y), (b.x, b.y)) > a.spec.radius + b.spec.radius + 2 * margin
        seen.add(tuple(starts(sim)))
    assert len(seen) == 6


def test_a_start_with_no_valid_draw_is_kept_and_says_so(monkeypatch):
    # every draw refused (none allowed): the given starts are kept, and the events say so
    monkeypatch.setattr(simulate, "START_DRAWS", 0)
    sim = Simulation(scenario(3, {"position": 2.0, "heading": 10}))
    assert starts(sim) == [tuple(r.start) for r in sim.scenario.robots]
    assert [e["drawn"] for e in sim.events if e["event"] == "start"] == [False] * len(sim.robots)


@pytest.mark.parametrize("jitter, where", [
    ({"position": -1}, "simulation.start_jitter.position"),
    ({"heading": 200}, "simulation.start_jitter.heading"),
    ({"spread": 1}, "simulation.start_jitter.spread"),
    ([1, 2], "simulation.start_jitter"),
])
def test_bad_jitter_is_refused_with_the_key_path(jitter, where):
    with pytest.raises(ScenarioError, match=rf"office.yaml: {where}: "):
        scenario(jitter=jitter)


def test_scaling_scales_the_jitter_distance_only():
    d = yaml.safe_load(yaml.safe_dump(RAW))
    d["simulation"]["start_jitter"] = {"position": 3.0, "heading": 30}
    scaled = scale_lengths(d, 0.1)
    assert scaled["simulation"]["start_jitter"] == {"position": pytest.approx(0.3), "heading": 30}
