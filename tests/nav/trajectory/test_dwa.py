"""The trajectory layer with the compiled safety monitors (specs/safety.rv)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rvspec.nav.model.world import DistanceField, World
from rvspec.nav.monitors import SafetyMonitor, load_spec_module, observed_regions
from rvspec.nav.trajectory.dwa import TrajectoryPlanner
from rvspec.nav.trajectory.labelling import MovingObstacles


@pytest.fixture(scope="module")
def setup(office):
    world = World.from_scenario(office)
    module = load_spec_module(office.trajectory_spec, "specs.trajectory", "properties", str(office.path))
    return world, module


def _planner(office, world, module, grid=None):
    spec = office.planner if grid is None else dataclasses.replace(office.planner, velocity_grid=grid)
    return TrajectoryPlanner(world, office.robots[0], spec, office.simulation.time_step, observed_regions(module))


def _drive(planner, world, safety, pose, field, steps, others=()):
    """Run the planner in closed loop from pose (x, y, heading_rad, v); returns the decisions,
    the poses and the properties violated by the real steps."""
    x, y, h, v = pose
    w = 0.0
    decisions, poses, violated = [], [], []
    for _ in range(steps):
        obstacles = MovingObstacles.constant_velocity(
            [(ox, oy, 0.0, 0.0, 1.25, 0.0) for ox, oy in others], planner.dt, planner.steps)
        d = planner.plan(x, y, h, v, w, field, obstacles, safety)
        x, y, h, v, w = d.x, d.y, d.heading, d.v, d.omega
        state = planner.labeller.observe(x, y, h, [(ox, oy, 1.25) for ox, oy in others])
        violated += safety.step(state)
        decisions.append(d)
        poses.append((x, y, h, v))
    return decisions, poses, violated


def test_candidate_counts(office, setup):
    world, module = setup
    assert _planner(office, world, module).candidate_count == 45
    assert _planner(office, world, module, (20, 20)).candidate_count == 400


def test_boxed_in_robot_brakes_then_recovers(office, setup):
    world, module = setup
    planner = _planner(office, world, module)
    safety = SafetyMonitor(module, office.trajectory_spec.names)
    field = DistanceField(world, office.graph.nodes["N14"], 0.5, 0.6)
    # full speed northwards, 2.35 dm short of the wall of the upper corridor: too close to stop
    pose = (46.0, 54.0, 0.0, 5.0)
    safety.step(planner.labeller.observe(46.0, 54.0, 0.0, []))
    decisions, poses, violated = _drive(planner, world, safety, pose, field, 150)
    assert decisions[0].braked and decisions[0].safe == 0
    assert decisions[0].v == pytest.approx(5.0 - office.robots[0].max_accel * planner.dt)
    braked = [d.braked for d in decisions]
    first_free = braked.index(False)
    assert first_free > 0
    assert not any(braked[first_free + 5:]), "after the brake it drives on"
    # and it makes its way to N14, far south-west
    assert float(field(poses[-1][0], poses[-1][1])) < 5.0
    clear = [world.wall_clearance(x, y) - 1.25 for x, y, _, _ in poses]
    assert min(clear) > 0, "it never touches the wall"


def test_robots_all_round_make_every_candidate_unsafe(office, setup):
    world, module = setup
    planner = _planner(office, world, module)
    safety = SafetyMonitor(module, office.trajectory_spec.names)
    field = DistanceField(world, office.graph.nodes["N15"], 0.5, 0.6)
    # six robots round it, too close together to slip between, too close to keep going
    ring = [(46.0 + 3.6 * math.cos(a), 28.0 + 3.6 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 7)[:-1]]
    safety.step(planner.labeller.observe(46.0, 28.0, 0.0, [(x, y, 1.25) for x, y in ring]))
    decisions, _, violated = _drive(planner, world, safety, (46.0, 28.0, 0.0, 3.0), field, 5, ring)
    assert decisions[0].braked and decisions[0].safe == 0
    assert min(d.v for d in decisions) == 0.0
    assert violated == [], "the full brake keeps it clear of them"
    # the others leave: it drives again
    decisions, poses, _ = _drive(planner, world, safety, poses_last(decisions), field, 60)
    assert not decisions[-1].braked
    assert float(field(poses[-1][0], poses[-1][1])) < float(field(46.0, 28.0)) - 5


def poses_last(decisions):
    d = decisions[-1]
    return (d.x, d.y, d.heading, d.v)


def test_one_way_lane_is_never_driven_the_wrong_way(office, setup):
    world, module = setup
    planner = _planner(office, world, module)
    safety = SafetyMonitor(module, office.trajectory_spec.names)
    # in the left eastway heading east, but the sub-goal is D4, back west
    field = DistanceField(world, office.graph.nodes["D4"], 0.5, 0.6)
    safety.step(planner.labeller.observe(20.0, 25.0, math.radians(90), []))
    decisions, poses, violated = _drive(planner, world, safety, (20.0, 25.0, math.radians(90), 3.0), field, 120)
    assert violated == []
    east = world.regions["eastway"]
    was_inside = True
    for x, y, h, _ in poses:
        inside = east.contains(np.array([x]), np.array([y]))[0]
        if inside and was_inside:  # (OWE lets the step of entering have any heading)
            assert 75 < math.degrees(h) % 360 < 105
        was_inside = inside
    # it left the lane at its east end and is on its way round, through the westway
    inside = [east.contains(np.array([x]), np.array([y]))[0] for x, y, _, _ in poses]
    assert not inside[-1]
    assert float(field(poses[-1][0], poses[-1][1])) < float(field(20.0, 25.0)) - 15


def _distinct_sorted(values):
    keep = np.empty(values.size, dtype=bool)
    keep[0] = True
    np.not_equal(values[1:], values[:-1], out=keep[1:])
    return values[keep]


def _window_axes_numpy(planner, v, omega):
    """The window's axes by numpy's clip and a not-equal mask (the planner's former code)."""
    return (_distinct_sorted(np.clip(v + planner.dv_steps, 0.0, planner.v_max)),
            _distinct_sorted(np.clip(omega + planner.dw_steps, -planner.w_max, planner.w_max)))


def test_window_axes_on_python_floats_are_numpys_bit_for_bit(office, setup):
    world, module = setup
    rng = np.random.default_rng(12)
    for grid in (None, (3, 5), (1, 1), (20, 20)):
        planner = _planner(office, world, module, grid)
        eps = np.finfo(float).eps
        speeds = [0.0, -0.0, planner.v_max, planner.v_max * (1 - eps), 1e-300, -1e-17,
                  *rng.uniform(0, planner.v_max, 20)]
        turns = [0.0, -0.0, planner.w_max, -planner.w_max, 1e-17, -2.7755575615628914e-17,
                 *rng.uniform(-planner.w_max, planner.w_max, 20)]
        # values one brake step from a limit or from zero, where clipping makes duplicates
        speeds += [planner.a_max * planner.dt * k for k in (0.5, 1.0, 2.0)]
        turns += [planner.w_max - planner.alpha_max * planner.dt, -planner.alpha_max * planner.dt]
        for v, w in zip(speeds, turns, strict=False):
            for got, want in zip(planner._window_axes(float(v), float(w)), _window_axes_numpy(planner, v, w),
                                 strict=True):
                assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), (v, w)


