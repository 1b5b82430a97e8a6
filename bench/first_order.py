"""First-order monitoring throughput: the FILE property on DejaVu-shaped logs.

    forall f. close(f) -> exists m. previously (not close(f) since open(f, m))

Logs like DejaVu's published FILE benchmark: open/close events of many files
with many modes, one event per step, a few closes of files that are not open.
rvspec's generated monitor and reelay's data monitor run on the same events
(each tool in its own process; "RSS growth" is what the monitoring adds to a
process that already holds its input events), and must agree on the number
of violating steps.

    python bench/first_order.py              # 110k and 1.1M events
    python bench/first_order.py --events 110000

This is a measurement, not a test.
"""

from __future__ import annotations

import argparse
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


def file_log(n_events: int, seed: int = 0):
    """(kind, file, mode) events: ~n/10 files, 20 modes, ~100 open at a time,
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


def rvspec_steps(events):
    """The events as steps, and a fresh monitor (compiled here, outside the
    measurements)."""
    sys.path.insert(0, str(ROOT))
    from rvspec.compile import load_spec_text

    mon = load_spec_text(FILE, "file.rv").Monitor()
    return [{"open": {(f, m)}} if k == "open" else {"close": {f}} for k, f, m in events], mon


def run_rvspec(steps, mon):
    t0 = time.perf_counter()
    bad = 0
    for s in steps:
        if not mon.step(s)["FILE"]:
            bad += 1
    dt = time.perf_counter() - t0
    quant = mon._s0
    inner = sum(bits[0].seen() for bits, _ in quant.states.values())
    return dt, bad, {"files with a state": quant.seen(), "(file, mode) states": inner}


def reelay_steps(events):
    import reelay

    mon = reelay.discrete_timed_monitor(pattern=REELAY, condense=False)
    return [{"event": k, "file": f, "mode": m, "time": i} if m is not None else
            {"event": k, "file": f, "time": i} for i, (k, f, m) in enumerate(events)], mon


def run_reelay(steps, mon):
    t0 = time.perf_counter()
    bad = 0
    for s in steps:
        if not mon.update(s)["value"]:
            bad += 1
    return time.perf_counter() - t0, bad, {}


def child(tool: str, n: int) -> None:
    prepare, run = {"rvspec": (rvspec_steps, run_rvspec),
                    "reelay": (reelay_steps, run_reelay)}[tool]
    steps, monitor = prepare(list(file_log(n)))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # inputs are in memory
    dt, bad, extra = run(steps, monitor)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"tool": tool, "events": n, "seconds": dt, "violations": bad,
                      "peak_rss_mb": peak / 1024, "rss_growth_mb": (peak - before) / 1024,
                      **extra}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--events", type=int, action="append")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]))
        return
    sizes = args.events or [110_000, 1_100_000]
    print(f"{'events':>9} {'tool':>7} {'events/s':>10} {'violations':>10} "
          f"{'peak RSS MB':>11} {'RSS growth MB':>13}")
    for n in sizes:
        results = {}
        for tool in ("rvspec", "reelay"):
            out = subprocess.run([sys.executable, __file__, "--child", tool, str(n)],
                                 capture_output=True, text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            results[tool] = r
            print(f"{n:>9} {tool:>7} {n / r['seconds']:>10.0f} {r['violations']:>10} "
                  f"{r['peak_rss_mb']:>11.1f} {r['rss_growth_mb']:>13.1f}")
        rv, re_ = results["rvspec"], results["reelay"]
        agree = "agree" if rv["violations"] == re_["violations"] else "DISAGREE"
        print(f"{'':>9} rvspec/reelay speed: {re_['seconds'] / rv['seconds']:.2f}x; verdicts "
              f"{agree}; rvspec state: {rv['files with a state']} files, "
              f"{rv['(file, mode) states']} (file, mode) pairs")


if __name__ == "__main__":
    main()
