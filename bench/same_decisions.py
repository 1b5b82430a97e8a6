"""Same decisions: the navigation stack of this tree against the one of a git revision.

Each case is simulated twice, each in its own process, once with this tree's `rvspec` and once
with the revision's (`git archive` into a temporary directory, put first on PYTHONPATH); both
read this tree's scenario files. `trajectories.csv` and `events.jsonl` must be byte-identical.
Prints one line per case with both wall and CPU times (set-up and loop, not the writing),
exits 1 on any difference.

    PYTHONPATH=. python bench/same_decisions.py [--rev 7e5b454] [--cases office,office8,...]

A speed-up of the stack must not change a single decision: this is its check. The cases: the
office's own run (seed 7, 600 s, the one the speed-ups were tuned on), the office with starts
drawn round the given ones (seeds 1 and 3), in metres, on its occupancy grid, and the other
scenarios and bench maps, none of them tuned on.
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

JITTER = {"simulation.start_jitter": {"position": 3, "heading": 30}}

# name: (scenario file, simulated seconds (None: the scenario's), length scale, overrides:
# dotted keys of the scenario's YAML)
CASES = {
    "office": ("scenarios/office.yaml", 600.0, 1.0, {}),
    "office_seed1": ("scenarios/office.yaml", 300.0, 1.0, {**JITTER, "simulation.seed": 1}),
    "office_seed3": ("scenarios/office.yaml", 300.0, 1.0, {**JITTER, "simulation.seed": 3}),
    "office8": ("scenarios/office8.yaml", 120.0, 1.0, {}),
    "warehouse": ("scenarios/warehouse.yaml", 120.0, 1.0, {}),
    "corridor_swap": ("scenarios/corridor_swap.yaml", None, 1.0, {}),
    "delivery": ("scenarios/delivery.yaml", None, 1.0, {}),
    "office_metres": ("scenarios/office.yaml", 120.0, 0.1, {}),
    "office_grid": ("scenarios/office_grid.yaml", 120.0, 1.0, {}),
    "ring": ("scenarios/ring.yaml", 120.0, 1.0, {}),
    "tjunction": ("scenarios/tjunction.yaml", 120.0, 1.0, {}),
    "cross": ("bench/maps/cross.yaml", 120.0, 1.0, {}),
    "rooms": ("bench/maps/rooms.yaml", 120.0, 1.0, {}),
}

# run in a fresh interpreter: argv = scenario, duration ("" = the scenario's), scale, out dir,
# overrides (JSON)
_RUN = """
import json, sys, time
from pathlib import Path
import yaml
from rvspec.nav.model.scenario import parse_scenario, scale_lengths
from rvspec.nav.sim.simulate import Simulation
path, duration, scale, out, overrides = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4], sys.argv[5]
data = yaml.safe_load(Path(path).read_text())
for key, value in json.loads(overrides).items():
    *parents, last = key.split(".")
    node = data
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value
if scale != 1.0:
    data = scale_lengths(data, scale)
scenario = parse_scenario(data, file=path, base_dir=Path(path).parent)
start, cpu = time.perf_counter(), time.process_time()
sim = Simulation(scenario)
sim.run(scenario.simulation.duration if duration == "" else float(duration))
wall, cpu = time.perf_counter() - start, time.process_time() - cpu
sim.write(out)
print(json.dumps({"wall": wall, "cpu": cpu, "simulated": sim.time}))
"""

COMPARED = ("trajectories.csv", "events.jsonl")


def simulate(code_dir: Path, case: tuple, out: Path) -> dict:
    """Run one case with the `rvspec` package found in `code_dir`; returns wall/simulated s."""
    path, duration, scale, overrides = case
    env = dict(os.environ, PYTHONPATH=str(code_dir), MPLBACKEND="Agg")
    done = subprocess.run(
        [sys.executable, "-c", _RUN, str(ROOT / path), "" if duration is None else repr(duration),
         repr(scale), str(out), json.dumps(overrides)],
        env=env, cwd=str(code_dir), capture_output=True, text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"{code_dir}: {path} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def first_difference(a: Path, b: Path) -> str | None:
    """None if the files are byte-identical, else where they first differ."""
    x, y = a.read_bytes(), b.read_bytes()
    if x == y:
        return None
    for n, (p, q) in enumerate(zip(x.splitlines(), y.splitlines(), strict=False), 1):
        if p != q:
            return f"line {n}: {q.decode()!r} (base {p.decode()!r})"
    return f"lengths {len(y)} vs base {len(x)} bytes"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rev", default="7e5b454", help="the git revision to compare with (default: the code before the last speed-up)")
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of {', '.join(CASES)}")
    args = ap.parse_args()
    names = [n for n in args.cases.split(",") if n]
    unknown = [n for n in names if n not in CASES]
    if unknown:
        print(f"--cases: unknown case(s) {', '.join(unknown)}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        base.mkdir()
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.rev, "rvspec", "specs", "grammar"],
                                 capture_output=True)
        if archive.returncode != 0:
            print(f"--rev {args.rev}: {archive.stderr.decode().strip()}", file=sys.stderr)
            return 2
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive.stdout, check=True)
        differing = 0
        for name in names:
            runs = {}
            for side, code in (("base", base), ("this", ROOT)):
                runs[side] = simulate(code, CASES[name], Path(tmp) / side / name)
            diffs = [(f, first_difference(Path(tmp) / "base" / name / f, Path(tmp) / "this" / name / f))
                     for f in COMPARED]
            diffs = [(f, d) for f, d in diffs if d is not None]
            differing += bool(diffs)
            sim_s = runs["this"]["simulated"]
            verdict = "identical" if not diffs else "DIFFERENT: " + "; ".join(f"{f} {d}" for f, d in diffs)
            times = "; ".join(
                f"{what} base {runs['base'][what]:.2f} s ({sim_s / runs['base'][what]:.1f}x real time), this "
                f"{runs['this'][what]:.2f} s ({sim_s / runs['this'][what]:.1f}x), "
                f"speed-up {runs['base'][what] / runs['this'][what]:.2f}x"
                for what in ("wall", "cpu"))
            print(f"{name}: {sim_s:g} s simulated; {times}; {verdict}", flush=True)
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