def test_rollouts_from_kept_parts_are_the_rollouts_of_a_fresh_planner(office, setup):
    # the speed and turn-rate parts are kept per value: later calls with the same speed or
    # turn rate and another pose reuse them and must give what a planner without them gives
    world, module = setup
    rng = np.random.default_rng(13)
    planner = _planner(office, world, module)
    speeds = [0.0, planner.v_max, 2.5]
    turns = [0.0, -0.0, 0.3, -planner.w_max]
    for _ in range(40):
        v, w = float(rng.choice(speeds)), float(rng.choice(turns))
        pose = (float(rng.uniform(0, 100)), float(rng.uniform(0, 55)), float(rng.uniform(-20, 20)), v, w)
        got = planner.rollouts(*pose)
        fresh = _planner(office, world, module).rollouts(*pose)
        for a, b in zip(got, fresh, strict=True):
            assert a.tobytes() == b.tobytes(), pose
    assert len(planner._speeds_memo) == 3 and len(planner._turns_memo) <= 4
    # what is kept cannot be changed by a caller
    with pytest.raises(ValueError):
        planner._speed_part(0.0)[0][0] = 1.0


def _rollouts_from_dynamics(planner, x, y, heading, v, omega):
    """The trajectory layer's futures composed from the public `dynamics` functions, as the
    planner computed them before its rollouts were fused (the reference of the fused ones)."""
    from rvspec.nav.model.dynamics import brake_ramp, compass_degrees, rollout_grid, rollout_profile
    from rvspec.nav.trajectory.dwa import _FutureRows

    speeds, turn_rates = _window_axes_numpy(planner, v, omega)
    rows = _FutureRows(speeds.size, turn_rates.size)
    xs, ys, hs = rollout_grid(x, y, heading, speeds, turn_rates, planner.dt, planner.steps)
    v_brake = max(0.0, v - planner.a_max * planner.dt)
    w_brake = math.copysign(max(0.0, abs(omega) - planner.alpha_max * planner.dt), omega)
    v0 = np.append(speeds, v_brake)
    w0 = np.append(turn_rates, w_brake)
    braking, fading = brake_ramp(v0, w0, planner.a_max, planner.alpha_max, planner.dt, planner.steps)
    profiles = np.vstack([np.broadcast_to(speeds[:, None], (speeds.size, planner.steps)), braking])
    px, py, ph = rollout_profile(x, y, heading, profiles[rows.profile_speed], fading, planner.dt, rows.profile_turn)
    degrees = compass_degrees(np.vstack([hs[: turn_rates.size], ph[-1:], ph[: turn_rates.size]]))
    return (v0[rows.first_speed], w0[rows.first_turn], np.vstack([xs, px]), np.vstack([ys, py]),
            np.vstack([hs, ph]), degrees[rows.orientation])


