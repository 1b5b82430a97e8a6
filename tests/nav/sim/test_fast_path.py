"""The simulator's fast path against its reference path (`use_reference_path`): the same
trajectories and events, byte for byte, on short runs of scenarios and seeds the fast path
was not tuned on (it was tuned on the office, seed 7); and its parts against the code they
replace."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from rvspec.nav.model.dynamics import compass_degrees
from rvspec.nav.model.scenario import load_scenario, parse_scenario
from rvspec.nav.monitors import SafetyMonitor, load_spec_module
from rvspec.nav.sim.simulate import Simulation, use_reference_path
from rvspec.nav.trajectory.dwa import TrajectoryPlanner
from rvspec.nav.trajectory.labelling import Labeller, MovingObstacles, compass_degrees_of, label_map

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def reference_afterwards():
    yield
    use_reference_path(False)


def _run(scenario, duration: float, reference: bool) -> tuple[list, list]:
    """Every robot's pose at every step (the floats trajectories.csv is written from) and the
    events."""
    use_reference_path(reference)
    sim = Simulation(scenario)
    sim.run(duration)
    return sim.rows, sim.events


def _jittered(path: str, seed: int):
    data = yaml.safe_load((ROOT / path).read_text())
    data.setdefault("simulation", {})
    data["simulation"]["seed"] = seed
    data["simulation"]["start_jitter"] = {"position": 3, "heading": 30}
    return parse_scenario(data, file=str(ROOT / path), base_dir=(ROOT / path).parent)


@pytest.mark.parametrize("case", [
    ("scenarios/office.yaml", 3, 24.0),        # four robots, starts drawn round the given ones
    ("scenarios/corridor_swap.yaml", None, 30.0),  # robots meeting head on: obstacles, brakes
    ("bench/maps/cross.yaml", None, 16.0),
])
def test_fast_path_makes_the_reference_paths_decisions(case, reference_afterwards):
    path, seed, duration = case
    scenario = load_scenario(ROOT / path) if seed is None else _jittered(path, seed)
    fast_rows, fast_events = _run(scenario, duration, reference=False)
    reference_rows, reference_events = _run(scenario, duration, reference=True)
    assert len(fast_rows) > 100
    assert fast_rows == reference_rows
    assert fast_events == reference_events


def test_compass_degrees_of_one_heading_is_numpys():
    rng = np.random.default_rng(5)
    headings = np.concatenate([rng.uniform(-60, 60, 20000), rng.uniform(-1e-6, 1e-6, 200),
                               [0.0, -0.0, math.pi, -math.pi, 2 * math.pi, -2 * math.pi, 1e-300, -1e-300]])
    expected = compass_degrees(headings)
    for h, e in zip(headings.tolist(), expected.tolist(), strict=True):
        got = compass_degrees_of(h)
        assert got == e and math.copysign(1.0, got) == math.copysign(1.0, e)


@pytest.fixture(scope="module")
def office_parts():
    scenario = load_scenario(ROOT / "scenarios/office.yaml")
    sim = Simulation(scenario)
    module = load_spec_module(scenario.trajectory_spec, "specs.trajectory", "properties", str(scenario.path))
    return scenario, sim.world, module


def test_holds_throughout_is_no_first_failure(office_parts):
    scenario, world, module = office_parts
    rng = np.random.default_rng(8)
    safety = SafetyMonitor(module, scenario.trajectory_spec.names)
    for trial in range(40):
        shape = (int(rng.integers(1, 30)), int(rng.integers(1, 12)))
        inputs = {
            "orientation": rng.choice([10.0, 90.0, 100.0, 270.0, 280.0, 300.0], shape),
            "dangerously_close": {"obstacles": rng.random(shape) < 0.05},
            "inside": {"eastway": rng.random(shape) < 0.4, "westway": rng.random(shape) < 0.4},
        }
        assert np.array_equal(safety.holds_throughout(inputs), safety.first_failures(inputs) < 0)
        # step the monitor into other states
        safety.step({"orientation": float(inputs["orientation"][0, 0]),
                     "inside": {"eastway"} if trial % 3 else set(), "dangerously_close": set()})


def test_label_map_of_several_robots_is_label_of_each(office_parts):
    # rollouts of robots at poses round the map (in lanes, at doors, off the map's edge),
    # labelled in one pass and one by one, against `label` (the reference)
    scenario, world, _ = office_parts
    rng = np.random.default_rng(9)
    planner = TrajectoryPlanner(world, scenario.robots[0], scenario.planner, scenario.simulation.time_step)
    labeller = Labeller(world, scenario.robots[0].radius, scenario.planner.safety_margin)
    poses = [(20.0, 25.0, 1.6, 4.0, 0.0), (7.5, 36.0, 3.1, 2.0, 0.3), (53.5, 7.5, 1.5, 6.0, -0.2),
             (101.9, 30.0, 1.57, 9.0, 0.0), (70.0, 50.0, 0.2, 0.0, 0.0)]
    poses += [(float(rng.uniform(1, 101)), float(rng.uniform(1, 56)), float(rng.uniform(-7, 7)),
               float(rng.uniform(0, 10)), float(rng.uniform(-1, 1))) for _ in range(15)]
    jobs = []
    for pose in poses:
        _, job = planner._job(*pose, None)
        jobs.append((labeller, *job[1:]))
    together = label_map(jobs)
    for job, mapped in zip(jobs, together, strict=True):
        (alone,) = label_map([job])
        _, x, y, orientation, x0, y0, reach, regions = job
        ref = labeller.label(x, y, None, world.walls_near(x0, y0, reach), regions, MovingObstacles.none(x.shape[1]),
                             orientation)
        for got in (mapped, alone):
            assert np.array_equal(got.wall_gap, ref.clearance)
            assert np.array_equal(got.close, ref.dangerously_close)
            assert list(got.inside) == list(ref.inside)
            for name, a in ref.inside.items():
                assert np.array_equal(got.inside[name], a), name


def test_fast_rollouts_are_the_rollouts(office_parts):
    scenario, world, _ = office_parts
    rng = np.random.default_rng(12)
    planner = TrajectoryPlanner(world, scenario.robots[0], scenario.planner, scenario.simulation.time_step)
    v_max, w_max = planner.v_max, planner.w_max
    for _ in range(60):
        pose = (float(rng.uniform(1, 101)), float(rng.uniform(1, 56)), float(rng.uniform(-9, 9)),
                float(rng.choice([0.0, -0.0, v_max, rng.uniform(0, v_max)])),
                float(rng.choice([0.0, -0.0, w_max, -w_max, rng.uniform(-w_max, w_max)])))
        vs, ws, xs, ys, hs, orientation = planner.rollouts(*pose)
        fvs, fws, fxs, fys, headings, rows, forientation, speed_term = planner._rollouts_fast(*pose)
        for a, b in ((vs, fvs), (ws, fws), (xs, fxs), (ys, fys), (hs, headings[rows.orientation]),
                     (orientation, forientation)):
            assert a.shape == b.shape and np.array_equal(a, b)
        n = (vs.size - 1) // 3
        assert np.array_equal(speed_term, planner.w_speed * (vs[: 2 * n] / v_max))


def test_fast_plan_decides_as_the_reference_plan(office_parts, reference_afterwards):
    # single plan calls (no prepare_plans) at random poses, with other robots near or not,
    # stopping or not, in and out of the lanes, against the reference path's decision
    scenario, world, module = office_parts
    from rvspec.nav.model.world import DistanceField
    from rvspec.nav.trajectory.labelling import OtherRobot

    rng = np.random.default_rng(13)
    robot = scenario.robots[0]
    dt = scenario.simulation.time_step
    planner = TrajectoryPlanner(world, robot, scenario.planner, dt)
    nodes = scenario.graph.nodes
    fields = [DistanceField(world, nodes[n], 0.5, 0.6) for n in ("N13", "D6A", "B", "N10")]
    for trial in range(40):
        x, y = float(rng.uniform(3, 99)), float(rng.uniform(3, 54))
        if trial % 4 == 0:  # in the left eastway
            x, y = float(rng.uniform(14, 30)), float(rng.uniform(23.5, 28))
        pose = (x, y, float(rng.uniform(-7, 7)), float(rng.uniform(0, planner.v_max)), float(rng.uniform(-1, 1)))
        others = [OtherRobot(f"O{k}", x + float(rng.uniform(-4, 4)), y + float(rng.uniform(-4, 4)),
                             float(rng.uniform(-3, 3)), float(rng.uniform(0, 8)), 0.0, robot.radius,
                             robot.max_accel, math.radians(robot.max_turn_accel), robot.max_speed,
                             None if k % 2 else (2.0, 0.1))
                  for k in range(int(rng.integers(0, 3)))]
        obstacles = MovingObstacles.predicted(others, dt, planner.steps)
        lane = int(world.lane_code(np.array([x]), np.array([y]))[0])
        decisions = []
        for reference in (False, True):
            use_reference_path(reference)
            safety = SafetyMonitor(module, scenario.trajectory_spec.names)
            decisions.append(planner.plan(*pose, fields[trial % 4], obstacles, safety, stop=trial % 5 == 0, lane=lane))
        assert decisions[0] == decisions[1]
