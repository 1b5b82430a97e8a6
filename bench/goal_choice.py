"""Goal choice compared: each seed simulated with `planner.goal_choice: plan` and with
`nearest` (same build, one fresh process per run), audited by `rvspec.nav.sim.audit`.

    python -m bench.goal_choice SCENARIO --seeds 1-10 [--duration S] [--jobs N] [--out DIR] [--alone]
                                [--start-jitter D,H]

Prints one line per run as it finishes, then per seed the rounds of each robot with both
choices, the totals and the ratios (plan / nearest; "inf" when nearest got 0), the longest stall
of each choice (robot, start, length: the longest time a robot with an unfinished mission went
without entering a location), and a verdict against issue 10's criteria: total rounds with plan
at least 1.25x nearest, the focus robot (`--focus`, default the first robot) at least 1.5x, no
robot fewer. The last line sums over the seeds. Run outputs go to `--out` (default a temporary
directory): `seed7-plan/events.jsonl` and so on, for diagnosis.

`--start-jitter D,H` sets `simulation.start_jitter` (each start drawn by the seed within D of
the given one, the heading within H degrees): without it the seed only breaks ties, and in the
office every seed gives the same run.

`--alone` also runs every robot of the first seed alone (the others taken out of the
scenario), with both choices: what each goal choice gives with nobody in the way. It is the
ceiling of what goal choice can win: the rounds the robots make alone, and the rates (rounds
per second after the first round, from the `round` events, so free of where 600 s happens to
cut a round), summed over the robots.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

CHOICES = ("plan", "nearest")
TOTAL_RATIO = 1.25
FOCUS_RATIO = 1.5


def source_digest() -> str:
    """A digest of the rvspec package's source as this process imported it: every run must
    see the same build (editing the code during a sweep would mix two builds)."""
    import hashlib

    import rvspec

    h = hashlib.sha256()
    root = Path(rvspec.__file__).parent
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:12]


def run_one(path: str, seed: int, choice: str, duration: float | None, out: str,
            alone: str | None = None, jitter: tuple[float, float] | None = None) -> dict:
    """One simulation (in its own process); its audit, with the wall time, the build and the
    times of the robots' rounds. `alone`: only that robot is simulated."""
    build = source_digest()
    from rvspec.nav.model.scenario import load_scenario
    from rvspec.nav.sim.audit import audit
    from rvspec.nav.sim.simulate import Simulation

    sc = load_scenario(path)
    sc = replace(sc, simulation=replace(sc.simulation, seed=seed,
                                        start_jitter=jitter or sc.simulation.start_jitter),
                 planner=replace(sc.planner, goal_choice=choice))
    if alone is not None:
        sc = replace(sc, robots=tuple(r for r in sc.robots if r.name == alone))
    start = time.perf_counter()
    sim = Simulation(sc)
    sim.run(sc.simulation.duration if duration is None else duration)
    wall = time.perf_counter() - start
    sim.write(out)
    result = audit(sc, out)
    result.update(seed=seed, choice=choice, wall=wall, order=[r.name for r in sc.robots],
                  out=out, build=build, steps=sim.steps,
                  searches=[t for r in sim.robots for t in getattr(r.mission.chooser, "timings", ())],
                  goal_changes=sum(e["event"] == "goal" for e in sim.events),
                  round_times={r.name: [e["time"] for e in sim.events
                                        if e["event"] == "round" and e["robot"] == r.name]
                               for r in sc.robots})
    return result


def search_text(result: dict) -> str:
    """How often the planner searched over the run, against the goal changes and steps."""
    times = sorted(result["searches"])
    if not times:
        return ""
    return (f"; {len(times)} searches for {result['goal_changes']} goal changes in "
            f"{result['steps']} steps x {len(result['order'])} robots, median "
            f"{times[len(times) // 2] * 1e3:.2f} ms, max {times[-1] * 1e3:.1f} ms")


def parse_seeds(text: str) -> list[int]:
    """'1-10', '3,5', '1-3,7' -> sorted seeds."""
    seeds: set[int] = set()
    for part in text.split(","):
        a, dash, b = part.strip().partition("-")
        try:
            lo, hi = int(a), int(b if dash else a)
        except ValueError:
            raise SystemExit(f"--seeds: expected e.g. 1-10 or 3,5, got {text!r}") from None
        if lo < 0 or hi < lo:
            raise SystemExit(f"--seeds: bad range {part!r}")
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def ratio(a: int, b: int) -> float:
    return a / b if b else (1.0 if a == 0 else float("inf"))


