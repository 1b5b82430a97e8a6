"""End-to-end throughput of ``rvspec check`` against a plain Python loop.

    python -m bench.check [--steps 1000000] [--repeat 3] [--big] [--bags] [--compare DIR]
    python -m bench.check --shapes [robot,unread20,...] [--steps 300000] [--repeat 3]
        [--office-mcap FILE | --no-bag]

Writes one random robot trace of ``--steps`` steps (time, orientation, speed,
``inside`` and ``dangerously_close`` as value lists) as JSON Lines and as CSV,
then, for each format and each of ``--repeat`` rounds, measures steps per
second of:
- ``rvspec check specs/safety.rv + SPEED`` as a command, start-up included
  (CA, OWE, OWW, OW from specs/safety.rv and ``SPEED = historically[0:20]
  (speed < 12.5)``), and its peak RSS (``getrusage(RUSAGE_CHILDREN)`` in a
  small runner process that starts it, so that this process's memory is not
  counted). The compiled-monitor cache (rvspec/check/cache.py) is warmed by
  one run first, in a cache directory of the bench's own; ``--cold`` empties
  it before every run;
- the same with ``--exact`` (the line-by-line reader);
- the baseline: a Python loop reading the file with ``json``/``csv`` and
  feeding reelay's discrete-timed monitors for CA, OWE, OWW and SPEED, in
  this process (no start-up counted), which must find the same first
  violations as rvspec.
It also times ``rvspec check --all`` (every interval of violating steps; same first
violations) and a check of the same trace against a spec that reads every key and holds
throughout (``HOLDING``); ``--compare DIR`` runs the check and the holding check from
another checkout of rvspec (say, the main branch: ``git archive main | tar -x -C DIR``)
in the same rounds and prints the ratios. ``--big`` also checks ten copies of the trace (10x the steps) and prints the
peak RSS next to that of the ``--steps`` run, to show it flat. ``--bags``
times ``rvspec check`` on a trace of ``--bag-steps`` steps written as a ROS 2
MCAP bag and as a ROS 2 sqlite3 (.db3) bag (rvspec/check/bags.py; CA, OWE, OWW, OW,
SPEED read from Odometry and Bool topics, three messages a step); their
baseline is a plain loop reading and deserialising the same messages with
rosbags, without any monitor. Prints the ranges over the rounds.

The bags are also checked in-process (``bags.bag_steps`` and ``run.run_check``, modules
imported and the monitor compiled before the clock starts), next to the same loop.

``--shapes`` instead times the trace shapes of bench/check_shapes.py (the robot
as above, with 20 keys no property reads, with integers among the floats, with
predicate lists of several values, with a clock read by a time-bounded
property), each as JSON Lines and CSV, ``rvspec check`` against the same Python
loop of ``json``/``csv`` plus reelay in the same round, and prints how the
fast path read each (``--stats``: blocks by reader, and why any went to the
exact reader), the start-up (the same check of a 10-step trace of the shape) and the
ratio without it. It then checks the office run as MCAP (``rvspec simulate
scenarios/office.yaml --mcap``, simulated first unless ``--office-mcap FILE``;
``--no-bag`` leaves it out) with ``--scenario`` labelling, against a loop reading and
deserialising the messages of the mapped topics (the four robots' odometry) with
rosbags, both as commands (start-up included) and in-process. rvspec's package is
byte-compiled first, as installing it does (with PYTHONDONTWRITEBYTECODE set every
command would compile its sources at start-up).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.check_shapes import SHAPES, write_shape
from bench.peers import to_reelay
from rvspec.codegen.compile import analyse

ROOT = Path(__file__).resolve().parent.parent
SPEED = "input speed: number\nproperty SPEED = historically[0:20] (speed < 12.5)"

PEER_SPEC = """
def going_east = 75 < orientation < 105
def going_west = 255 < orientation < 285
def entered_e = inside_eastway and not previously inside_eastway
def entered_w = inside_westway and not previously inside_westway
property CA = never dc_obstacles
property OWE = inside_eastway implies (going_east since entered_e)
property OWW = inside_westway implies (going_west since entered_w)
property SPEED = historically[0:20] (speed < 12.5)
"""


def make_columns(n: int, seed: int = 1) -> dict[str, np.ndarray]:
    """A robot drifting around east, in and out of the eastway, rarely close
    to an obstacle, its speed now and then above 12.5."""
    rng = np.random.default_rng(seed)
    orientation = 90 + ((np.cumsum(rng.normal(0, 2.0, n)) % 360) - 180) * 0.15
    return {"time": np.arange(n) * 0.2, "orientation": np.round(orientation, 3),
            "speed": np.round(rng.uniform(0, 12.52, n), 2),
            "eastway": (np.cumsum(rng.random(n) < 0.001) % 2) == 1,
            "westway": np.zeros(n, dtype=bool),
            "close": rng.random(n) < 2e-6}


def write_traces(cols, directory: Path, block: int = 200_000) -> dict[str, Path]:
    """The columns as JSON Lines and CSV files, written a block at a time."""
    paths = {"jsonl": directory / "trace.jsonl", "csv": directory / "trace.csv"}
    n = len(cols["time"])
    with open(paths["jsonl"], "w") as fj, open(paths["csv"], "w") as fc:
        fc.write("time,orientation,speed,inside,dangerously_close\n")
        for a in range(0, n, block):
            sl = slice(a, a + block)
            t, o, s = (cols[k][sl].tolist() for k in ("time", "orientation", "speed"))
            e, c = cols["eastway"][sl].tolist(), cols["close"][sl].tolist()
            fj.write("".join(
                f'{{"time": {ti:.1f}, "orientation": {oi}, "speed": {si}, '
                f'"inside": [{chr(34) + "eastway" + chr(34) if ei else ""}], '
                f'"dangerously_close": [{chr(34) + "obstacles" + chr(34) if ci else ""}]}}\n'
                for ti, oi, si, ei, ci in zip(t, o, s, e, c, strict=True)))
            fc.write("".join(f"{ti:.1f},{oi},{si},{'eastway' if ei else ''},"
                             f"{'obstacles' if ci else ''}\n"
                             for ti, oi, si, ei, ci in zip(t, o, s, e, c, strict=True)))
    return paths


# Runs a command and reports its wall time and peak RSS: RUSAGE_CHILDREN covers only the
# children this small process waited for (the command), not the bench's own pages.
RUNNER = """
import resource, subprocess, sys, time
t0 = time.perf_counter()
status = subprocess.run(sys.argv[2:], stdout=open(sys.argv[1], "wb")).returncode
secs = time.perf_counter() - t0
print(secs, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, status)
"""


def run_cli(args: list[str], root: Path = ROOT) -> tuple[float, int, dict]:
    """Seconds, peak RSS (KB) and the JSON report of one ``rvspec`` command, run from the
    checkout ``root`` (its rvspec package first on the path)."""
    env = dict(os.environ, PYTHONPATH=str(root))
    with tempfile.NamedTemporaryFile(suffix=".json") as out:
        proc = subprocess.run([sys.executable, "-c", RUNNER, out.name, sys.executable, "-m",
                               "rvspec.cli", *args, "--format", "json"],
                              capture_output=True, cwd=root, env=env)
        secs, rss, status = proc.stdout.split()
        report = Path(out.name).read_bytes()
    if int(status) not in (0, 1):
        raise SystemExit(f"rvspec {' '.join(args)} failed with status {status}: "
                         f"{proc.stderr.decode()[-500:]}")
    report = json.loads(report)
    firsts = {p["property"]: p.get("step", -1) for p in report["properties"]}
    return float(secs), int(rss), firsts


def reelay_monitors():
    import reelay

    spec = analyse(PEER_SPEC)
    return {p.name: reelay.discrete_timed_monitor(pattern=to_reelay(p.formula), condense=False)
            for p in spec.properties}


def baseline(path: Path, fmt: str) -> tuple[float, dict]:
    """A plain Python loop: json/csv reading plus reelay's monitors."""
    monitors = reelay_monitors()
    updates = [(name, m.update) for name, m in monitors.items()]
    first = dict.fromkeys(monitors, -1)
    t0 = time.perf_counter()
    with open(path, newline="") as f:
        if fmt == "jsonl":
            rows = (json.loads(line) for line in f)
        else:
            reader = csv.reader(f)
            header = next(reader)
            o, s, n, c = (header.index(k) for k in ("orientation", "speed", "inside",
                                                    "dangerously_close"))
            rows = ({"orientation": float(r[o]), "speed": float(r[s]),
                     "inside": r[n].split(";") if r[n] else [],
                     "dangerously_close": r[c].split(";") if r[c] else []} for r in reader)
        for i, d in enumerate(rows):
            step = {"time": i, "orientation": d["orientation"], "speed": d["speed"],
                    "inside_eastway": "eastway" in d["inside"],
                    "inside_westway": "westway" in d["inside"],
                    "dc_obstacles": "obstacles" in d["dangerously_close"]}
            for name, update in updates:
                if not update(step)["value"] and first[name] < 0:
                    first[name] = i
    return time.perf_counter() - t0, first


