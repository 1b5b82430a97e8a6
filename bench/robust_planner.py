"""The DWA's clearance term against the trajectory spec's robustness (planner.score), on the
shipped scenarios: one `rvspec sweep` per scenario with both scores on the same spec
(a copy of the scenario whose trajectory spec is specs/margins.rv: CA and CLEAR, plus the
one-way rules where the map has the lanes), then a
table of rounds, minimum wall clearance and robot gap, time near walls, brakes and monitor
violations per score (the audit's numbers, rvspec/nav/sim/audit.py).

    python -m bench.robust_planner --out out/robust_planner [--seeds 7] [--scenarios office,ring]

Runs already complete in --out are kept (the sweep's own resume), so the table can be
printed again with the same command.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import shapely
import yaml

from rvspec.nav.model.scenario import load_scenario
from rvspec.nav.sim.audit import audit, read_tracks

ROOT = Path(__file__).resolve().parents[1]
WITH_LANES = {"office", "office8", "delivery"}
SCENARIOS = ("office", "office8", "delivery", "ring", "tjunction", "warehouse", "corridor_swap")
NEAR = 1.0  # dm of free space (beyond the footprint) counted as "near a wall"


def sweep(name: str, seeds: str, out: Path, workers: int) -> Path:
    """Sweep planner.score over a copy of the scenario whose trajectory spec is margins.rv
    (written next to the results, its spec paths made absolute)."""
    props = ["CA", "CLEAR", "OWE", "OWW"] if name in WITH_LANES else ["CA", "CLEAR"]
    source = ROOT / "scenarios" / f"{name}.yaml"
    data = yaml.safe_load(source.read_text())
    for ref in data["specs"].values():
        ref["file"] = str((source.parent / ref["file"]).resolve())
    data["specs"]["trajectory"] = {"file": str(ROOT / "specs" / "margins.rv"), "properties": props}
    target = out / name
    target.mkdir(parents=True, exist_ok=True)
    scenario = target / f"{name}.yaml"
    scenario.write_text(yaml.safe_dump(data, sort_keys=False))
    cmd = [sys.executable, "-m", "rvspec.cli", "sweep", str(scenario), "--seeds", seeds,
           "--set", "planner.score=clearance,robustness", "--workers", str(workers),
           "--out", str(target), "--quiet"]
    subprocess.run(cmd, check=True)
    return target


def near_wall_time(scenario, run_dir: Path) -> float:
    """Robot-seconds with less than NEAR dm between footprint and wall."""
    walls = shapely.MultiLineString([list(w) for w in scenario.map.walls])
    radius = {r.name: r.radius for r in scenario.robots}
    total = 0
    for name, t in read_tracks(run_dir / "trajectories.csv").items():
        gap = shapely.distance(walls, shapely.points(t[:, 1:3])) - radius[name]
        total += int((gap < NEAR).sum())
    return total * scenario.simulation.time_step


def summarise(name: str, target: Path) -> list[dict]:
    rows = []
    for run_dir in sorted(p for p in target.iterdir() if (p / "metrics.json").exists()):
        scenario = load_scenario(run_dir / "scenario.yaml")
        a = audit(scenario, run_dir)
        metrics = json.loads((run_dir / "metrics.json").read_text())
        brakes = sum(m.get("brakes", 0) for m in metrics["robots"].values())
        rows.append({
            "scenario": name, "score": scenario.planner.score, "seed": scenario.simulation.seed,
            "rounds": sum(a["rounds"].values()), "min_wall": a["min_wall_clearance"],
            "min_robot": a["min_robot_gap"], "near_wall_s": round(near_wall_time(scenario, run_dir), 1),
            "brakes": brakes, "violations": a["monitor_violations"], "contacts": a["contacts"],
        })
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/robust_planner")
    ap.add_argument("--seeds", default="7")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    out = Path(args.out)
    rows = []
    for name in args.scenarios.split(","):
        rows += summarise(name, sweep(name, args.seeds, out, args.workers))
    keys = list(rows[0])
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(str(r[k]) for k in keys) + " |")
    with open(out / "table.csv", "w", newline="") as f:
        w = csv.DictWriter(f, keys)
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