def stall_text(result: dict) -> str:
    stalls = result["stalls"]
    if not stalls:
        return "none (all done)"
    name, (start, length) = max(stalls.items(), key=lambda kv: kv[1][1])
    return f"{name} {length:.0f} s from {start:.0f} s"


def verdict(plan: dict, nearest: dict, focus: str) -> tuple[bool, list[str]]:
    """Whether plan meets issue 10's criteria against nearest, and what fails."""
    p, n = plan["rounds"], nearest["rounds"]
    fails = []
    if ratio(sum(p.values()), sum(n.values())) < TOTAL_RATIO:
        fails.append(f"total {sum(p.values())}/{sum(n.values())} < {TOTAL_RATIO}x")
    if focus in p and ratio(p[focus], n[focus]) < FOCUS_RATIO:
        fails.append(f"{focus} {p[focus]}/{n[focus]} < {FOCUS_RATIO}x")
    fewer = [r for r in p if p[r] < n[r]]
    if fewer:
        fails.append("fewer: " + ", ".join(f"{r} {p[r]}<{n[r]}" for r in fewer))
    return not fails, fails


def report(results: dict, seeds: list[int], focus: str) -> None:
    order = results[(seeds[0], "plan")]["order"]
    width = max(len(r) for r in order)
    print()
    print("seed | " + " | ".join(f"{r:>{width}} p/n" for r in order)
          + " | total p/n (ratio) | longest stall plan | longest stall nearest | verdict")
    met = 0
    tp = tn = 0
    per_robot = {r: [0, 0] for r in order}
    for seed in seeds:
        plan, nearest = results[(seed, "plan")], results[(seed, "nearest")]
        p, n = plan["rounds"], nearest["rounds"]
        for r in order:
            per_robot[r][0] += p[r]
            per_robot[r][1] += n[r]
        sp, sn = sum(p.values()), sum(n.values())
        tp, tn = tp + sp, tn + sn
        ok, fails = verdict(plan, nearest, focus)
        met += ok
        print(f"{seed:>4} | " + " | ".join(f"{p[r]:>{width}}/{n[r]:<3}" for r in order)
              + f" | {sp}/{sn} ({ratio(sp, sn):.2f}) | {stall_text(plan)} | {stall_text(nearest)} | "
              + ("met" if ok else "not met: " + "; ".join(fails)))
    print("sum  | " + " | ".join(f"{a:>{width}}/{b:<3}" for a, b in per_robot.values())
          + f" | {tp}/{tn} ({ratio(tp, tn):.2f})")
    print("ratio per robot (plan/nearest, summed over seeds): "
          + ", ".join(f"{r} {ratio(a, b):.2f}" for r, (a, b) in per_robot.items()))
    print(f"VERDICT: issue 10's criteria (total >= {TOTAL_RATIO}x, {focus} >= {FOCUS_RATIO}x, "
          f"no robot fewer) met on {met} of {len(seeds)} seeds; rounds summed plan {tp}, "
          f"nearest {tn} ({ratio(tp, tn):.2f}x)")


def rate(times: list[float]) -> float:
    """Rounds per second after the first round (0 with fewer than two rounds)."""
    if len(times) < 2:
        return 0.0
    return (len(times) - 1) / (times[-1] - times[0])