def bag_baseline(path: Path, topics=None) -> float:
    """A plain rosbags loop: every message of the bag (of ``topics`` if given) read and
    deserialised, nothing monitored (the floor under any checker of the bag written with
    rosbags)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    t0 = time.perf_counter()
    count = 0
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, _, raw in reader.messages(connections=connections):
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return time.perf_counter() - t0


def bag_in_process(spec: Path, path: Path, mapping: Path, scenario: Path | None = None
                   ) -> float:
    """Seconds of rvspec's check of a bag in this process (the monitor compiled and the
    modules imported before the clock starts): bags.bag_steps and run.run_check."""
    from rvspec.check.bags import bag_steps, load_map
    from rvspec.check.cache import load_spec_cached
    from rvspec.check.run import run_check

    module = load_spec_cached(str(spec))
    t0 = time.perf_counter()
    run_check(module, bag_steps(str(path), load_map(str(mapping)),
                                None if scenario is None else str(scenario)), str(path))
    return time.perf_counter() - t0


# bag_baseline as a command of its own: Python, rosbags' import and the loop
BAG_LOOP = f"""
import sys
sys.path.insert(0, {str(ROOT)!r})
from pathlib import Path
from bench.check import bag_baseline
bag_baseline(Path(sys.argv[1]), set(sys.argv[2:]))
"""


def run_timed(args: list[str]) -> float:
    """Wall seconds of a command (through RUNNER, as run_cli times rvspec)."""
    with tempfile.NamedTemporaryFile() as out:
        proc = subprocess.run([sys.executable, "-c", RUNNER, out.name, *args],
                              capture_output=True, cwd=ROOT)
    secs, _, status = proc.stdout.split()
    if int(status) != 0:
        raise SystemExit(f"{' '.join(args)} failed: {proc.stderr.decode()[-500:]}")
    return float(secs)


def span(xs, fmt="{:.0f}"):
    lo, hi = min(xs), max(xs)
    return fmt.format(lo) if lo == hi else f"{fmt.format(lo)}-{fmt.format(hi)}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--big", action="store_true", help="peak RSS at 10x the steps too")
    ap.add_argument("--bags", "--mcap", action="store_true",
                    help="also check the trace as MCAP and .db3 bags")
    ap.add_argument("--bag-steps", "--mcap-steps", type=int, default=100_000)
    ap.add_argument("--skip-exact", action="store_true", help="do not time --exact")
    ap.add_argument("--cold", action="store_true",
                    help="empty the compiled-monitor cache before every rvspec run")
    ap.add_argument("--compare", metavar="DIR", type=Path,
                    help="another checkout of rvspec: time its check of the trace and of a "
                    "trace that holds in the same rounds, and print this one's ratio to it")
    ap.add_argument("--no-bag", action="store_true",
                    help="with --shapes: leave out the office MCAP run")
    ap.add_argument("--office-mcap", type=Path, metavar="FILE",
                    help="with --shapes: the office run as MCAP (default: simulated here)")
    ap.add_argument("--shapes", nargs="?", const=",".join(SHAPES), metavar="S1,S2",
                    help=f"time these trace shapes instead (default all: {', '.join(SHAPES)})")
    args = ap.parse_args(argv)
    if args.shapes:
        return shapes_main(args)

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cache = tmp / "monitor-cache"
        os.environ["RVSPEC_CACHE_DIR"] = str(cache)

        def check(path, *extra, spec_file=None, root=ROOT):
            if args.cold:
                shutil.rmtree(cache, ignore_errors=True)
            return run_cli(["check", str(spec_file or spec), "--trace", str(path), *extra],
                           root)

        # a spec that reads every key of the trace and holds on all of it
        holding = tmp / "holds.rv"
        holding.write_text(HOLDING)

        spec = tmp / "bench.rv"
        spec.write_text((ROOT / "specs" / "safety.rv").read_text() + "\n" + SPEED + "\n")
        cols = make_columns(args.steps, args.seed)
        paths = write_traces(cols, tmp)
        steps = dict.fromkeys(paths, args.steps)
        if args.bags:
            bag_cols = make_columns(args.bag_steps, args.seed)
            for kind in ("mcap", "db3"):
                paths[kind] = write_bag(bag_cols, tmp / f"trace.{kind}", kind)
                steps[kind] = args.bag_steps
            (tmp / "map.yaml").write_text(MCAP_MAP)
        check(paths["csv"])  # warms the cache (and the page cache)
        results: dict[str, dict[str, list]] = {}
        for _ in range(args.repeat):
            for fmt, path in paths.items():
                r = results.setdefault(fmt, {"fast": [], "exact": [], "base": [], "rss": [],
                                             "all": [], "hold": [], "cmp": [], "cmp_hold": [],
                                             "inproc": []})
                bag = fmt in ("mcap", "db3")
                extra = ["--map", str(tmp / "map.yaml")] if bag else []
                secs, rss, firsts = check(path, *extra)
                r["fast"].append(steps[fmt] / secs)
                r["rss"].append(rss / 1024)
                if bag:
                    r["base"].append(steps[fmt] / bag_baseline(path))
                    r["inproc"].append(steps[fmt] / bag_in_process(spec, path,
                                                                   tmp / "map.yaml"))
                    continue
                b_secs, b_first = baseline(path, fmt)
                r["base"].append(args.steps / b_secs)
                for name, step in b_first.items():
                    if firsts[name] != step:
                        raise SystemExit(f"{fmt} {name}: rvspec's first violation is at "
                                         f"{firsts[name]}, reelay's at {step}")
                if not args.skip_exact:
                    e_secs, _, e_firsts = check(path, "--exact")
                    assert e_firsts == firsts
                    r["exact"].append(args.steps / e_secs)
                a_secs, _, a_firsts = check(path, "--all")
                assert a_firsts == firsts
                r["all"].append(args.steps / a_secs)
                h_secs, _, h_firsts = check(path, spec_file=holding)
                assert set(h_firsts.values()) == {-1}, h_firsts
                r["hold"].append(args.steps / h_secs)
                if args.compare:
                    c_secs, _, c_firsts = check(path, root=args.compare)
                    assert c_firsts == firsts
                    r["cmp"].append(args.steps / c_secs)
                    c_secs, _, _ = check(path, spec_file=holding, root=args.compare)
                    r["cmp_hold"].append(args.steps / c_secs)
        print(f"{args.steps} steps ({args.bag_steps} for the bags), {args.repeat} rounds; "
              f"steps/s end to end (rvspec as a command, start-up included, monitor cache "
              f"{'cold' if args.cold else 'warm'}; the baselines in-process)")
        print(f"{'format':8} {'rvspec check':>16} {'--exact':>14} {'baseline':>16} "
              f"{'ratio':>10} {'peak RSS MB':>12}  baseline")
        for fmt, r in results.items():
            ratios = [f / b for f, b in zip(r["fast"], r["base"], strict=False)]
            what = "rosbags read+deserialise only" if fmt in ("mcap", "db3") \
                else f"{'json' if fmt == 'jsonl' else 'csv'} + reelay"
            print(f"{fmt:8} {span(r['fast']):>16} {span(r['exact']) if r['exact'] else '-':>14} "
                  f"{span(r['base']):>16} {span(ratios, '{:.1f}x'):>10} "
                  f"{span(r['rss']):>12}  {what}")
        for fmt, r in results.items():
            if r["inproc"]:
                ratios = [f / b for f, b in zip(r["inproc"], r["base"], strict=True)]
                print(f"{fmt:8} in-process (no start-up) {span(r['inproc']):>14} steps/s, "
                      f"{span(ratios, '{:.2f}x')} the rosbags loop")
        print(f"\n{'format':8} {'--all':>16} {'ratio to check':>15} {'holding trace':>16}"
              + (f" {'vs --compare: check':>20} {'holding':>10}" if args.compare else ""))
        for fmt, r in results.items():
            if not r["all"]:
                continue
            line = (f"{fmt:8} {span(r['all']):>16} "
                    f"{span([a / f for a, f in zip(r['all'], r['fast'], strict=True)], '{:.2f}x'):>15} "
                    f"{span(r['hold']):>16}")
            if args.compare:
                line += (f" {span([a / b for a, b in zip(r['fast'], r['cmp'], strict=True)], '{:.2f}x'):>20}"
                         f" {span([a / b for a, b in zip(r['hold'], r['cmp_hold'], strict=True)], '{:.2f}x'):>10}")
            print(line)
        if args.big:
            # ten copies of the trace, one after the other: these specs count steps, so
            # the repeated times are not read, and writing is quick
            big = args.steps * 10
            for fmt in ("jsonl", "csv"):
                path10 = tmp / f"big.{fmt}"
                with open(paths[fmt], "rb") as f, open(path10, "wb") as out:
                    header = f.readline() if fmt == "csv" else b""
                    out.write(header)
                    body = f.read()
                    for _ in range(10):
                        out.write(body)
                del body
                secs, rss, _ = check(path10)
                print(f"{fmt:8} {big} steps: {big / secs:.0f} steps/s, peak RSS "
                      f"{rss / 1024:.0f} MB (at {args.steps} steps: "
                      f"{span(results[fmt]['rss'])} MB)")
                path10.unlink()


HOLDING = """\
property HOLD = historically[0:20] (speed < 13) and not inside(westway)
    and orientation > -1000 and not dangerously_close(walls)