def test_fused_rollouts_are_the_dynamics_numbers_bit_for_bit(office, setup):
    # the fused rollouts must be the same floating-point numbers, not close ones: the
    # decisions (and so trajectories.csv) stay byte-identical
    world, module = setup
    rng = np.random.default_rng(5)
    for grid in (None, (3, 5), (1, 1), (20, 20)):
        planner = _planner(office, world, module, grid)
        for _ in range(60):
            v = float(rng.choice([0.0, planner.v_max, rng.uniform(0, planner.v_max)]))
            w = float(rng.choice([0.0, planner.w_max, -planner.w_max, rng.uniform(-planner.w_max, planner.w_max)]))
            pose = (float(rng.uniform(0, 100)), float(rng.uniform(0, 55)), float(rng.uniform(-20, 20)), v, w)
            got = planner.rollouts(*pose)
            want = _rollouts_from_dynamics(planner, *pose)
            for a, b in zip(got, want, strict=True):
                assert a.shape == b.shape and np.array_equal(a, b), pose


def test_rollouts_labelled_for_what_the_monitor_reads_decide_the_same(office, setup):
    # the planner labels the rollouts only for the regions the safety monitor reads (and the
    # lanes): the same decisions as labelling every region of the map
    world, module = setup
    spec = office.planner
    everything = TrajectoryPlanner(world, office.robots[0], spec, office.simulation.time_step)
    assert everything.labeller.observed is None
    safety = SafetyMonitor(module, office.trajectory_spec.names)
    assert safety.regions is not None
    assert everything.rollout_labeller(safety).observed == safety.regions & set(world.regions)
    rng = np.random.default_rng(8)
    nodes = list(office.graph.nodes.values())
    fields = [DistanceField(world, nodes[k], spec.grid_resolution, 1.2 * spec.grid_resolution) for k in (0, 5, 9)]
    checked = 0
    while checked < 40:
        x, y = float(rng.uniform(2, 100)), float(rng.uniform(2, 55))
        if world.wall_clearance(x, y) < 2.0:
            continue
        h, v = float(rng.uniform(0, 2 * math.pi)), float(rng.uniform(0, everything.v_max))
        others = [(x + float(rng.uniform(-6, 6)), y + float(rng.uniform(-6, 6)), 0.0, 1.0, 1.25, 0.0)]
        obstacles = MovingObstacles.constant_velocity(others, everything.dt, everything.steps)
        field = fields[checked % 3]
        fast = everything.plan(x, y, h, v, 0.0, field, obstacles, safety)
        plain = SafetyMonitor(module, office.trajectory_spec.names)
        plain.regions = None  # a monitor that does not say what it reads: every region is labelled
        slow = everything.plan(x, y, h, v, 0.0, field, obstacles, plain)
        assert fast == slow
        checked += 1
