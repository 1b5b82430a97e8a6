"""Field runs: scenarios and seeds simulated, each audited by the independent geometric check
(`rvspec.nav.sim.audit`), one Markdown table row per run.

    python -m bench.field scenarios/office.yaml --seeds 1-20 [--duration S] [--scale F] [--out DIR]
                          [--goal-choice plan]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import yaml

from rvspec.nav.model.scenario import parse_scenario, scale_lengths
from rvspec.nav.sim.audit import audit
from rvspec.nav.sim.simulate import Simulation


def run(path: str, seed: int | None, duration: float | None, scale: float, out: Path,
        goal_choice: str | None = None) -> dict:
    data = yaml.safe_load(Path(path).read_text())
    if seed is not None:
        data["simulation"]["seed"] = seed
    if goal_choice is not None:
        data["planner"]["goal_choice"] = goal_choice
    if scale != 1.0:
        data = scale_lengths(data, scale)
    scenario = parse_scenario(data, file=path, base_dir=Path(path).parent)
    sim = Simulation(scenario)
    sim.run(scenario.simulation.duration if duration is None else duration)
    sim.write(out)
    return audit(scenario, out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario")
    ap.add_argument("--seeds", default=None, help="e.g. 1-20 or 3,5 (default: the scenario's)")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--goal-choice", default=None, help="override planner.goal_choice (nearest, plan)")
    args = ap.parse_args()
    seeds: list[int | None] = [None]
    if args.seeds:
        seeds = []
        for part in args.seeds.split(","):
            a, _, b = part.partition("-")
            seeds += list(range(int(a), int(b or a) + 1))
    print("| scenario | seed | robots | rounds (min-max) | contacts | margin breaches | one-way | "
          "min wall clearance | min robot gap | longest w/o new location (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for seed in seeds:
        out = Path(args.out or tempfile.mkdtemp()) / f"seed{seed}"
        a = run(args.scenario, seed, args.duration, args.scale, out, args.goal_choice)
        r = list(a["rounds"].values())
        label = Path(args.scenario).stem + ("" if args.scale == 1 else f" x{args.scale:g}") + \
            ("" if args.goal_choice is None else f" ({args.goal_choice})")
        print(f"| {label} | {seed} | "
              f"{a['robots']} | {min(r)}-{max(r)} | {a['contacts']} | {a['margin_breaches']} | "
              f"{a['one_way_violations']} | {a['min_wall_clearance']:g} | {a['min_robot_gap']:g} | "
              f"{a['longest_without_new_location']:g} |", flush=True)


if __name__ == "__main__":
    main()
