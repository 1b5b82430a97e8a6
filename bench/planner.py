"""Planner benchmark: ms per control step of the trajectory layer (monitors included) with 45
and 400 candidate commands, and simulated seconds per wall second for a scenario.

    PYTHONPATH=. python bench/planner.py [scenario.yaml] [--duration S] [--repeat N]

Reference: PythonRobotics' DWA takes about 77 ms per step for ~280 candidates.
Targets: under 2 ms per step for 400 candidates; the office at least 50x faster than real time.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

from rvspec.nav.dwa import TrajectoryPlanner
from rvspec.nav.labelling import MovingObstacles
from rvspec.nav.monitors import SafetyMonitor, load_spec_module, observed_regions
from rvspec.nav.scenario import ScenarioError, load_scenario
from rvspec.nav.simulate import Simulation
from rvspec.nav.world import DistanceField, World

# poses (x, y, heading_deg, v) that exercise the hot path: in a one-way lane, at a door,
# in a chamfered corner, in open space; with another robot ahead of some of them
_CASES = [
    ((20.0, 25.0, 90.0, 4.0), "N15", (27.0, 25.5, 270.0, 3.0)),
    ((7.5, 38.0, 180.0, 2.0), "D1", None),
    ((46.0, 20.0, 180.0, 4.0), "D6A", (47.0, 12.0, 0.0, 2.0)),
    ((60.0, 50.0, 120.0, 5.0), "B", None),
]


def bench_trajectory_layer(scenario, grid: tuple[int, int], repeat: int) -> tuple[float, float, int]:
    """Mean wall and CPU ms per `TrajectoryPlanner.plan` call over the cases (fields
    precomputed), and the number of candidate commands."""
    world = World.from_scenario(scenario)
    module = load_spec_module(scenario.trajectory_spec, "specs.trajectory", "properties", str(scenario.path))
    planner_spec = dataclasses.replace(scenario.planner, velocity_grid=grid)
    robot = scenario.robots[0]
    dt = scenario.simulation.time_step
    planner = TrajectoryPlanner(world, robot, planner_spec, dt, observed_regions(module))
    res = scenario.planner.grid_resolution
    cases = []
    for (x, y, h, v), node, other in _CASES:
        field = DistanceField(world, scenario.graph.nodes[node], res, 1.2 * res)
        states = [] if other is None else [(other[0], other[1], math.radians(other[2]), other[3], robot.radius, 0.0)]
        obstacles = MovingObstacles.constant_velocity(states, dt, planner.steps)
        safety = SafetyMonitor(module, scenario.trajectory_spec.names)
        cases.append((x, y, math.radians(h), v, field, obstacles, safety))
    for c in cases:  # warm up
        planner.plan(c[0], c[1], c[2], c[3], 0.0, c[4], c[5], c[6])
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(repeat):
        for x, y, h, v, field, obstacles, safety in cases:
            planner.plan(x, y, h, v, 0.0, field, obstacles, safety)
    calls = repeat * len(cases)
    wall = (time.perf_counter() - start) / calls * 1000.0
    return wall, (time.process_time() - cpu) / calls * 1000.0, planner.candidate_count


def bench_scenario(path: str, duration: float | None) -> tuple[float, float, float, int]:
    scenario = load_scenario(path)
    sim = Simulation(scenario)
    # distance fields are computed on first use; count them as set-up, not as the loop
    for node in scenario.graph.nodes:
        sim.field(node)
    duration = scenario.simulation.duration if duration is None else duration
    start, cpu = time.perf_counter(), time.process_time()
    sim.run(duration)
    wall = time.perf_counter() - start
    return sim.time, wall, time.process_time() - cpu, sim.steps * len(sim.robots)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario", nargs="?", default="scenarios/office.yaml")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--repeat", type=int, default=300)
    args = ap.parse_args()
    scenario = load_scenario(args.scenario, check_files=False)
    print(f"trajectory layer ({scenario.planner.horizon:g} s horizon, dt {scenario.simulation.time_step:g} s, "
          f"{round(scenario.planner.horizon / scenario.simulation.time_step)} steps per rollout):")
    for grid in ((5, 9), (20, 20)):
        ms, cpu_ms, n = bench_trajectory_layer(scenario, grid, args.repeat)
        print(f"  {n:4d} candidates ({grid[0]} x {grid[1]}): {ms:7.3f} ms per control step "
              f"(CPU {cpu_ms:.3f} ms)")
    try:
        simulated, wall, cpu, robot_steps = bench_scenario(args.scenario, args.duration)
    except ScenarioError as exc:
        print(f"scenario not run: {exc}")
        return
    print(f"scenario {scenario.name}: {simulated:g} simulated s in {wall:.2f} wall s = "
          f"{simulated / wall:.1f}x real time ({wall / robot_steps * 1000:.3f} ms per robot step, "
          f"{len(scenario.robots)} robots); CPU {cpu:.2f} s = {simulated / cpu:.1f}x")


if __name__ == "__main__":
    main()
