"""Where robots lose time: per robot and leg (location to location), the time spent driving,
waiting for a door or narrow run (and for whom), yielding or backing off, and standing still
otherwise (near which door), read from the route layer's state at every control step.

    python -m bench.plan_stalls SCENARIO --seeds 7 [--goal-choice plan|nearest] [--duration S]

Prints, per seed, one line per robot (totals) and one per leg; the totals are summed over the
seeds at the end. "wait D4 (G3 12 s, G2 4 s)": waiting for door D4 while G3, then G2, held it.
"""

from __future__ import annotations

import argparse
import math
from collections import Counter, defaultdict
from dataclasses import replace

from bench.goal_choice import parse_seeds

_STILL = 0.2  # below this speed (map units per second) a robot counts as standing


def _near_door(nav, x: float, y: float) -> str | None:
    doors = nav.map.doors
    name = min(doors, key=lambda d: math.dist((x, y), doors[d].position))
    return name if math.dist((x, y), doors[name].position) <= nav.map.door_release_distance else None


def _state(sim, robot) -> tuple[str, str | None, tuple[str, ...]]:
    """(kind, resource, holders) of one robot this step."""
    nav = robot.navigator
    route = nav.route
    if nav.mission.finished:
        return "done", None, ()
    if nav.yield_until > sim.time:
        return "yield", _near_door(nav, robot.x, robot.y), ()
    if route.waiting:
        node = route.sub_goal
        res = nav.map.reservations
        if node in nav.map.doors:
            resource = node
        else:
            run, _ = route.narrow_run()
            resource = "~".join(sorted(run[0])) if run else str(node)
        holders = tuple(sorted(res.holders.get(resource, set()) - {robot.name}))
        return "wait", resource, holders
    if abs(robot.v) < _STILL:
        return "still", _near_door(nav, robot.x, robot.y), ()
    return "drive", None, ()


def diagnose(path: str, seed: int, choice: str, duration: float | None) -> dict:
    """Per robot: totals and legs, each a Counter of seconds by (kind, resource) plus the
    holders waited for."""
    from rvspec.nav.model.scenario import load_scenario
    from rvspec.nav.sim.simulate import Simulation

    sc = load_scenario(path)
    sc = replace(sc, simulation=replace(sc.simulation, seed=seed),
                 planner=replace(sc.planner, goal_choice=choice))
    sim = Simulation(sc)
    dt = sim.dt
    steps = int(round((sc.simulation.duration if duration is None else duration) / dt))
    legs: dict[str, list] = {r.name: [] for r in sim.robots}
    current = {r.name: [None, "start", Counter(), Counter()] for r in sim.robots}
    for _ in range(steps):
        states = {r.name: _state(sim, r) for r in sim.robots}
        before = {r.name: len(r.reached) for r in sim.robots}
        sim.step()
        for r in sim.robots:
            kind, resource, holders = states[r.name]
            leg = current[r.name]
            leg[2][(kind, resource)] += dt
            for h in holders:
                leg[3][(resource, h)] += dt
            if len(r.reached) != before[r.name]:
                leg[0] = r.reached[-1]
                legs[r.name].append(leg)
                current[r.name] = [None, r.reached[-1], Counter(), Counter()]
    for r in sim.robots:
        leg = current[r.name]
        leg[0] = "(end)"
        legs[r.name].append(leg)
    return {"rounds": {r.name: r.mission.rounds for r in sim.robots}, "legs": legs}


def _text(times: Counter, holders: Counter) -> str:
    parts = []
    by_kind = defaultdict(float)
    for (kind, _), s in times.items():
        by_kind[kind] += s
    for kind in ("drive", "wait", "still", "yield", "done"):
        if by_kind[kind] < 0.05:
            continue
        detail = ""
        if kind != "drive":
            where = sorted(((s, res) for (k, res), s in times.items() if k == kind and s >= 1), reverse=True)
            items = []
            for s, res in where:
                who = ""
                if kind == "wait":
                    hs = sorted(((t, h) for (rr, h), t in holders.items() if rr == res), reverse=True)
                    who = " (" + ", ".join(f"{h} {t:.0f} s" for t, h in hs) + ")" if hs else " (queue)"
                items.append(f"{res or 'open'} {s:.0f} s{who}")
            detail = ": " + ", ".join(items) if items else ""
        parts.append(f"{kind} {by_kind[kind]:.0f} s{detail}")
    return "; ".join(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario")
    ap.add_argument("--seeds", default="7")
    ap.add_argument("--goal-choice", default="plan", choices=("plan", "nearest"))
    ap.add_argument("--duration", type=float, default=None)
    args = ap.parse_args(argv)
    grand: dict[str, list[Counter]] = defaultdict(lambda: [Counter(), Counter()])
    for seed in parse_seeds(args.seeds):
        result = diagnose(args.scenario, seed, args.goal_choice, args.duration)
        print(f"seed {seed} {args.goal_choice}: rounds "
              + " ".join(f"{k} {v}" for k, v in result["rounds"].items()), flush=True)
        for name, legs in result["legs"].items():
            total, holders = Counter(), Counter()
            for leg in legs:
                total.update(leg[2])
                holders.update(leg[3])
            grand[name][0].update(total)
            grand[name][1].update(holders)
            print(f"  {name}: {_text(total, holders)}")
            for to, frm, times, hs in legs:
                print(f"    {frm} -> {to}: {sum(times.values()):.0f} s: {_text(times, hs)}")
    print("all seeds:")
    for name, (total, holders) in grand.items():
        print(f"  {name}: {_text(total, holders)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
