"""DejaVu's example properties (specs/dejavu/): rvspec's events per second on
long logs of the shape each property is about, with the quantifier runtime's
shortcuts on and off, in the same run.

    python -m bench.dejavu [--events 5000] [--repeat 3] [--only locks_deadlocks,...]
                           [--seed 0] [--threads 4] [--locks 4] [--variables 4]
                           [--modes default,bindings,generic,interpreted,exhaustive]

Logs (one event per step, made here, seeded):
- locks (``locks_basic``, ``locks_deadlocks``, ``locks_dataraces``): 4 threads,
  4 locks and 4 variables; a thread takes one or two locks in the locks'
  global order (so no lock-order cycle), reads and writes the variables its
  locks guard (variable v is guarded by lock v mod 4), releases in reverse
  order, and now and then sleeps holding nothing;
- ``unsafe_map_iterator``: 4 maps, collections and iterators made from them
  with fresh names, ``next`` on live iterators, ``update`` of maps whose
  iterators are then dropped (so the property holds);
- ``file`` and ``gc``: files opened (with a mode for ``file``) and closed
  (DejaVu's own file examples).
The properties hold on these logs but gc's OPEN_CLOSED, false from the first
open (previously is false at step 0); each run checks that every mode finds
the same verdicts at every step.

Modes, each a fresh monitor in this process, ``--repeat`` runs each, timed by
CPU time (``time.process_time``, which a loaded machine disturbs less than
wall time); each figure is the best run's events/s with the range over the
runs in brackets:
``default`` (as generated: closed quantifiers with nested ones as relations,
``_RelQuant``; FILE's shape memoised, ``_MemoQuant``), ``bindings`` (the
baseline: ``_RelQuant.enabled = False``, every quantifier binding by binding
with its shortcuts), ``generic`` (``_FastQuant.enabled = False`` too: the
generic ``_Quant`` for every scope), ``interpreted`` (``_RelQuant.generated =
False``: the relations' plan read node by node; not run unless named) and
``exhaustive`` (``_Quant.exhaustive = True``: every seen value and the unseen
state evaluated at every step, nothing skipped; only on the first 500
events, the rate is per event). ``x bindings`` is default over bindings,
best run over best run. Every mode must give the first mode's verdicts at
every step.
"""

from __future__ import annotations

import argparse
import random
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs" / "dejavu"
PROPERTIES = ("locks_basic", "locks_deadlocks", "locks_dataraces", "unsafe_map_iterator",
              "file", "gc")


def lock_log(n: int, seed: int = 0, threads: int = 4, locks: int = 4,
             variables: int = 4) -> list[dict]:
    rng = random.Random(seed)
    out: list[dict] = []
    while len(out) < n:
        t = f"t{rng.randrange(threads)}"
        if rng.random() < 0.1:
            out.append({"sleep": {t}})
            continue
        held = sorted(rng.sample(range(locks), rng.choice((1, 1, 2))))
        for lk in held:
            out.append({"acq": {(t, f"l{lk}")}})
        for _ in range(rng.randrange(1, 4)):
            guarded = [v for v in range(variables) if v % locks in held]
            if not guarded:
                break
            v = f"x{rng.choice(guarded)}"
            out.append({"write" if rng.random() < 0.3 else "read": {(t, v)}})
        for lk in reversed(held):
            out.append({"rel": {(t, f"l{lk}")}})
    return out[:n]


def iterator_log(n: int, seed: int = 0) -> list[dict]:
    rng = random.Random(seed)
    out: list[dict] = []
    live: dict[str, list[str]] = {f"m{k}": [] for k in range(4)}  # map -> live iterators
    count = 0
    while len(out) < n:
        m = f"m{rng.randrange(4)}"
        r = rng.random()
        if r < 0.15:
            count += 1
            c, i = f"c{count}", f"i{count}"
            out += [{"create": {(m, c)}}, {"iterator": {(c, i)}}]
            live[m].append(i)
        elif r < 0.25:
            out.append({"update": {m}})
            live[m] = []  # its iterators are not used again
        elif live[m]:
            out.append({"next": {rng.choice(live[m])}})
    return out[:n]


