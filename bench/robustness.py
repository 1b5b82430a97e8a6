"""What robustness costs, and what the Boolean monitors pay for it.

    python -m bench.robustness [--repeat 5] [--rows 400] [--steps 20000]

For three specs (the planner's specs/margins.rv; specs/safety.rv's CA, OWE, OWW; and a
spec of bounded windows), all measured in one run:
- batch: ``batch`` (Boolean, first failures) and ``batch_robustness`` over ``--rows``
  candidate futures of 10 steps (the office's 2 s horizon at 0.2 s) from a prefix state;
  the ratio robustness / Boolean is the one the planner pays (each robust call is also
  checked against stepping copies of the monitor, so the numbers are of a right answer);
- step: ``Monitor.step`` over ``--steps`` states, of the module compiled without
  robustness by this checkout, by main's compiler (the code before robustness, exported
  with ``git archive main`` into a temporary directory and run there), and with robustness;
- the Boolean ``batch`` of main's module likewise.
Each timing is the best of ``--repeat`` rounds, each round timing every variant once
(interleaved); the ranges in brackets are min-max over the rounds of the ratios (the
machine is shared and noisy).
"""

from __future__ import annotations

import argparse
import gc
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rvspec.codegen.compile import compile_source, load_source

ROOT = Path(__file__).resolve().parents[1]
REGIONS = ("R1", "R2", "R3", "R4", "R5", "R6", "A", "B", "C", "D", "eastway", "westway")
WINDOWS = """
property W1 = historically[0:5] (x > 0.5 or once[2:4] y < 0)
property W2 = (x > -1) since[1:6] (y > 1)
property W3 = once[0:3] (abs(x - y) > 1.5)
"""
T = 10
BATCH_CALLS = 40  # batch calls per timing (one takes about a millisecond)


def states(n: int, rng, kind: str) -> list[dict]:
    out = []
    for _ in range(n):
        if kind == "windows":
            out.append({"x": float(rng.normal()), "y": float(rng.normal())})
            continue
        inside = {r for r in REGIONS if rng.random() < 0.15}
        out.append({"orientation": float(rng.uniform(60, 120)), "clearance": float(rng.uniform(0.05, 5)),
                    "inside": inside, "outside": set(REGIONS) - inside,
                    "dangerously_close": {"obstacles"} if rng.random() < 0.002 else set()})
    return out


def batch_inputs(rows: int, rng, kind: str) -> dict:
    shape = (rows, T)
    if kind == "windows":
        return {"x": rng.normal(size=shape), "y": rng.normal(size=shape)}
    inside = {r: rng.random(shape) < 0.15 for r in REGIONS}
    return {"orientation": rng.uniform(60, 120, shape), "clearance": rng.uniform(0.05, 5, shape),
            "inside": inside, "outside": {r: ~a for r, a in inside.items()},
            "dangerously_close": {"obstacles": rng.random(shape) < 0.01}}


def best(fn, repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        gc.collect()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def main_sources(specs: dict[str, str]) -> dict[str, str]:
    """The Boolean modules main's compiler generates for the same spec texts."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", "main", "rvspec", "grammar"],
                                 check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        code = ("import json, sys; from rvspec.codegen.compile import compile_source; "
                "specs = json.load(sys.stdin); "
                "print(json.dumps({k: compile_source(v, p) for k, (v, p) in specs.items()}))")
        out = subprocess.run([sys.executable, "-c", code], cwd=tmp, check=True, capture_output=True,
                             text=True, input=json.dumps(specs), env={"PYTHONPATH": tmp})
        return json.loads(out.stdout)


def measure(name, text, path, old_source, args, rng) -> str:
    """One spec's row of the table."""
    kind = "windows" if name == "bounded windows" else "office"
    plain = load_source(compile_source(text, path))
    robust = load_source(compile_source(text, path, robustness=True))
    old = load_source(old_source)
    prefix = states(30, rng, kind)
    inputs = batch_inputs(args.rows, rng, kind)
    mons = {}
    for label, module in (("plain", plain), ("robust", robust), ("old", old)):
        m = module.Monitor()
        for s in prefix:
            m.step(dict(s))
        mons[label] = m
    # the robust batch is right: row 0 against stepping a copy
    got = mons["robust"].batch_robustness(inputs)
    c = mons["robust"].copy()
    row = [{k: (v[0, t] if not isinstance(v, dict) else {x for x, a in v.items() if a[0, t]})
            for k, v in inputs.items()} for t in range(T)]
    for t, s in enumerate(row):
        c.step({k: float(v) if isinstance(v, np.floating) else v for k, v in s.items()})
        for p in robust.PROPERTIES:
            assert got[p][0, t] == c.robustness(p), (name, p, t)
    stream = states(args.steps, rng, kind)

    def stepper(module):
        def go():
            m = module.Monitor()
            step = m.step
            for s in stream:
                step(s)
        return go
    # interleaved, so that each repeat's ratios compare runs made moments apart
    def calls(fn):
        def go():
            for _ in range(BATCH_CALLS):
                fn(inputs)
        return go
    runs = {"b": calls(mons["plain"].batch), "r": calls(mons["robust"].batch_robustness),
            "ob": calls(mons["old"].batch), "sp": stepper(plain), "so": stepper(old),
            "sr": stepper(robust)}
    times = {k: [] for k in runs}
    for _ in range(args.repeat):
        for k, fn in runs.items():
            times[k] += best(fn, 1)
    b, r, ob, sp, so, sr = (times[k] for k in ("b", "r", "ob", "sp", "so", "sr"))

    def ratio(a, b):
        rs = [x / y for x, y in zip(a, b, strict=True)]
        return f"{min(a) / min(b):4.2f} [{min(rs):.2f}-{max(rs):.2f}]"
    us = 1e6 / args.steps
    ms = 1e3 / BATCH_CALLS
    return (f"{name:24} {min(b) * ms:9.3f} {min(r) * ms:10.3f} {ratio(r, b):>11} | "
          f"{min(sp) * us:8.2f} {min(so) * us:8.2f} {ratio(sp, so):>11} {min(sr) * us:10.2f} | "
          f"{min(ob) * ms:10.3f} {ratio(b, ob):>11}")



def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rows", type=int, default=400)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    safety = (ROOT / "specs" / "safety.rv").read_text()
    texts = {
        "margins.rv": ((ROOT / "specs" / "margins.rv").read_text(), str(ROOT / "specs" / "margins.rv")),
        "safety.rv CA,OWE,OWW": (safety.split("# OW: the two")[0], str(ROOT / "specs" / "safety.rv")),
        "bounded windows": (WINDOWS, "<windows>"),
    }
    before = main_sources(texts)
    print(f"{args.rows} candidates x {T} steps; {args.steps} steps; best of {args.repeat}")
    print(f"{'spec':24} {'batch ms':>9} {'robust ms':>10} {'ratio':>11} | {'step us':>8} "
          f"{'main us':>8} {'ratio':>11} {'robust us':>10} | {'main batch':>10} {'ratio':>11}")
    for name, (text, path) in texts.items():
        print(measure(name, text, path, before[name], args, rng))

if __name__ == "__main__":
    main()
