"""First-order monitoring throughput: the FILE property, rvspec against reelay.

    forall f. close(f) -> exists m. previously (not close(f) since open(f, m))

Three workloads, one event per step:

- "generator 2", the shape of DejaVu's FMSD'18 benchmark: files 1..40000
  opened (mode read), closed in reverse down to 30000, reopened 30000..40000
  (mode write), closed in reverse again, one extra close: tens of thousands
  of files open at once; the one violation is the last event.
- "churn": files opened and closed at random, about 1% of a pool of 15000
  open at a time, 20 modes, 150k events, now and then (1 in 1000) a close of
  a file never opened.
- "fresh modes": churn's opens and closes, each open in a mode never used
  before.

For each workload, each tool runs in its own process: rvspec's generated
``Monitor.run`` (the stream loop), rvspec's ``Monitor.step`` (one call per
event), the same without the memoised bindings (``step-no-memo``) and
reelay's discrete-timed data monitor (``update`` per event). They must find
the same violating steps. "RSS growth" is what monitoring adds to a
process that already holds its events.

    python bench/first_order.py            # every workload
    python bench/first_order.py --repeat 3 # several runs in one go
    python bench/first_order.py --batch    # batch against copying and stepping
    python bench/first_order.py --cpu 3    # all tools in this process, best CPU time of 3
    python bench/first_order.py --workload "fresh modes" --fresh-share 0.1  # some fresh

``--cpu K`` is for a loaded machine: the tools take turns K times in one
process and each keeps its smallest CPU time (``time.process_time``), which
other processes' load disturbs less than wall time; no RSS figures.

Where rvspec's time goes (FILE as generated, lines executed per event, counted
with a tracer): with the memoised bindings (``_MemoQuant``) an ``open`` of a
new file and a ``close`` on generator 2 are 70-72 lines (the generated step
alone, ``step-no-memo``: 85 and 157), ``Monitor.step``'s own part about 1 us
of 4-7 us; the rest is the quantifier's step, a table lookup per binding
stepped. On generator 2 the garbage collector's full collections over the
40 000 open files' bindings had cost a fifth of the time (see ``_FastQuant``);
the events this script makes are collected before the clock starts
(``child``), so that their own promotion does not set off a collection charged
to the tool being timed. "fresh modes" is the memo's worst case: no state
repeats, so it falls back to the generated step after its first window.

This is a measurement, not a test.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import random
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FILE = "property FILE = forall f. close(f) -> exists m. previously (not close(f) since open(f, m))"
REELAY = ("forall[f]. ({event: close, file: *f} -> (exists[m]. pre(!{event: close, file: *f} "
          "since {event: open, file: *f, mode: *m})))")
TOOLS = ("rvspec-run", "rvspec-step", "step-no-memo", "reelay")


def generator_2(n: int = 40000, low: int = 30000):
    """(kind, file, mode) events of DejaVu's "generator 2" shape."""
    for i in range(1, n + 1):
        yield ("open", str(i), "read")
    for i in range(n, low - 1, -1):
        yield ("close", str(i), None)
    for i in range(low, n + 1):
        yield ("open", str(i), "write")
    for i in range(n, low - 1, -1):
        yield ("close", str(i), None)
    yield ("close", str(n), None)


def churn(n_events: int = 150_000, n_files: int = 15_000, seed: int = 0, fresh: float = 0.0):
    """Random opens and closes, about 1% of the files open at a time; a share
    ``fresh`` of the opens (drawn apart: the same opens and closes) in a mode
    never used before."""
    rng = random.Random(seed)
    live: list[str] = []
    where: dict[str, int] = {}
    target = n_files // 100
    fresh_count = itertools.count()
    fresh_rng = random.Random(seed + 1)
    for _ in range(n_events):
        if rng.random() < 0.001:
            yield ("close", f"ghost{rng.randrange(n_files)}", None)
        elif live and (len(live) >= target or rng.random() < 0.5):
            k = rng.randrange(len(live))
            f = live[k]
            live[k] = live[-1]
            where[live[k]] = k
            live.pop()
            del where[f]
            yield ("close", f, None)
        else:
            f = f"file{rng.randrange(n_files)}"
            if f in where:
                continue
            where[f] = len(live)
            live.append(f)
            mode = rng.randrange(20)  # drawn either way: the same opens and closes
            if fresh and fresh_rng.random() < fresh:
                yield ("open", f, f"fresh{next(fresh_count)}")
            else:
                yield ("open", f, f"mode{mode}")