def file_log(n: int, seed: int = 0, files: int = 200, modes: bool = True) -> list[dict]:
    rng = random.Random(seed)
    out: list[dict] = []
    open_: set[str] = set()
    while len(out) < n:
        f = f"f{rng.randrange(files)}"
        if f in open_:
            out.append({"close": {f}})
            open_.discard(f)
        else:
            mode = rng.choice("rw")  # drawn either way: the same files for both shapes
            out.append({"open": {(f, mode) if modes else f}})
            open_.add(f)
    return out[:n]


def log_for(name: str, n: int, seed: int = 0, threads: int = 4, locks: int = 4,
            variables: int = 4) -> list[dict]:
    if name.startswith("locks"):
        return lock_log(n, seed, threads, locks, variables)
    if name == "unsafe_map_iterator":
        return iterator_log(n, seed)
    return file_log(n, seed, modes=name == "file")  # gc's open has no mode


MODES = ("default", "bindings", "generic", "interpreted", "exhaustive")


def module_for(name: str, mode: str):
    import sys

    sys.path.insert(0, str(ROOT))
    from rvspec.codegen.compile import compile_source, load_source, read_spec_text

    if mode not in MODES:
        raise SystemExit(f"unknown mode {mode!r} (modes: {', '.join(MODES)})")
    path = SPECS / f"{name}.rv"
    module = load_source(compile_source(read_spec_text(path), str(path)))
    if hasattr(module, "_RelQuant"):
        module._RelQuant.enabled = mode in ("default", "interpreted")
        module._RelQuant.generated = mode != "interpreted"
    if hasattr(module, "_FastQuant"):
        module._FastQuant.enabled = mode != "generic"
    if hasattr(module, "_Quant"):
        module._Quant.exhaustive = mode == "exhaustive"
    return module


def measure(name: str, mode: str, log: list[dict]) -> tuple[float, list]:
    mon = module_for(name, mode).Monitor()
    verdicts = []
    t0 = time.process_time()
    for s in log:
        verdicts.append(all(mon.step(s).values()))
    return time.process_time() - t0, verdicts


def _k(x: float) -> str:
    return f"{x / 1000:.1f}" if x < 100_000 else f"{x / 1000:.0f}"


def _rate(best: float, runs: list[float]) -> str:
    return f"{best:,.0f} [{_k(min(runs))}-{_k(max(runs))}k]"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--events", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", help="comma-separated property files (default: all)")
    ap.add_argument("--seed", type=int, default=0, help="the logs' seed")
    ap.add_argument("--threads", type=int, default=4, help="threads of the lock logs")
    ap.add_argument("--locks", type=int, default=4, help="locks of the lock logs")
    ap.add_argument("--variables", type=int, default=4, help="variables of the lock logs")
    ap.add_argument("--modes", default="default,bindings,generic,exhaustive",
                    help=f"comma-separated, first is the reference (of {', '.join(MODES)})")
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else PROPERTIES
    modes = args.modes.split(",")
    print(f"{args.events} events a log; events/s of the best of {args.repeat} runs by CPU "
          "time [range over the runs] (exhaustive: on the first 500 events)")
    ratio = "default" in modes and "bindings" in modes
    print(f"{'property':22}" + "".join(f"{m:>22}" for m in modes)
          + (f"{'x bindings':>12}" if ratio else ""))
    for name in names:
        log = log_for(name, args.events, args.seed, args.threads, args.locks, args.variables)
        rates, best, want = {}, {}, None
        for mode in modes:
            part = log[:500] if mode == "exhaustive" else log
            runs = []
            for _ in range(args.repeat):
                secs, verdicts = measure(name, mode, part)
                runs.append(len(part) / max(secs, 1e-9))
                if want is None:
                    want = verdicts
                if verdicts != want[:len(verdicts)]:
                    raise SystemExit(f"{name}: {mode} gives other verdicts than {modes[0]}")
            rates[mode], best[mode] = runs, max(runs)
        line = f"{name:22}" + "".join(f"{_rate(best[m], rates[m]):>22}" for m in modes)
        if ratio:
            line += f"{best['default'] / best['bindings']:>11.1f}x"
        print(line, flush=True)
        if not all(want):
            print(f"  (the property fails on this log, from step {want.index(False)})")


if __name__ == "__main__":
    main()
