"""Field runs: scenarios and seeds simulated, each audited by the independent geometric check
(`rvspec.nav.sim.audit`), one Markdown table row per run, with the longest wait for a turn and
the longest time without a new location of every robot.

    python -m bench.field SCENARIO... [--seeds 1-20] [--duration S] [--scale F] [--out DIR]
                          [--goal-choice plan,nearest] [--start-jitter D,H] [--robots N] [--jobs N]
    python -m bench.field --criteria [--seeds 1-20] [--jobs N] [--duration S]

`--robots N` puts N robots in an office-family scenario (the starts and missions of
bench/planner.py's robot counts, up to 16). `--criteria` runs what the traffic schedule must
meet (docs/traffic.md): every shipped scenario and the two maps of bench/maps/ (written for it,
not tuned on) over the seeds with start jitter 3 dm, 30 deg and both goal choices, and the
office with 12 and 16 robots; each row says whether the run meets the criteria (0 contacts,
0 margin breaches, 0 one-way violations, no robot with an unfinished mission more than
`--limit` s, default 90, without a new location), the last lines sum up per scenario and
choice. That is 20 x 2 x 11 = 440 runs of 2-10 minutes: hours of CPU, for `--jobs` cores.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import tempfile
from pathlib import Path

import yaml

from rvspec.nav.model.scenario import parse_scenario, scale_lengths
from rvspec.nav.sim.audit import audit
from rvspec.nav.sim.simulate import Simulation

ROOT = Path(__file__).resolve().parents[1]
UNSEEN = ("bench/maps/cross.yaml", "bench/maps/rooms.yaml")
LIMIT = 90.0


def with_robots(data: dict, n: int) -> dict:
    """The office scenario `data` with `n` robots (bench/planner.py's starts, missions M1..M4)."""
    from bench.planner import _STARTS as OFFICE_STARTS

    if not 1 <= n <= len(OFFICE_STARTS):
        raise SystemExit(f"--robots: 1 to {len(OFFICE_STARTS)} robots in the office, got {n}")
    data["robots"] = [{"name": f"G{k + 1}", "start": list(OFFICE_STARTS[k]), "mission": f"M{k % 4 + 1}"}
                      for k in range(n)]
    return data


def run(path: str, seed: int | None, duration: float | None, scale: float, out: Path,
        goal_choice: str | None = None, jitter: tuple[float, float] | None = None,
        robots: int | None = None) -> dict:
    """One run, written to `out` and audited; the audit with the robots' longest waits."""
    data = yaml.safe_load(Path(path).read_text())
    if seed is not None:
        data["simulation"]["seed"] = seed
    if goal_choice is not None:
        data["planner"]["goal_choice"] = goal_choice
    if jitter is not None:
        data["simulation"]["start_jitter"] = {"position": jitter[0], "heading": jitter[1]}
    if robots is not None:
        data = with_robots(data, robots)
    if scale != 1.0:
        data = scale_lengths(data, scale)
    scenario = parse_scenario(data, file=path, base_dir=Path(path).parent)
    sim = Simulation(scenario)
    sim.run(scenario.simulation.duration if duration is None else duration)
    metrics = sim.write(out)
    result = audit(scenario, out)
    result["waits"] = {n: m["longest_wait"] for n, m in metrics["robots"].items()}
    return result


def meets(a: dict, limit: float) -> bool:
    return (a["contacts"] == 0 and a["margin_breaches"] == 0 and a["one_way_violations"] == 0
            and a["longest_without_new_location"] <= limit)


def _seeds(text: str | None) -> list[int | None]:
    if not text:
        return [None]
    seeds: list[int | None] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        seeds += list(range(int(a), int(b or a) + 1))
    return seeds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenarios", nargs="*")
    ap.add_argument("--seeds", default=None, help="e.g. 1-20 or 3,5 (default: the scenario's; 1-20 with --criteria)")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--goal-choice", default=None, help="override planner.goal_choice: nearest, plan or both, comma-separated")
    ap.add_argument("--start-jitter", default=None, help="D,H: simulation.start_jitter (position, heading degrees)")
    ap.add_argument("--robots", type=int, default=None, help="N robots in an office-family scenario")
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (one process each)")
    ap.add_argument("--criteria", action="store_true", help="the traffic schedule's criteria (see above)")
    ap.add_argument("--limit", type=float, default=LIMIT, help="seconds without a new location allowed")
    args = ap.parse_args()
    if not args.scenarios and not args.criteria:
        ap.error("name a scenario, or --criteria")
    jitter = tuple(float(v) for v in args.start_jitter.split(",")) if args.start_jitter else None
    choices: list[str | None] = args.goal_choice.split(",") if args.goal_choice else [None]
    seeds = _seeds(args.seeds)
    # (scenario, robots override)
    cases: list[tuple[str, int | None]] = [(s, args.robots) for s in args.scenarios]
    if args.criteria:
        seeds = _seeds(args.seeds or "1-20")
        choices = args.goal_choice.split(",") if args.goal_choice else ["plan", "nearest"]
        jitter = jitter or (3.0, 30.0)
        shipped = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "scenarios").glob("*.yaml"))
        cases = [(s, None) for s in shipped + list(UNSEEN)] + [("scenarios/office.yaml", 12), ("scenarios/office.yaml", 16)]
    base = Path(args.out or tempfile.mkdtemp())
    print("| scenario | seed | robots | rounds (min-max, total) | contacts | margin breaches | one-way | "
          "min wall clearance | min robot gap | longest w/o new location (s) | longest wait per robot (s) | "
          f"meets (<= {args.limit:g} s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    jobs = []
    for path, robots in cases:
        for choice in choices:
            for seed in seeds:
                label = Path(path).stem + ("" if robots is None else f" x{robots}") + \
                    ("" if args.scale == 1 else f" scaled {args.scale:g}") + ("" if choice is None else f" ({choice})")
                out = base / f"{label.replace(' ', '_')}-seed{seed}"
                jobs.append((label, seed, (path, seed, args.duration, args.scale, out, choice, jitter, robots)))
    totals: dict[str, list] = {}
    with cf.ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [(label, seed, pool.submit(run, *job)) for label, seed, job in jobs]
        for label, seed, fut in futures:
            a = fut.result()
            r = list(a["rounds"].values())
            ok = meets(a, args.limit)
            t = totals.setdefault(label, [0, 0, 0.0, 0])
            t[0] += sum(r)
            t[1] += 1
            t[2] = max(t[2], a["longest_without_new_location"])
            t[3] += not ok
            waits = ", ".join(f"{n} {w:g}" for n, w in a["waits"].items())
            print(f"| {label} | {seed} | {a['robots']} | {min(r)}-{max(r)}, {sum(r)} | {a['contacts']} | "
                  f"{a['margin_breaches']} | {a['one_way_violations']} | {a['min_wall_clearance']:g} | "
                  f"{a['min_robot_gap']:g} | {a['longest_without_new_location']:g} | {waits} | "
                  f"{'yes' if ok else '**no**'} |", flush=True)
    print()
    for label, (rounds, runs, worst, failed) in totals.items():
        print(f"{label}: {runs} runs, {rounds} rounds in all, longest without a new location {worst:g} s, "
              f"{failed} not meeting the criteria")


if __name__ == "__main__":
    main()