def alone_report(alone: dict, results: dict, seed: int, order: list[str]) -> None:
    """Each robot alone against the full scenario: the ceiling of what goal choice can win."""
    print()
    print(f"alone (seed {seed}): robot | rounds plan/nearest | s per round plan/nearest "
          "| in company plan/nearest")
    for name in order:
        p, n = alone[(name, "plan")]["round_times"][name], alone[(name, "nearest")]["round_times"][name]
        rp, rn = rate(p), rate(n)
        cp, cn = results[(seed, "plan")]["rounds"][name], results[(seed, "nearest")]["rounds"][name]
        print(f"{name:>6} | {len(p)}/{len(n)} | "
              f"{1 / rp if rp else float('nan'):.1f}/{1 / rn if rn else float('nan'):.1f} | {cp}/{cn}")
    ap = sum(len(alone[(r, "plan")]["round_times"][r]) for r in order)
    an = sum(len(alone[(r, "nearest")]["round_times"][r]) for r in order)
    cn = sum(results[(seed, "nearest")]["rounds"].values())
    rates = [sum(rate(alone[(r, c)]["round_times"][r]) for r in order) for c in CHOICES]
    print(f"CEILING: alone, plan makes {ap} rounds and nearest {an} ({ratio(ap, an):.2f}x; rates "
          f"{ratio(*rates) if rates[1] else float('inf'):.2f}x); in company nearest makes {cn}, "
          f"so {TOTAL_RATIO}x needs {TOTAL_RATIO * cn:g} with plan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenario")
    ap.add_argument("--seeds", default="1-10", help="e.g. 1-10 or 3,5 (default 1-10)")
    ap.add_argument("--duration", type=float, default=None, help="simulated s (default: the scenario's)")
    ap.add_argument("--jobs", type=int, default=1, help="simulations at once (default 1)")
    ap.add_argument("--focus", default=None, help="the robot held to 1.5x (default: the first)")
    ap.add_argument("--out", default=None, help="directory for the runs' outputs")
    ap.add_argument("--start-jitter", default=None, metavar="D,H",
                    help="draw each start within D (map units) and H degrees of the given one")
    ap.add_argument("--alone", action="store_true",
                    help="also run each robot of the first seed alone, with both choices")
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    jitter = None
    if args.start_jitter is not None:
        try:
            jitter = tuple(float(v) for v in args.start_jitter.split(","))
        except ValueError:
            jitter = ()
        if len(jitter) != 2 or min(jitter) < 0 or jitter[1] > 180:
            raise SystemExit(f"--start-jitter: expected D,H with D >= 0 and 0 <= H <= 180, got {args.start_jitter!r}")
    if args.jobs < 1:
        raise SystemExit("--jobs: must be at least 1")
    from rvspec.nav.model.scenario import ScenarioError, load_scenario

    try:
        sc = load_scenario(args.scenario)  # fail here, once, with the scenario's own message
    except ScenarioError as exc:
        print(exc, file=sys.stderr)
        return 2
    focus = args.focus or sc.robots[0].name
    if focus not in {r.name for r in sc.robots}:
        print(f"--focus: no robot {focus!r} in {args.scenario}", file=sys.stderr)
        return 2
    out = Path(args.out or tempfile.mkdtemp(prefix="goal_choice-"))
    build = source_digest()
    print(f"{args.scenario}: seeds {args.seeds}, duration {args.duration or sc.simulation.duration:g} s, "
          + (f"start jitter {jitter[0]:g}, {jitter[1]:g} deg, " if jitter else "") +
          f"{args.jobs} job(s), build {build}; outputs in {out}", flush=True)
    results: dict = {}
    # one fresh process per run: no state (caches, generated modules) carried between runs
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(args.jobs, mp_context=ctx, max_tasks_per_child=1) as pool:
        futures = {pool.submit(run_one, args.scenario, seed, choice, args.duration,
                               str(out / f"seed{seed}-{choice}"), None, jitter): (seed, choice)
                   for seed in seeds for choice in CHOICES}
        if args.alone:
            futures.update({pool.submit(run_one, args.scenario, seeds[0], choice, args.duration,
                                        str(out / f"alone-{r.name}-{choice}"), r.name, jitter): (r.name, choice)
                            for r in sc.robots for choice in CHOICES})
        alone: dict = {}
        for future in cf.as_completed(futures):
            seed, choice = futures[future]
            try:
                r = future.result()
            except Exception as exc:  # a crashed run is reported, not hidden
                print(f"seed {seed} {choice}: FAILED: {type(exc).__name__}: {exc}", file=sys.stderr)
                return 1
            if r["build"] != build:
                print(f"seed {seed} {choice}: ran on build {r['build']}, not {build}: the source "
                      "changed during the bench; run it again on a fixed tree", file=sys.stderr)
                return 1
            if isinstance(seed, str):  # a robot alone
                alone[(seed, choice)] = r
                print(f"{seed} alone {choice:>7}: rounds {r['rounds'][seed]}; {r['wall']:.0f} s wall", flush=True)
                continue
            results[(seed, choice)] = r
            safety = "" if r["contacts"] == r["margin_breaches"] == r["one_way_violations"] == 0 else (
                f" SAFETY: contacts {r['contacts']}, breaches {r['margin_breaches']}, "
                f"one-way {r['one_way_violations']}")
            print(f"seed {seed:>3} {choice:>7}: rounds " + " ".join(f"{k} {v}" for k, v in r["rounds"].items())
                  + f"; longest stall {stall_text(r)}; {r['wall']:.0f} s wall{search_text(r)}{safety}",
                  flush=True)
    report(results, seeds, focus)
    if args.alone:
        alone_report(alone, results, seeds[0], [r.name for r in sc.robots])
    return 0


if __name__ == "__main__":
    sys.exit(main())
