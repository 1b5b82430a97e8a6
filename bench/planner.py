"""Planner benchmark: ms per control step of the trajectory layer (monitors included) with 45
and 400 candidate commands (the baseline), the cost per robot-step of the whole stack with 1, 2,
4, 8 and 16 robots in the office, and simulated seconds per wall second for a scenario; costs
are also given relative to the baseline measured in the same run (this machine is shared and
its speed moves by 2x between runs, the ratios much less).

    PYTHONPATH=. python bench/planner.py [scenario.yaml] [--duration S] [--repeat N] [--scaling S]

Reference: PythonRobotics' DWA takes about 77 ms per step for ~280 candidates.
Targets: under 2 ms per step for 400 candidates; the office at least 50x faster than real time;
cost per robot-step linear or better in the number of robots.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import yaml

from rvspec.nav.model.scenario import ScenarioError, load_scenario, parse_scenario
from rvspec.nav.model.world import DistanceField, World
from rvspec.nav.monitors import SafetyMonitor, load_spec_module, observed_regions
from rvspec.nav.sim.simulate import Simulation
from rvspec.nav.trajectory.dwa import TrajectoryPlanner
from rvspec.nav.trajectory.labelling import MovingObstacles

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


# starts for up to 16 robots in the office (the 8-robot office's, then 8 more), missions M1..M4
_STARTS = [
    (20, 50, 90), (90, 48, 180), (10, 10, 0), (65, 12, 270), (60, 50, 90), (30, 8, 0), (90, 12, 270),
    (10, 45, 90), (25, 52, 90), (88, 52, 180), (15, 4, 90), (46, 50, 180), (47, 10, 0), (62, 4, 90),
    (96, 6, 0), (46, 30, 0),
]


def bench_robot_counts(path: str, counts, duration: float) -> list[tuple[int, float]]:
    """CPU ms per robot-step of the whole stack (all layers, the simulator, the monitors) with
    `counts` robots in the office, over `duration` simulated seconds (fields precomputed)."""
    data = yaml.safe_load(Path(path).read_text())
    out = []
    for n in counts:
        data["robots"] = [{"name": f"G{k + 1}", "start": list(_STARTS[k]), "mission": f"M{k % 4 + 1}"}
                          for k in range(n)]
        scenario = parse_scenario(data, file=path, base_dir=Path(path).parent)
        sim = Simulation(scenario)
        for node in scenario.graph.nodes:
            sim.field(node)
        cpu = time.process_time()
        sim.run(duration)
        out.append((n, (time.process_time() - cpu) / (sim.steps * n) * 1000.0))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario", nargs="?", default="scenarios/office.yaml")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--repeat", type=int, default=300)
    ap.add_argument("--scaling", type=float, default=20.0, help="simulated seconds per robot count")
    args = ap.parse_args()
    scenario = load_scenario(args.scenario, check_files=False)
    print(f"trajectory layer ({scenario.planner.horizon:g} s horizon, dt {scenario.simulation.time_step:g} s, "
          f"{round(scenario.planner.horizon / scenario.simulation.time_step)} steps per rollout):")
    baseline = None
    for grid in ((5, 9), (20, 20)):
        ms, cpu_ms, n = bench_trajectory_layer(scenario, grid, args.repeat)
        baseline = cpu_ms if baseline is None else baseline
        print(f"  {n:4d} candidates ({grid[0]} x {grid[1]}): {ms:7.3f} ms per control step "
              f"(CPU {cpu_ms:.3f} ms)")
    if args.scaling > 0 and scenario.name.startswith("office"):
        print(f"whole stack, CPU per robot-step ({args.scaling:g} simulated s each; baseline = one "
              f"45-candidate trajectory-layer call, {baseline:.3f} ms):")
        for n, ms in bench_robot_counts(args.scenario, (1, 2, 4, 8, 16), args.scaling):
            print(f"  {n:2d} robots: {ms:7.3f} ms per robot-step = {ms / baseline:5.2f} x baseline")
    try:
        simulated, wall, cpu, robot_steps = bench_scenario(args.scenario, args.duration)
    except ScenarioError as exc:
        print(f"scenario not run: {exc}")
        return
    print(f"scenario {scenario.name}: {simulated:g} simulated s in {wall:.2f} wall s = "
          f"{simulated / wall:.1f}x real time ({wall / robot_steps * 1000:.3f} ms per robot step, "
          f"{len(scenario.robots)} robots); CPU {cpu:.2f} s = {simulated / cpu:.1f}x; "
          f"CPU per robot step {cpu / robot_steps * 1000:.3f} ms = {cpu / robot_steps * 1000 / baseline:.2f} x baseline")


if __name__ == "__main__":
    main()