"""
def shapes_main(args) -> None:
    """``--shapes``: each shape as JSON Lines and CSV, rvspec check against the
    Python loop of json/csv and reelay, ``--repeat`` rounds; ranges printed. Then the
    office run as MCAP, checked with ``--scenario`` labelling, against rosbags' loop."""
    shapes = args.shapes.split(",")
    unknown = set(shapes) - set(SHAPES)
    if unknown:
        raise SystemExit(f"unknown shapes {sorted(unknown)}; known: {', '.join(SHAPES)}")
    steps = args.steps if args.steps != 1_000_000 else 300_000
    compile_package()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        os.environ["RVSPEC_CACHE_DIR"] = str(tmp / "monitor-cache")
        cols = make_columns(steps, args.seed)
        files = {shape: write_shape(shape, cols, tmp) for shape in shapes}
        (tmp / "small").mkdir()
        small = {shape: write_shape(shape, make_columns(10, args.seed), tmp / "small")[0]
                 for shape in shapes}
        results: dict[tuple[str, str], dict[str, list]] = {}
        read: dict[tuple[str, str], str] = {}
        for shape, (paths, spec) in files.items():  # warms the cache and the page cache
            run_cli(["check", str(spec), "--trace", str(paths["csv"])])
            for fmt, path in paths.items():
                read[shape, fmt] = stats_of(spec, path)
                check_in_process(spec, small[shape][fmt], fmt)  # imports pyarrow here
        office = None if args.no_bag else office_mcap(args.office_mcap, tmp)
        bag: dict[str, list] = {"check": [], "loop": [], "check_in": [], "loop_in": []}
        for _ in range(args.repeat):
            for shape, (paths, spec) in files.items():
                for fmt, path in paths.items():
                    r = results.setdefault((shape, fmt), {"fast": [], "base": [], "start": [],
                                                          "inproc": []})
                    secs, _, firsts = run_cli(["check", str(spec), "--trace", str(path)])
                    start, _, _ = run_cli(["check", str(spec), "--trace",
                                           str(small[shape][fmt])])
                    b_secs, b_first = baseline(path, fmt)
                    for name, step in b_first.items():
                        if firsts[name] != step:
                            raise SystemExit(f"{shape} {fmt} {name}: rvspec's first violation "
                                             f"is at {firsts[name]}, reelay's at {step}")
                    r["fast"].append(steps / secs)
                    r["base"].append(steps / b_secs)
                    r["start"].append(start)
                    i_secs, i_first = check_in_process(spec, path, fmt)
                    assert i_first == firsts, (shape, fmt, i_first, firsts)
                    r["inproc"].append(steps / i_secs)
            if office is not None:
                office_round(office, bag)
        print(f"{steps} steps a shape, {args.repeat} rounds; steps/s end to end (rvspec check "
              "as a command, start-up included, monitor cache warm; the baseline, json/csv + "
              "reelay, in-process, same round); start-up: seconds of the same command on a "
              "10-step trace of the shape; in-process: columnar.check_file in this process "
              "(modules imported, monitor loaded), and its ratio to the baseline")
        print(f"{'shape':10} {'format':6} {'rvspec check':>16} {'baseline':>14} {'ratio':>11}"
              f" {'start-up s':>11} {'in-process':>18} {'ratio':>12}  read by")
        for (shape, fmt), r in results.items():
            ratios = [f / b for f, b in zip(r["fast"], r["base"], strict=True)]
            inproc = [f / b for f, b in zip(r["inproc"], r["base"], strict=True)]
            print(f"{shape:10} {fmt:6} {span(r['fast']):>16} {span(r['base']):>14} "
                  f"{span(ratios, '{:.1f}x'):>11} {span(r['start'], '{:.2f}'):>11} "
                  f"{span(r['inproc']):>18} {span(inproc, '{:.1f}x'):>12}  {read[shape, fmt]}")
        if office is not None:
            n = office["steps"]
            print(f"\noffice run as MCAP ({n} steps, {office['messages']} messages on the "
                  f"mapped topics), rvspec check --scenario against a rosbags loop reading and "
                  f"deserialising the mapped topics' messages, steps/s:")
            for label, a, b in (("as commands (start-up included)", "check", "loop"),
                                ("in-process (no start-up; scenario read inside)", "check_in",
                                 "loop_in")):
                ours = [n / x for x in bag[a]]
                theirs = [n / x for x in bag[b]]
                ratio = [x / y for x, y in zip(ours, theirs, strict=True)]
                print(f"  {label:44} rvspec {span(ours):>12}  rosbags loop {span(theirs):>12}"
                      f"  ratio {span(ratio, '{:.2f}x')}")


