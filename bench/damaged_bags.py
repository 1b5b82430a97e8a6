"""Damaged bags: seeded mutations of a simulated MCAP run and of the same run as a ROS 2
sqlite3 (db3) bag, each checked with ``rvspec check specs/safety.rv --map --scenario`` in
a sandbox (a worker process with a capped address space and a timer per case:
tests/fuzzing.py). Prints, per bag, the outcomes (verdict, located error, internal error,
unlocated error, hang, crash) overall and per mutation family, and for MCAP how the
mutations that touch only a chunk's data ended (each must be reported as damage).

    python -m bench.damaged_bags --cases 1000 --seed 0
    python -m bench.damaged_bags --cases 200 --kind mcap --duration 5

Exit status 1 when any case failed (internal error, hang, crash, unlocated error) or a
mutation of MCAP chunk data gave a verdict.
"""

from __future__ import annotations

import argparse
import random
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import fuzzing  # noqa: E402

SCENARIO = ROOT / "scenarios" / "office.yaml"
SPEC = ROOT / "specs" / "safety.rv"
MAP = "robot: G1\nnamespace: /G1\npose: {topic: odom, field: pose.pose}\n"


def simulate(out: Path, duration: float) -> Path:
    """``rvspec simulate --mcap`` of the office scenario."""
    from click.testing import CliRunner

    from rvspec.cli import main

    mcap = out / "run.mcap"
    result = CliRunner().invoke(main, ["simulate", str(SCENARIO), "--duration", str(duration),
                                       "--out", str(out / "sim"), "--quiet", "--mcap", str(mcap)])
    if result.exit_code != 0:
        raise SystemExit(result.output)
    return mcap


def as_db3(mcap: Path, out: Path) -> Path:
    """The same messages (same connections, times, CDR bytes) as a sqlite3 bag file."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    types = get_typestore(Stores.ROS2_HUMBLE)
    bag = out / "db3bag"
    with AnyReader([mcap], default_typestore=types) as reader, \
            Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=types)
                 for c in reader.connections}
        for conn, t_ns, raw in reader.messages():
            writer.write(conns[conn.id], t_ns, raw)
    (db3,) = bag.glob("*.db3")
    return db3


def fuzz(kind: str, seed_file: Path, cases: int, seed: int, work: Path, sandbox,
         progress: bool):
    data = seed_file.read_bytes()
    chunks, fields = fuzzing.mcap_layout(data) if kind == "mcap" else ([], ())
    rng = random.Random(f"{kind}-{seed}")
    (work / "map.yaml").write_text(MAP)
    target = work / seed_file.name
    argv = ["check", str(SPEC), "--trace", str(target), "--map", str(work / "map.yaml"),
            "--scenario", str(SCENARIO)]
    shutil.copy(seed_file, target)
    base = sandbox.run(fuzzing.Case(argv, (str(target),)))
    assert base.kind == "verdict", base  # the file as written is checked
    totals, families, chunk_outcomes = Counter(), {}, Counter()
    failures = []
    slowest = 0.0
    for i in range(cases):
        m = fuzzing.mutate_binary(data, rng, fields)
        target.write_bytes(m.data)
        outcome = sandbox.run(fuzzing.Case(argv, (str(target),)))
        slowest = max(slowest, outcome.seconds)
        totals[outcome.kind] += 1
        families.setdefault(m.family, Counter())[outcome.kind] += 1
        if chunks and m.inside(chunks) and m.data != data:
            damage = outcome.kind == "error" and "damaged" in outcome.message
            chunk_outcomes["damage" if damage else outcome.kind] += 1
            if not damage:
                failures.append((i, m.family, "chunk data not reported as damage", outcome))
        if outcome.failed:
            failures.append((i, m.family, outcome.kind, outcome))
        if progress and (i + 1) % 50 == 0:
            print(f"  {kind}: {i + 1}/{cases} {dict(totals)}", file=sys.stderr)
    return totals, families, chunk_outcomes, failures, slowest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=20.0,
                    help="simulated seconds of the office run (20 s: 101 steps, about 380 kB)")
    ap.add_argument("--kind", choices=["mcap", "db3", "both"], default="both")
    ap.add_argument("--progress", action="store_true")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="damaged-bags-"))
    bad = 0
    try:
        mcap = simulate(work, args.duration)
        seeds = {"mcap": mcap}
        if args.kind in ("db3", "both"):
            seeds["db3"] = as_db3(mcap, work)
        if args.kind == "db3":
            del seeds["mcap"]
        with fuzzing.Sandbox() as sandbox:
            for kind, seed_file in seeds.items():
                case_dir = work / f"cases-{kind}"
                case_dir.mkdir()
                start = time.perf_counter()
                totals, families, chunk, failures, slowest = fuzz(
                    kind, seed_file, args.cases, args.seed, case_dir, sandbox, args.progress)
                wall = time.perf_counter() - start
                print(f"{kind}: {seed_file.stat().st_size} bytes, {args.cases} mutations "
                      f"(seed {args.seed}) in {wall:.0f} s, slowest case {slowest:.2f} s")
                print("  outcomes: " + ", ".join(f"{k} {totals[k]}" for k in
                                                  ("verdict", "error", *fuzzing.FAILURES)))
                for family, counts in sorted(families.items()):
                    print(f"    {family:9s} " + ", ".join(f"{k} {v}" for k, v in
                                                         sorted(counts.items())))
                if kind == "mcap":
                    print(f"  mutations of chunk data only: {sum(chunk.values())}: "
                          + ", ".join(f"{k} {v}" for k, v in sorted(chunk.items())))
                for i, family, what, outcome in failures[:10]:
                    print(f"  case {i} ({family}): {what}: {outcome.message[:300]}")
                bad += len(failures)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
