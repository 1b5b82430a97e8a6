"""Throughput of rvspec's generated monitors against reelay and rtamt.

    python -m bench.throughput [--steps 200000] [--rows 4000] [--seed 1]

On one random trace of ``--steps`` steps, events (steps) per second of:
- rvspec scalar: ``Monitor.step`` once per event;
- rvspec run: ``Monitor.run`` over the whole stream (the same checks, in the
  generated module's own loop; what ``rvspec check`` uses);
- rvspec batch: the trace cut into N x T arrays (``--rows`` rows), checked by
  ``Monitor.batch_verdicts`` from the initial state (each row one future);
- reelay: the Python binding of its discrete-timed monitor, ``update`` per event;
- rtamt: its online discrete-time STL monitor, ``update`` per event;
for three properties: CA ``never dangerously_close(obstacles)``, OWE from
specs/safety.rv, and ``once[0:10] p``. The peers have no parametric
predicates, so ``dangerously_close(obstacles)`` and ``inside(eastway)`` are
given to them as the Boolean signals ``dc_obstacles`` and ``inside_eastway``
(the propositional encoding; the rvspec monitor reads the predicate sets).
rtamt's ``prev`` is true at the first step, rvspec's false (see
tests/check/test_peers.py); it changes one verdict at most and no timing.

Prints a table with the ratios to reelay measured in the same run, and
checks that the monitors agree on the number of violating steps.
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np

from bench.peers import to_reelay, to_rtamt
from rvspec.codegen.compile import analyse, load_spec_text

SAFETY_DEFS = """
def going_east = 75 < orientation < 105
def entered(X) = inside(X) and not previously inside(X)
"""

PROPERTIES = {
    "CA": ("property CA = never dangerously_close(obstacles)",
           "property CA = never dc_obstacles"),
    "OWE": (SAFETY_DEFS + "property OWE = inside(eastway) implies "
            "(going_east since entered(eastway))",
            "def going_east = 75 < orientation < 105\n"
            "def entered = inside_eastway and not previously inside_eastway\n"
            "property OWE = inside_eastway implies (going_east since entered)"),
    "once10": ("property once10 = once[0:10] p", "property once10 = once[0:10] p"),
}


def make_trace(n: int, seed: int) -> dict[str, np.ndarray]:
    """Columns of a random trace: a robot heading roughly east that enters and
    leaves the eastway, now and then too close to an obstacle."""
    rng = np.random.default_rng(seed)
    orientation = (90 + np.cumsum(rng.normal(0, 2.0, n))) % 360
    # orientation drifts; pull it back towards east so both verdicts happen
    orientation = 90 + (orientation - 90) * 0.3
    inside = (np.cumsum(rng.random(n) < 0.01) % 2) == 1
    close = rng.random(n) < 0.002
    p = rng.random(n) < 0.08
    return {"orientation": orientation, "inside_eastway": inside, "dc_obstacles": close,
            "p": p}


def rvspec_states(cols):
    east, obst = frozenset({"eastway"}), frozenset({"obstacles"})
    empty = frozenset()
    return [{"orientation": float(o), "inside": east if i else empty,
             "dangerously_close": obst if c else empty, "p": bool(p)}
            for o, i, c, p in zip(cols["orientation"], cols["inside_eastway"],
                                  cols["dc_obstacles"], cols["p"], strict=True)]


def peer_states(cols):
    return [{"orientation": float(o), "inside_eastway": bool(i), "dc_obstacles": bool(c),
             "p": bool(p), "time": t}
            for t, (o, i, c, p) in enumerate(zip(cols["orientation"], cols["inside_eastway"],
                                                 cols["dc_obstacles"], cols["p"], strict=True))]


def timed(fn):
    gc.collect()
    gc.disable()
    try:
        t0 = time.perf_counter()
        out = fn()
        return time.perf_counter() - t0, out
    finally:
        gc.enable()


def bench_scalar(module, name, states):
    def run():
        step = module.Monitor().step
        bad = 0
        for s in states:
            if not step(s)[name]:
                bad += 1
        return bad
    return timed(run)


def bench_run(module, name, states):
    """``Monitor.run``: the whole stream in the generated loop (first failures)."""
    return timed(lambda: module.Monitor().run(states)[name])


def bench_batch(module, name, cols, rows):
    n = len(cols["p"])
    t = n // rows
    m = rows * t

    def grid(x):
        return x[:m].reshape(rows, t)

    E = grid(cols["inside_eastway"])
    inputs = {"orientation": grid(cols["orientation"]), "p": grid(cols["p"]),
              "inside": {"eastway": E}, "dangerously_close": {"obstacles": grid(cols["dc_obstacles"])}}

    def run():
        return int((~module.Monitor().batch_verdicts(inputs)[name]).sum())
    secs, bad = timed(run)
    return secs, bad, m


def bench_reelay(pattern, states):
    import reelay

    def run():
        mon = reelay.discrete_timed_monitor(pattern=pattern, condense=False)
        update = mon.update
        bad = 0
        for s in states:
            if not update(s)["value"]:
                bad += 1
        return bad
    return timed(run)


def bench_rtamt(text, names, states):
    import rtamt

    spec = rtamt.StlDiscreteTimeOnlineSpecification()
    for v in names:
        spec.declare_var(v, "float")
    spec.declare_var("out", "float")
    spec.spec = f"out = {text}"
    spec.parse()
    rows = [(s["time"], [(v, float(s[v])) for v in names]) for s in states]

    def run():
        update = spec.update
        bad = 0
        for t, vals in rows:
            if not update(t, vals) > 0:
                bad += 1
        return bad
    return timed(run)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--rows", type=int, default=4000, help="N for the batch run")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--skip-rtamt", action="store_true")
    args = ap.parse_args(argv)

    cols = make_trace(args.steps, args.seed)
    rv_states = rvspec_states(cols)
    pe_states = peer_states(cols)
    rows = []
    for name, (rv_text, peer_text) in PROPERTIES.items():
        module = load_spec_text(rv_text, f"{name}.rv")
        peer_f = analyse(peer_text).properties[0].formula
        pattern = to_reelay(peer_f)
        s_sec, s_bad = bench_scalar(module, name, rv_states)
        u_sec, _ = bench_run(module, name, rv_states)
        b_sec, b_bad, b_n = bench_batch(module, name, cols, args.rows)
        r_sec, r_bad = bench_reelay(pattern, pe_states)
        if s_bad != r_bad:
            raise SystemExit(f"{name}: rvspec finds {s_bad} violating steps, reelay {r_bad}")
        entry = {"property": name, "rvspec step": args.steps / s_sec,
                 "rvspec run": args.steps / u_sec,
                 "rvspec batch": b_n / b_sec, "reelay": args.steps / r_sec}
        if not args.skip_rtamt:
            names = sorted({k for k in pe_states[0] if k != "time" and k in peer_text})
            t_sec, t_bad = bench_rtamt(to_rtamt(peer_f, allow_prev=True), names, pe_states)
            entry["rtamt"] = args.steps / t_sec
            if abs(t_bad - s_bad) > 1:
                raise SystemExit(f"{name}: rvspec {s_bad} violating steps, rtamt {t_bad}")
        entry["violations"] = s_bad
        rows.append(entry)

    tools = ["rvspec step", "rvspec run", "rvspec batch", "reelay"]
    tools += [] if args.skip_rtamt else ["rtamt"]
    print(f"{args.steps} steps, batch {args.rows} x {args.steps // args.rows}, seed {args.seed}")
    print("events per second (x = ratio to reelay in this run)\n")
    head = f"{'property':10}" + "".join(f"{t:>22}" for t in tools) + f"{'violations':>12}"
    print(head)
    print("-" * len(head))
    for e in rows:
        cells = "".join(f"{e[t]:>12,.0f} ({e[t] / e['reelay']:6.1f}x)" for t in tools)
        print(f"{e['property']:10}{cells}{e['violations']:>12}")
    print("\ntargets: rvspec scalar >= 10x reelay, rvspec batch >= 100x reelay")
    for e in rows:
        s, u, b = (e[k] / e["reelay"] for k in ("rvspec step", "rvspec run", "rvspec batch"))
        print(f"  {e['property']:8} step {s:6.1f}x {'ok' if s >= 10 else 'MISSED'}   "
              f"run {u:6.1f}x {'ok' if u >= 10 else 'MISSED'}   "
              f"batch {b:7.1f}x {'ok' if b >= 100 else 'MISSED'}")


if __name__ == "__main__":
    main()