def check_in_process(spec: Path, path: Path, fmt: str) -> tuple[float, dict]:
    """Seconds of the fast path's check of a trace file in this process (modules imported,
    the monitor loaded from the cache before the clock starts), and its first violations."""
    from rvspec.check.cache import load_spec_cached
    from rvspec.check.columnar import check_file

    module = load_spec_cached(str(spec))
    t0 = time.perf_counter()
    report = check_file(module, str(path), fmt, str(path))
    secs = time.perf_counter() - t0
    return secs, {p.name: (-1 if p.holds else p.step) for p in report.properties}


def compile_package() -> None:
    """Byte-compile rvspec, as installing it does: with PYTHONDONTWRITEBYTECODE set
    (as here) every command would otherwise compile its sources at start-up."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "rvspec")],
                   check=True, stdout=subprocess.DEVNULL)


OFFICE_MAP = "robot: G1\nnamespace: /G1\npose: {topic: odom, field: pose.pose}\n"


def office_mcap(path: Path | None, tmp: Path) -> dict:
    """The office run as MCAP (``path``, or simulated here: ``rvspec simulate
    scenarios/office.yaml --mcap``, about 20 s), its mapping and its mapped topics."""
    if path is None:
        path = tmp / "office.mcap"
        subprocess.run([sys.executable, "-m", "rvspec.cli", "simulate",
                        str(ROOT / "scenarios" / "office.yaml"), "--out", str(tmp / "sim"),
                        "--quiet", "--mcap", str(path)], check=True, cwd=ROOT,
                       stdout=subprocess.DEVNULL)
    mapping = tmp / "office-map.yaml"
    mapping.write_text(OFFICE_MAP)
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from rvspec.check.bags import bag_steps, load_map

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        topics = {c.topic for c in reader.connections if c.topic.endswith("/odom")}
        messages = sum(c.msgcount for c in reader.connections if c.topic in topics)
    scenario = ROOT / "scenarios" / "office.yaml"
    n = sum(1 for _ in bag_steps(str(path), load_map(str(mapping)), str(scenario)))
    return {"path": path, "map": mapping, "scenario": scenario, "topics": topics,
            "steps": n, "messages": messages}


def office_round(office: dict, out: dict) -> None:
    """One round of the office bag: rvspec check and the rosbags loop, each as a command
    and in-process."""
    spec = ROOT / "specs" / "safety.rv"
    args = ["check", str(spec), "--trace", str(office["path"]), "--map", str(office["map"]),
            "--scenario", str(office["scenario"])]
    secs, _, firsts = run_cli(args)
    out["check"].append(secs)
    out["loop"].append(run_timed([sys.executable, "-c", BAG_LOOP, str(office["path"]),
                                  *sorted(office["topics"])]))
    out["check_in"].append(bag_in_process(spec, office["path"], office["map"],
                                          office["scenario"]))
    out["loop_in"].append(bag_baseline(office["path"], office["topics"]))


def stats_of(spec: Path, path: Path) -> str:
    """What ``rvspec check --stats`` says of how the trace was read, on one line."""
    proc = subprocess.run([sys.executable, "-m", "rvspec.cli", "check", str(spec), "--trace",
                           str(path), "--stats"], capture_output=True, text=True, cwd=ROOT)
    lines = [x.strip() for x in proc.stderr.splitlines()
             if not x.startswith("warning:")]
    return "; ".join(x.removeprefix("read: ") for x in lines)


MCAP_MAP = """\
orientation: {topic: /odom, field: pose.pose.orientation, as: compass_deg}
speed: {topic: /odom, field: twist.twist.linear, as: norm}
inside(eastway): {topic: /inside_eastway, field: data}
dangerously_close(obstacles): {topic: /close, field: data}
"""


def write_bag(cols, path: Path, kind: str = "mcap") -> Path:
    """The columns as a ROS 2 bag (``kind`` mcap or db3): Odometry on /odom (the compass
    heading as a yaw quaternion, the speed as linear.x), Bools on /inside_eastway and
    /close, all three at each step's time. Written by rosbags into a bag directory."""
    import math

    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T, g = ts.types, "geometry_msgs/msg/"
    zeros = np.zeros(36)
    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        inside = w.add_connection("/inside_eastway", "std_msgs/msg/Bool", typestore=ts)
        close = w.add_connection("/close", "std_msgs/msg/Bool", typestore=ts)
        for t, o, s, e, c in zip(cols["time"].tolist(), cols["orientation"].tolist(),
                                 cols["speed"].tolist(), cols["eastway"].tolist(),
                                 cols["close"].tolist(), strict=True):
            t_ns = int(round(t * 1e9))
            sec, nsec = divmod(t_ns, 1_000_000_000)
            yaw = math.radians(90.0 - o)
            msg = T["nav_msgs/msg/Odometry"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id="map"),
                child_frame_id="base_link",
                pose=T[g + "PoseWithCovariance"](pose=T[g + "Pose"](
                    position=T[g + "Point"](x=0.0, y=0.0, z=0.0),
                    orientation=T[g + "Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                    w=math.cos(yaw / 2))), covariance=zeros),
                twist=T[g + "TwistWithCovariance"](twist=T[g + "Twist"](
                    linear=T[g + "Vector3"](x=s, y=0.0, z=0.0),
                    angular=T[g + "Vector3"](x=0.0, y=0.0, z=0.0)), covariance=zeros))
            w.write(odom, t_ns, ts.serialize_cdr(msg, "nav_msgs/msg/Odometry"))
            w.write(inside, t_ns, ts.serialize_cdr(T["std_msgs/msg/Bool"](data=e),
                                                   "std_msgs/msg/Bool"))
            w.write(close, t_ns, ts.serialize_cdr(T["std_msgs/msg/Bool"](data=c),
                                                  "std_msgs/msg/Bool"))
    return path


if __name__ == "__main__":
    main()
