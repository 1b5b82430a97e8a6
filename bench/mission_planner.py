"""Mission planner benchmark: ms per plan (one search of the product of a mission's automaton
and the route costs) for the missions of a scenario, from the states met along a round.

    PYTHONPATH=. python bench/mission_planner.py [scenario.yaml] [--repeat N] [--leg-cost time|length]

"cold" is the first plan of a robot, which also asks the route layer for the routes it has
not been asked for yet (Yen's k shortest paths checked by the route monitor, cached after
that; the robots share one route layer); "search" is a plan with the route costs known,
which is what every later plan costs (with a generator, as in the stack, so the search for
equally good plans towards other first goals is included). `--leg-cost time` (the default, as
in the stack) prices legs by `LegTimes` with `--door-time` seconds per door (10: about what
the office's robots measure), `length` by the route layer's lengths.
"""

from __future__ import annotations

import argparse
import random
import statistics
import time

from rvspec.nav.mission.planner import LegTimes, PlanChooser
from rvspec.nav.model.scenario import load_scenario
from rvspec.nav.sim.simulate import Simulation


def _states(sim, robot, goals):
    """The robot's mission monitor after walking `goals` (travel, then a step inside each)."""
    locations = sorted(sim.map.locations)
    monitor = robot.mission.monitor.monitor.copy()
    out = [monitor.copy()]
    for goal in goals:
        monitor.step({"inside": set(), "outside": set(locations)})
        monitor.step({"inside": {goal}, "outside": set(locations) - {goal}})
        out.append(monitor.copy())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="scenarios/office.yaml")
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--leg-cost", choices=("time", "length"), default="time")
    ap.add_argument("--door-time", type=float, default=10.0)
    args = ap.parse_args()
    sim = Simulation(load_scenario(args.scenario))
    for robot in sim.robots:
        mission = robot.spec.mission
        here = robot.navigator._here(robot.pose)
        route_cost = sim.map.routes.cost
        if args.leg_cost == "time":
            times = LegTimes(sim.map, robot.spec.max_speed)
            times.door_time = args.door_time
            route_cost = times.cost
        start = time.perf_counter()
        first = PlanChooser(random.Random(0)).choose(robot.mission.monitor.monitor, mission, here, route_cost)
        cold = time.perf_counter() - start
        walk = first.plan if first else ()
        times = []
        for k, monitor in enumerate(_states(sim, robot, walk)):
            at = here if k == 0 else walk[k - 1]
            for _ in range(args.repeat):
                chooser = PlanChooser(random.Random(0))  # as in the stack: ties are looked for
                chooser.choose(monitor, mission, at, route_cost)
                times.extend(chooser.timings)
        print(f"{robot.name} {mission}: plan {' '.join(walk)}; cold {cold * 1e3:.1f} ms, "
              f"search median {statistics.median(times) * 1e3:.3f} ms, "
              f"95th percentile {statistics.quantiles(times, n=20)[-1] * 1e3:.3f} ms "
              f"over {len(times)}")


if __name__ == "__main__":
    main()
