"""planner.score: robustness. The labelling's numeric ``clearance`` signal says
``dangerously_close`` exactly where it is <= 0; the DWA's Boolean filter is the same with
either score (safety unchanged by construction), and with robustness the clearance term is
the spec's least robustness over each rollout (SafetyMonitor.min_robustness, checked against
stepping copies of the monitor); a short office run drives with it; a bad planner.score is
a scenario error naming the key."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from rvspec.nav.model.scenario import ScenarioError, SpecRef, load_scenario
from rvspec.nav.model.world import DistanceField, World
from rvspec.nav.monitors import SafetyMonitor, load_spec_module, observed_regions
from rvspec.nav.sim.simulate import run_scenario
from rvspec.nav.trajectory.dwa import TrajectoryPlanner
from rvspec.nav.trajectory.labelling import MovingObstacles, batch_inputs

ROOT = Path(__file__).resolve().parents[3]
MARGINS = SpecRef(ROOT / "specs" / "margins.rv", ("CA", "CLEAR", "OWE", "OWW"))


@pytest.fixture(scope="module")
def setup(office):
    world = World.from_scenario(office)
    module = load_spec_module(MARGINS, "specs.trajectory", "properties", str(office.path), robustness=True)
    return world, module


def planner_for(office, world, module, score):
    spec = dataclasses.replace(office.planner, score=score)
    return TrajectoryPlanner(world, office.robots[0], spec, office.simulation.time_step, observed_regions(module))


POSES = [(46.0, 54.0, 0.0, 5.0), (20.0, 26.0, 1.5708, 3.0), (12.0, 30.0, 4.71, 1.0),
         (60.0, 20.0, 0.3, 4.0), (37.5, 21.0, 2.4, 2.0)]


@pytest.mark.parametrize("pose", POSES)
def test_clearance_signal_is_dangerously_close(office, setup, pose):
    world, module = setup
    planner = planner_for(office, world, module, "robustness")
    x, y, h, v = pose
    others = MovingObstacles.constant_velocity([(x + 3.0, y + 0.5, 0.0, 0.0, 1.25, 0.0)], planner.dt,
                                               planner.steps)
    vs, ws, xs, ys, hs, orientation = planner.rollouts(x, y, h, v, 0.0)
    labels = planner.labeller.label(xs, ys, hs, world.walls, [], others)
    inputs = batch_inputs(labels, (), None, planner.margin)
    assert np.array_equal(inputs["clearance"] <= 0, labels.dangerously_close)
    state = planner.labeller.observe(x, y, h, [(x + 3.0, y + 0.5, 1.25)])
    assert (state["clearance"] <= 0) == bool(state["dangerously_close"])


@pytest.mark.parametrize("pose", POSES)
def test_same_filter_and_the_robustness_term(office, setup, pose):
    world, module = setup
    x, y, h, v = pose
    field = DistanceField(world, office.graph.nodes["N14"], 0.5, 0.6)
    obstacles = MovingObstacles.constant_velocity([(x - 4.0, y, 0.0, 0.0, 1.25, 0.0)], 0.2, 10)
    results = {}
    for score in ("clearance", "robustness"):
        planner = planner_for(office, world, module, score)
        safety = SafetyMonitor(module, MARGINS.names)
        safety.step(planner.labeller.observe(x, y, h, [(x - 4.0, y, 1.25)]))
        results[score] = planner.evaluate(x, y, h, v, 0.0, obstacles, safety), safety, planner
        d = planner.plan(x, y, h, v, 0.0, field, obstacles, safety)
        assert d.safe == int(np.count_nonzero(results[score][0][-1]))
    (*_, labels_c, ok_c, stop_c, safe_c), _, _ = results["clearance"]
    (*_, labels_r, ok_r, stop_r, safe_r), safety, planner = results["robustness"]
    assert labels_c.robustness is None
    assert np.array_equal(ok_c, ok_r) and np.array_equal(stop_c, stop_r) and np.array_equal(safe_c, safe_r)
    # the robustness term of a row: the least robustness of any property at any rollout step,
    # as stepping a copy of the monitor through the row gives it
    vs, ws, xs, ys, hs, orientation = planner.rollouts(x, y, h, v, 0.0)
    inputs = batch_inputs(labels_r, planner.rollout_labeller(safety).batch_region_names, safety.reads,
                          planner.margin)
    for row in (0, 7, len(vs) - 1):
        m = safety.monitor.copy()
        least = np.inf
        for t in range(xs.shape[1]):
            state = {"orientation": float(inputs["orientation"][row, t]),
                     "clearance": float(inputs["clearance"][row, t]),
                     "dangerously_close": {"obstacles"} if inputs["dangerously_close"]["obstacles"][row, t] else set()}
            for key in ("inside", "outside"):
                state[key] = {r for r, a in inputs.get(key, {}).items() if a[row, t]}
            m.step(state)
            least = min([least] + [m.robustness(p) for p in MARGINS.names])
        assert labels_r.robustness[row] == least
    # every admissible row's robustness is >= 0 (holds: not negative) and its clearance term
    # is then at least CLEAR's, the clearance less the margin
    admissible = np.concatenate([ok_r[: len(safe_r)] & stop_r, ok_r[len(safe_r):] & stop_r])
    rows = np.flatnonzero(admissible)
    assert (labels_r.robustness[rows] >= 0).all()
    clear = labels_r.clearance.min(axis=1) - planner.margin
    assert (labels_r.robustness[rows] <= clear[rows] + 1e-12).all()


def test_bad_score_is_a_scenario_error(tmp_path):
    text = (ROOT / "scenarios" / "office.yaml").read_text().replace(
        "planner:\n", "planner:\n  score: fastest\n", 1)
    path = tmp_path / "office.yaml"
    path.write_text(text.replace("../specs/", f"{ROOT / 'specs'}/"))
    with pytest.raises(ScenarioError, match="planner.score: expected 'clearance' or 'robustness'"):
        load_scenario(path)


def test_a_short_office_run_with_robustness(tmp_path):
    text = (ROOT / "scenarios" / "office.yaml").read_text()
    text = text.replace("planner:\n", "planner:\n  score: robustness\n", 1).replace(
        "trajectory: {file: ../specs/safety.rv, properties: [CA, OWE, OWW]}",
        "trajectory: {file: ../specs/margins.rv, properties: [CA, CLEAR, OWE, OWW]}")
    path = tmp_path / "office.yaml"
    path.write_text(text.replace("../specs/", f"{ROOT / 'specs'}/"))
    metrics = run_scenario(path, duration=12, out_dir=tmp_path / "out", progress=False)
    assert all(r["violations"] == 0 for r in metrics["robots"].values())
    assert sum(r["distance"] for r in metrics["robots"].values()) > 50