FRESH_SHARE = 1.0  # --fresh-share


def fresh_modes():
    """churn, each open (or a share ``FRESH_SHARE`` of them) in a mode of its
    own: every binding's state is new, the worst case for rvspec's memoised
    bindings (which then fall back)."""
    return churn(fresh=FRESH_SHARE)


def file_log(n_events: int, seed: int = 0):
    """(kind, file, mode) events of the earlier benchmark (used by bench/check_jobs.py and
    the slicing tests): ~n/10 files, 20 modes, ~100 open at a time,
    about one close in a thousand of a file that is not open."""
    rng = random.Random(seed)
    n_files = max(10, n_events // 10)
    open_files: dict[str, str] = {}
    order: list[str] = []
    for _ in range(n_events):
        if open_files and (len(open_files) > 100 or rng.random() < 0.5):
            f = order.pop(rng.randrange(len(order)))
            del open_files[f]
            yield ("close", f, None)
        elif rng.random() < 0.001:
            yield ("close", f"ghost{rng.randrange(n_files)}", None)
        else:
            f = f"file{rng.randrange(n_files)}"
            if f in open_files:
                yield ("close", f, None)
                del open_files[f]
                order.remove(f)
                continue
            m = f"mode{rng.randrange(20)}"
            open_files[f] = m
            order.append(f)
            yield ("open", f, m)


WORKLOADS = {"generator 2": generator_2, "churn": churn, "fresh modes": fresh_modes}


def rvspec_prepare(events, memo: bool = True):
    sys.path.insert(0, str(ROOT))
    from rvspec.codegen.compile import load_spec_text

    module = load_spec_text(FILE, "file.rv")  # compiled outside the measurement
    module._MemoQuant.enabled = memo  # off: each binding's step worked out every time
    steps = [{"open": {(f, m)}} if k == "open" else {"close": {f}} for k, f, m in events]
    return steps, module.Monitor()


def rvspec_run(steps, mon):
    """``run`` reports each property's first violation only."""
    t0 = time.perf_counter()
    first = mon.run(steps)["FILE"]
    return time.perf_counter() - t0, [first] if first >= 0 else [], mon


def rvspec_step(steps, mon):
    bad = []
    t0 = time.perf_counter()
    for i, s in enumerate(steps):
        if not mon.step(s)["FILE"]:
            bad.append(i)
    return time.perf_counter() - t0, bad, mon


def reelay_prepare(events):
    import reelay

    mon = reelay.discrete_timed_monitor(pattern=REELAY, condense=False)
    return [{"event": k, "file": f, "mode": m, "time": i} if m is not None else
            {"event": k, "file": f, "time": i} for i, (k, f, m) in enumerate(events)], mon


def reelay_update(steps, mon):
    bad = []
    t0 = time.perf_counter()
    for i, s in enumerate(steps):
        if not mon.update(s)["value"]:
            bad.append(i)
    return time.perf_counter() - t0, bad, None


def rvspec_prepare_no_memo(events):
    return rvspec_prepare(events, memo=False)


TOOL_STEPS = {"rvspec-run": (rvspec_prepare, rvspec_run),
              "rvspec-step": (rvspec_prepare, rvspec_step),
              "step-no-memo": (rvspec_prepare_no_memo, rvspec_step),
              "reelay": (reelay_prepare, reelay_update)}


def child(tool: str, workload: str) -> None:
    prepare, measure = TOOL_STEPS[tool]
    steps, monitor = prepare(list(WORKLOADS[workload]()))
    # The events made just now (three tracked objects per step) would otherwise be
    # promoted during the measurement and trigger full collections of themselves,
    # charged to whichever tool allocates (reelay allocates nothing the collector
    # tracks); a process that reads a trace as a stream holds none of them.
    gc.collect()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # inputs are in memory
    dt, bad, mon = measure(steps, monitor)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    extra = {}
    if mon is not None:
        quant = mon._s0
        extra = {"files with a state": quant.seen(), "quantifier": type(quant).__name__}
    print(json.dumps({"tool": tool, "events": len(steps), "seconds": dt, "violations": bad,
                      "rss_growth_mb": (peak - before) / 1024, **extra}))


def batch_cost(live_counts=(100, 10_000), n: int = 45, t: int = 20) -> None:
    """``batch`` for FILE (a copy stepped per candidate) against copying and
    stepping by hand, with this many files open."""
    import numpy as np

    sys.path.insert(0, str(ROOT))
    from rvspec.codegen.compile import load_spec_text

    module = load_spec_text(FILE, "file.rv")
    rng = np.random.default_rng(0)
    inputs = {"close": {str(v): rng.random((n, t)) < 0.05 for v in range(20)},
              "open": {(str(v), "w"): rng.random((n, t)) < 0.05 for v in range(20)}}
    futures = [[{name: {v for v, a in table.items() if a[i, k]} for name, table in inputs.items()}
                for k in range(t)] for i in range(n)]
    for live in live_counts:
        mon = module.Monitor()
        mon.run([{"open": {(str(i), "r")}} for i in range(live)])
        t0 = time.perf_counter()
        mon.batch(inputs)
        t1 = time.perf_counter()
        for future in futures:
            m = mon.copy()
            for state in future:
                m.step(state)
        t2 = time.perf_counter()
        mon.copy()
        t3 = time.perf_counter()
        print(f"{live:>6} files open: batch of {n}x{t} {t1 - t0:.3f} s, by hand {t2 - t1:.3f} s, "
              f"one copy {(t3 - t2) * 1e3:.1f} ms")


def best_cpu(repeat: int, workloads) -> None:
    """Each tool in turn, ``repeat`` times, in this process: the smallest CPU
    time of each, and the ratios to reelay's."""
    tools = TOOL_STEPS
    for workload in workloads:
        events = list(WORKLOADS[workload]())
        best: dict[str, float] = {}
        found: dict[str, list] = {}
        for _ in range(repeat):
            for tool, (prepare, measure) in tools.items():
                steps, monitor = prepare(events)
                gc.collect()  # see child()
                t0 = time.process_time()
                _, bad, _ = measure(steps, monitor)
                best[tool] = min(best.get(tool, float("inf")), time.process_time() - t0)
                found[tool] = bad
        same = (found["rvspec-step"] == found["step-no-memo"] == found["reelay"]
                and found["rvspec-run"] == found["reelay"][:1])
        print(f"{workload:>12}: " + ", ".join(
            f"{tool} {len(events) / best[tool]:.0f}/s ({best['reelay'] / best[tool]:.2f}x)"
            for tool in tools) + f"; verdicts {'agree' if same else 'DISAGREE'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--workload", choices=sorted(WORKLOADS), action="append")
    ap.add_argument("--batch", action="store_true", help="the cost of batch instead")
    ap.add_argument("--cpu", type=int, metavar="K",
                    help="all tools in this process, the best CPU time of K turns")
    ap.add_argument("--fresh-share", type=float, default=1.0, metavar="P",
                    help='the share of "fresh modes" opens in a mode of their own')
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    global FRESH_SHARE
    FRESH_SHARE = args.fresh_share
    if args.cpu:
        best_cpu(args.cpu, args.workload or list(WORKLOADS))
        return
    if args.batch:
        batch_cost()
        return
    if args.child:
        child(*args.child)
        return
    print(f"{'workload':>12} {'tool':>12} {'events/s':>10} {'x reelay':>8} "
          f"{'violations':>10} {'RSS growth MB':>13}")
    for _ in range(args.repeat):
        for workload in args.workload or list(WORKLOADS):
            results = {}
            for tool in TOOLS:
                out = subprocess.run([sys.executable, __file__, "--child", tool, workload,
                                      "--fresh-share", str(args.fresh_share)],
                                     capture_output=True, text=True, check=True)
                results[tool] = json.loads(out.stdout.strip().splitlines()[-1])
            base = results["reelay"]["seconds"]
            for tool, r in results.items():
                print(f"{workload:>12} {tool:>12} {r['events'] / r['seconds']:>10.0f} "
                      f"{base / r['seconds']:>8.2f} {len(r['violations']) if tool != 'rvspec-run' else 'first':>10} "
                      f"{r['rss_growth_mb']:>13.1f}")
            want = results["reelay"]["violations"]
            same = (results["rvspec-step"]["violations"] == want
                    and results["step-no-memo"]["violations"] == want
                    and results["rvspec-run"]["violations"] == want[:1])
            print(f"{'':>12} verdicts {'agree' if same else 'DISAGREE'} (violating steps "
                  f"{results['reelay']['violations'][:3]}...); rvspec state at the end: "
                  f"{results['rvspec-step'].get('files with a state')} files, "
                  f"as {results['rvspec-step'].get('quantifier')}")


if __name__ == "__main__":
    main()
