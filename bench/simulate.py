"""Simulation speed: `rvspec simulate`'s real-time factor by CPU and by wall time, the fast path
against the reference path (the code the fast path is tested against, kept in the tree) in the
same run, each in a fresh interpreter, alternating which goes first; the two runs' trajectories
and events must be byte-identical.

    python -m bench.simulate [--scenario scenarios/office.yaml] [--duration 600] [--rounds 3]
    python -m bench.simulate --parts     # one fast-path run, CPU time by part of the stack

Each run times the simulation's set-up and loop (not the writing); the real-time factor is the
simulated time over that CPU (`time.process_time`) or wall time. The machine is shared: CPU
time is the steadier figure; ranges are over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# argv: scenario, duration ("" = the scenario's), path ("fast" or "reference"), out dir
_RUN = """
import json, sys, time
from rvspec.nav.model.scenario import load_scenario
from rvspec.nav.sim.simulate import Simulation, use_reference_path
path, duration, which, out = sys.argv[1:5]
if which == "reference":
    use_reference_path()
scenario = load_scenario(path)
start, cpu = time.perf_counter(), time.process_time()
sim = Simulation(scenario)
sim.run(scenario.simulation.duration if duration == "" else float(duration))
wall, cpu = time.perf_counter() - start, time.process_time() - cpu
sim.write(out)
print(json.dumps({"wall": wall, "cpu": cpu, "simulated": sim.time}))
"""

COMPARED = ("trajectories.csv", "events.jsonl")


def run(scenario: str, duration: float | None, which: str, out: Path) -> dict:
    """One simulation in a fresh interpreter; its wall and CPU seconds and simulated time."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    done = subprocess.run(
        [sys.executable, "-c", _RUN, scenario, "" if duration is None else repr(duration), which, str(out)],
        env=env, cwd=str(ROOT), capture_output=True, text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"{which} run of {scenario} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def time_parts(scenario_path: str, duration: float | None) -> None:
    """One fast-path run in this process with the stack's main parts timed (CPU seconds,
    `time.process_time` around each call; the timing itself adds a little to each)."""
    import time
    from collections import Counter

    from rvspec.nav import navigator
    from rvspec.nav.mission import layer
    from rvspec.nav.model.scenario import load_scenario
    from rvspec.nav.monitors import SafetyMonitor
    from rvspec.nav.sim import simulate
    from rvspec.nav.trajectory import dwa, labelling

    spent: Counter = Counter()

    def timed(owner, name, label):
        inner = owner.__dict__[name]
        is_class = isinstance(inner, classmethod)
        fn = inner.__func__ if is_class else inner

        def wrapper(*a, **k):
            t = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[label] += time.process_time() - t
        setattr(owner, name, classmethod(wrapper) if is_class else wrapper)

    timed(simulate.Simulation, "step", "control steps, all robots")
    timed(dwa.TrajectoryPlanner, "_job", "  rollouts (and the regions near them)")
    timed(labelling, "label_map", "  map labels, all robots at once (label_map)")
    timed(navigator.Navigator, "decide", "  Navigator.decide")
    timed(layer.MissionLayer, "next_goal", "    mission layer (next_goal)")
    timed(labelling.MovingObstacles, "predicted", "    other robots' futures (MovingObstacles.predicted)")
    timed(dwa.TrajectoryPlanner, "_plan_fast", "    TrajectoryPlanner.plan")
    timed(labelling.Labeller, "with_obstacles", "      other robots in the labels (with_obstacles)")
    timed(SafetyMonitor, "holds_throughout", "      the monitors' batch (holds_throughout)")
    timed(dwa.TrajectoryPlanner, "_score_fast", "      scores (_score_fast)")
    timed(navigator.Navigator, "observe", "  Navigator.observe")
    dwa.label_map = labelling.label_map  # the trajectory layer calls it by its own name
    scenario = load_scenario(scenario_path)
    cpu = time.process_time()
    sim = simulate.Simulation(scenario)
    setup = time.process_time() - cpu
    sim.run(scenario.simulation.duration if duration is None else duration)
    total = time.process_time() - cpu
    decide = spent["  Navigator.decide"]
    inner = sum(v for k, v in spent.items() if k.startswith("    ") and not k.startswith("      "))
    spent["    route layer and the rest of decide"] = decide - inner
    print(f"{scenario_path}, {sim.time:g} s simulated: CPU {total:.2f} s ({sim.time / total:.1f}x real time), "
          f"of which set-up {setup:.2f} s")
    order = ["control steps, all robots", "  rollouts (and the regions near them)",
             "  map labels, all robots at once (label_map)", "  Navigator.decide", "    mission layer (next_goal)",
             "    route layer and the rest of decide", "    other robots' futures (MovingObstacles.predicted)",
             "    TrajectoryPlanner.plan", "      other robots in the labels (with_obstacles)",
             "      the monitors' batch (holds_throughout)", "      scores (_score_fast)", "  Navigator.observe"]
    for label in order:
        print(f"  {label:56s} {spent[label]:6.2f} s  {100 * spent[label] / total:5.1f}%")


def span(values: list[float], fmt: str = ".1f") -> str:
    lo, hi = min(values), max(values)
    return f"{lo:{fmt}}" if f"{lo:{fmt}}" == f"{hi:{fmt}}" else f"{lo:{fmt}}-{hi:{fmt}}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="scenarios/office.yaml")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--parts", action="store_true", help="instead: one fast-path run, CPU time by part")
    args = ap.parse_args()
    if args.parts:
        time_parts(args.scenario, args.duration)
        return 0
    factors = {(which, what): [] for which in ("fast", "reference") for what in ("cpu", "wall")}
    speedups = {"cpu": [], "wall": []}
    differing = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            order = ("reference", "fast") if k % 2 == 0 else ("fast", "reference")
            times = {}
            for which in order:
                times[which] = run(args.scenario, args.duration, which, Path(tmp) / which)
            same = all((Path(tmp) / "fast" / f).read_bytes() == (Path(tmp) / "reference" / f).read_bytes()
                       for f in COMPARED)
            differing += not same
            parts = []
            for what in ("cpu", "wall"):
                for which in ("fast", "reference"):
                    factors[which, what].append(times[which]["simulated"] / times[which][what])
                speedups[what].append(times["reference"][what] / times["fast"][what])
                parts.append(f"{what}: fast {times['fast'][what]:.2f} s ({factors['fast', what][-1]:.1f}x real time), "
                             f"reference {times['reference'][what]:.2f} s ({factors['reference', what][-1]:.1f}x), "
                             f"speed-up {speedups[what][-1]:.2f}x")
            print(f"round {k + 1}: {times['fast']['simulated']:g} s simulated; " + "; ".join(parts)
                  + ("; identical" if same else "; DIFFERENT trajectories or events"), flush=True)
    print(f"{args.scenario}, {args.rounds} rounds: real-time factor by CPU: fast {span(factors['fast', 'cpu'])}x, "
          f"reference {span(factors['reference', 'cpu'])}x (speed-up {span(speedups['cpu'], '.2f')}x); by wall: "
          f"fast {span(factors['fast', 'wall'])}x, reference {span(factors['reference', 'wall'])}x "
          f"(speed-up {span(speedups['wall'], '.2f')}x)")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
