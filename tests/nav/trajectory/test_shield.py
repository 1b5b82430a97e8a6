"""The safety shield predicts what is executed.

Property: in random worlds (walls anywhere) with random robots and random commands, whenever
the shield says a command is safe, the executed step keeps the margin to walls and robots, and
every robot can still stop safely afterwards. Checked with shapely and a step-by-step
integration written here, not with the monitors or the planner's own rollouts.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings, target
from hypothesis import strategies as st

from rvspec.nav.model.dynamics import advance, brake_ramp, rollout
from rvspec.nav.model.scenario import MapSpec, PlannerSpec, RobotSpec, SpecRef
from rvspec.nav.model.world import DistanceField, World
from rvspec.nav.monitors import SafetyMonitor, load_spec_module
from rvspec.nav.trajectory.dwa import TrajectoryPlanner
from rvspec.nav.trajectory.labelling import MovingObstacles, OtherRobot

ROOT = Path(__file__).resolve().parents[3]
DT = 0.2
RADIUS = 1.25
MARGIN = 0.25
ACCEL = 5.0
TURN_ACCEL = 240.0
V_MAX = 5.0
W_MAX = 120.0
PLANNER = PlannerSpec(
    velocity_grid=(5, 9), angular_grid_exponent=3.0, horizon=2.0, safety_margin=MARGIN,
    weight_speed=0.3, weight_goal_distance=4.0, weight_clearance=0.5, weight_heading=0.5,
    clearance_cap=3.0, waypoint_radius=2.5, stuck_time=4.0, grid_resolution=0.5,
)


@pytest.fixture(scope="module")
def ca_module():
    return load_spec_module(SpecRef(ROOT / "specs" / "safety.rv", ("CA",)), "specs.trajectory", "properties", "test")


def _spec(name: str) -> RobotSpec:
    return RobotSpec(name, (0.0, 0.0, 0.0), RADIUS, V_MAX, ACCEL, W_MAX, TURN_ACCEL, "M")


def _independent_brake(x, y, h, v, w, steps):
    """Centres while braking fully from (v, w) after holding it one step, integrated one step
    at a time with math (not numpy, not the planner's rollouts)."""
    out = []
    a, alpha = ACCEL * DT, math.radians(TURN_ACCEL) * DT
    for k in range(steps):
        vk = max(0.0, v - a * k)
        wk = math.copysign(max(0.0, abs(w) - alpha * k), w)
        half = 0.5 * wk * DT
        chord = vk * DT * (math.sin(half) / half if half else 1.0)
        x += chord * math.sin(h + half)
        y += chord * math.cos(h + half)
        h += 2 * half
        out.append((x, y))
    return out


def _stopping_keeps_margin(walls, robots, steps=10, tol=1e-9) -> bool:
    """Every robot braking fully from now keeps the margin to walls and to the others braking."""
    futures = []
    for x, y, h, v, w in robots:
        vb = max(0.0, v - ACCEL * DT)
        wb = math.copysign(max(0.0, abs(w) - math.radians(TURN_ACCEL) * DT), w)
        futures.append(_independent_brake(x, y, h, vb, wb, steps))
    return _keeps_margin(walls, [[(r[0], r[1])] + f for r, f in zip(robots, futures, strict=True)], tol)


def _keeps_margin(walls, tracks, tol=1e-9) -> bool:
    for track in tracks:
        if shapely.distance(walls, shapely.points(track)).min() <= RADIUS + MARGIN - tol:
            return False
    for i, a in enumerate(tracks):
        for b in tracks[i + 1:]:
            gap = np.hypot(*(np.array(a) - np.array(b)).T).min()
            if gap <= 2 * RADIUS + MARGIN - tol:
                return False
    return True


@st.composite
def worlds(draw):
    """A box with a few random walls, and 2 to 4 robots close together, moving."""
    w = draw(st.floats(24.0, 40.0))
    h = draw(st.floats(20.0, 30.0))
    walls = [((0.0, 0.0), (w, 0.0), (w, h), (0.0, h), (0.0, 0.0))]
    for _ in range(draw(st.integers(0, 3))):
        p = (draw(st.floats(2.0, w - 2.0)), draw(st.floats(2.0, h - 2.0)))
        angle = draw(st.floats(0.0, math.pi))
        length = draw(st.floats(1.0, 8.0))
        walls.append((p, (p[0] + length * math.cos(angle), p[1] + length * math.sin(angle))))
    cx, cy = draw(st.floats(5.0, w - 5.0)), draw(st.floats(5.0, h - 5.0))
    robots = []
    if draw(st.booleans()):
        # a convoy: a leader that may brake and followers close behind it, where a brake
        # predicted other than as executed shows up first
        heading = draw(st.floats(0.0, 2 * math.pi))
        back = 0.0
        for _ in range(draw(st.integers(2, 3))):
            robots.append((cx - back * math.sin(heading), cy - back * math.cos(heading),
                           heading + draw(st.floats(-0.2, 0.2)), draw(st.floats(2.0, V_MAX)), 0.0))
            back += draw(st.floats(2.8, 6.0))
    for _ in range(draw(st.integers(0 if robots else 2, 4 - len(robots)))):
        robots.append((
            cx + draw(st.floats(-5.0, 5.0)), cy + draw(st.floats(-5.0, 5.0)),
            draw(st.floats(0.0, 2 * math.pi)), draw(st.floats(0.0, V_MAX)),
            math.radians(draw(st.floats(-W_MAX, W_MAX))),
        ))
    # a drawn index into each robot's window; the leader often picks the full brake (0, 4)
    commands = [draw(st.integers(0, 44)) for _ in robots]
    goal = (draw(st.floats(1.5, w - 1.5)), draw(st.floats(1.5, h - 1.5)))
    return (w, h), walls, robots, commands, goal


def _step_with_shield(ca_module, box, walls, robots, commands, goal):
    """One control step: each robot in turn takes its drawn command if the shield says it is
    safe, else the shield's own choice (a safe command or the full brake). Returns the new
    states and how many drawn commands the shield called safe."""
    world = World(MapSpec((0.0, 0.0, *box), tuple(walls), {}, {}, {}), index_resolution=0.25)
    field = DistanceField(world, goal, 0.5, 0.6)
    decided = {}
    said_safe = 0
    chosen = []
    for k, (x, y, h, v, w) in enumerate(robots):
        planner = TrajectoryPlanner(world, _spec(f"r{k}"), PLANNER, DT)
        safety = SafetyMonitor(ca_module, ("CA",))
        others = [
            OtherRobot(f"r{j}", ox, oy, oh, ov, ow, RADIUS, ACCEL, math.radians(TURN_ACCEL), V_MAX, decided.get(j))
            for j, (ox, oy, oh, ov, ow) in enumerate(robots) if j != k
        ]
        obstacles = MovingObstacles.predicted(others, DT, planner.steps)
        vs, ws, *_, safe = planner.evaluate(x, y, h, v, w, obstacles, safety)
        i = commands[k] % safe.size
        if safe[i]:
            said_safe += 1
            command = (float(vs[i]), float(ws[i]))
        else:
            d = planner.plan(x, y, h, v, w, field, obstacles, safety)
            command = (d.v, d.omega)
        decided[k] = command
        chosen.append(command)
    after = []
    for (x, y, h, _, _), (v, w) in zip(robots, chosen, strict=True):
        after.append((*advance(x, y, h, v, w, DT), v, w))
    return after, said_safe


@settings(max_examples=int(__import__("os").environ.get("SHIELD_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(worlds())
def test_whenever_the_shield_says_safe_the_executed_step_keeps_the_margin(ca_module, case):
    box, walls, robots, commands, goal = case
    geometry = shapely.MultiLineString([list(wall) for wall in walls])
    # the invariant the shield keeps: at the start every robot can still stop safely
    assume(_stopping_keeps_margin(geometry, robots))
    after, said_safe = _step_with_shield(ca_module, box, walls, robots, commands, goal)
    target(float(said_safe))  # steer the search to cases where drawn commands pass the shield
    assert _keeps_margin(geometry, [[(x, y)] for x, y, *_ in after])
    # ... and the invariant holds again, so the next step has a safe brake too
    assert _stopping_keeps_margin(geometry, after)


def test_the_property_is_not_vacuous(ca_module):
    # close encounters where the shield does accept commands, so the property above bites
    box, walls = (20.0, 14.0), [((0.0, 0.0), (20.0, 0.0), (20.0, 14.0), (0.0, 14.0), (0.0, 0.0))]
    robots = [(6.0, 5.0, math.radians(90), 3.0, 0.0), (6.0, 9.0, math.radians(90), 3.0, 0.0)]
    after, said_safe = _step_with_shield(ca_module, box, walls, robots, [22, 22], (18.0, 7.0))
    assert said_safe == 2
    # ... and it refuses what would breach the margin: head-on at full speed, 4.2 apart
    robots = [(6.0, 7.0, math.radians(90), 5.0, 0.0), (10.2, 7.0, math.radians(270), 5.0, 0.0)]
    _, said_safe = _step_with_shield(ca_module, box, walls, robots, [44, 44], (18.0, 7.0))
    assert said_safe == 0


def test_a_braking_robot_is_predicted_exactly_as_executed():
    # the cause: braking predicted with continuous deceleration while the executed
    # brake holds each reduced command for a whole step
    x, y, h, v, w = 3.0, 4.0, 0.7, 4.3, 1.1
    other = OtherRobot("o", x, y, h, v, w, RADIUS, ACCEL, math.radians(TURN_ACCEL), V_MAX)
    fx, fy = other.stopping_future(DT, 10)
    executed = []
    for _ in range(10):
        # what a braked `Decision` is: the window's first braking command
        v = max(0.0, v - ACCEL * DT)
        w = math.copysign(max(0.0, abs(w) - math.radians(TURN_ACCEL) * DT), w)
        x, y, h = advance(x, y, h, v, w, DT)
        executed.append((x, y))
    assert np.abs(np.column_stack([fx, fy]) - np.array(executed)).max() < 1e-12
    # and a decided command then the brake: the same as the planner's own "then brake" row
    other = OtherRobot("o", 3.0, 4.0, 0.7, 4.3, 1.1, RADIUS, ACCEL, math.radians(TURN_ACCEL), V_MAX, (4.0, 0.5))
    fx, fy = other.stopping_future(DT, 10)
    assert np.allclose(np.column_stack([fx, fy]), _independent_brake(3.0, 4.0, 0.7, 4.0, 0.5, 10), atol=1e-12)


def test_the_executed_step_is_the_first_step_of_the_prediction():
    planner = TrajectoryPlanner(World(MapSpec((0, 0, 30, 30), (((0, 0), (30, 0), (30, 30), (0, 30), (0, 0)),),
                                              {}, {}, {})), _spec("r"), PLANNER, DT)
    vs, ws, xs, ys, hs, _ = planner.rollouts(15.0, 15.0, 0.4, 3.0, 0.3)
    for i in range(vs.size):
        assert advance(15.0, 15.0, 0.4, vs[i], ws[i], DT) == pytest.approx((xs[i, 0], ys[i, 0], hs[i, 0]), abs=1e-12)
    # the brake rows are the discrete brake
    n = (vs.size - 1) // 3
    bv, bw = brake_ramp(vs[2 * n: 3 * n], ws[2 * n: 3 * n], ACCEL, math.radians(TURN_ACCEL), DT, planner.steps)
    for i in range(0, n, 7):
        track = _independent_brake(15.0, 15.0, 0.4, vs[2 * n + i], ws[2 * n + i], planner.steps)
        assert np.allclose(np.column_stack([xs[2 * n + i], ys[2 * n + i]]), track, atol=1e-12)
    assert rollout(0, 0, 0, np.array([1.0]), np.array([0.0]), DT, 1)[1][0, 0] == pytest.approx(DT)
    assert bv.shape == (n, planner.steps) and bw.shape == (n, planner.steps)


def test_two_robots_at_rest_just_over_the_margin_are_not_frozen(ca_module):
    # office seeds 7 and 8 with the planner: two robots at rest 0.257 apart (margin 0.25) each
    # saw the other's holding copy grown by its window (0.1 here), so no command was
    # admissible, not even staying put, and both stayed braked for the rest of the run. The
    # holding copies are courtesy: held to the stopping futures alone, the robot moves away.
    box, walls = (30.0, 20.0), [((0.0, 0.0), (30.0, 0.0), (30.0, 20.0), (0.0, 20.0), (0.0, 0.0))]
    world = World(MapSpec((0.0, 0.0, *box), tuple(walls), {}, {}, {}), index_resolution=0.25)
    gap = 2 * RADIUS + MARGIN + 0.007
    # facing each other: only turning on the spot (or backing away, which is not in the
    # window) could keep the margin against the grown holding copy
    me, other = (12.0, 10.0, math.radians(90)), (12.0 + gap, 10.0, math.radians(270))
    planner = TrajectoryPlanner(world, _spec("r0"), PLANNER, DT)
    safety = SafetyMonitor(ca_module, ("CA",))
    obstacles = MovingObstacles.predicted(
        [OtherRobot("r1", *other, 0.0, 0.0, RADIUS, ACCEL, math.radians(TURN_ACCEL), V_MAX)],
        DT, planner.steps)
    *_, safe = planner.evaluate(*me, 0.0, 0.0, obstacles, safety)
    assert not safe.any(), "the courtesy copy alone leaves nothing admissible"
    d = planner.plan(*me, 0.0, 0.0, DistanceField(world, (3.0, 10.0), 0.5, 0.6), obstacles, safety)
    assert not d.braked and d.safe > 0
    x, y, h = advance(*me, d.v, d.omega, DT)
    geometry = shapely.MultiLineString([list(wall) for wall in walls])
    assert _keeps_margin(geometry, [[(x, y)], [other[:2]]])
    assert _stopping_keeps_margin(geometry, [(x, y, h, d.v, d.omega), (*other, 0.0, 0.0)])
