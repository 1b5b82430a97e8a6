"""A seeded fuzz of every file format rvspec reads, each case run in the sandbox of
tests/fuzzing.py (a worker process with a capped address space and a timer per case).

``FORMATS`` is the table: a format's name -> its valid seed files (made in a directory)
and, per seed, the reader call (the ``rvspec`` command a user runs on such a file, or
the reader function where no command reads the file on its own) and the mutation family
(text or binary). Adding a format is one entry. For every mutated file the outcome must
be a verdict or a located error (exit 2 with a message naming the file), never an
internal error (exit 3, a traceback), a hang or a crash; a checksummed format (the MCAP
files ``rvspec simulate --mcap`` writes) must report every change as damage, never give a
verdict.

CI runs ``Format.ci_cases`` mutations per format (a few hundred in all); the deep profile
(``python -m pytest -m deep tests/check/test_fuzz_formats.py``) runs ``DEEP_CASES`` per
format over other seeds, and 1,000 of a simulated MCAP run and of a db3 bag with the
counts the issue asks for (bench/damaged_bags.py prints the same counts for any run).
"""

from __future__ import annotations

import importlib.util
import random
import shutil
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import fuzzing
import pytest
from bagfiles import bool_msg, odom_msg, write_bag
from click.testing import CliRunner
from fuzzing import SIGNAL_SPEC

from rvspec.cli import main

pytest.importorskip("rosbags")

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "office.yaml"
SAFETY = ROOT / "specs" / "safety.rv"
DEEP_CASES = 400

FIRST_ORDER_SPEC = ("property F = forall X. at(X) -> once visit(X)\n"
                    "mission M = (visit(a); visit(b))*\n")
BAG_SPEC = ("property E = 75 < orientation < 105\n"
            "property S = historically[0:2] (speed < 3)\n"
            "property C = never dangerously_close(obstacles)\n")
BAG_MAP = ("orientation: {topic: /odom, field: pose.pose.orientation, as: compass_deg}\n"
           "speed: {topic: /odom, field: twist.twist.linear, as: norm}\n"
           "dangerously_close(obstacles): {topic: /close, field: data}\n")
ROBOT_MAP = "robot: G1\nnamespace: /G1\npose: {topic: odom, field: pose.pose}\n"


@dataclass(frozen=True)
class Seed:
    """A valid file and the reader call on a copy of it (same name, another directory)."""

    path: Path
    argv: Callable[[Path], list[str]]  # the copy's path -> the command (or call) arguments
    files: tuple[str, ...] = ()  # other files an error may name
    binary: bool = False  # binary mutations (else text mutations)
    call: str | None = None  # "module:function" instead of the rvspec command
    errors: tuple[str, ...] = ()  # with call: the error classes that report bad input
    strict: bool = False  # checksummed: every change must be reported as damage
    root: Path | None = None  # the directory copied for a case (default: the file's own)


@dataclass(frozen=True)
class Format:
    seeds: Callable[[Path], list[Seed]]  # makes the valid files in a directory
    needs: tuple[str, ...] = ()  # modules the reader needs (else the entry is skipped)
    ci_cases: int = 25  # fewer for readers that take a second a case (a scenario's world)
    note: str = ""


# ---------------------------------------------------------------- seeds


def _trace_seeds(fmt: str) -> Callable[[Path], list[Seed]]:
    """Traces written by test_fuzz_inputs' writers, checked against its specs (JSON Lines
    and CSV both by the columnar fast path and line by line)."""
    def seeds(d: Path) -> list[Seed]:
        from test_fuzz_inputs import FORMATS as WRITERS
        from test_fuzz_inputs import _steps

        spec_text, write, name = WRITERS[fmt]
        spec = d / f"{fmt}.rv"
        spec.write_text(spec_text)
        out = []
        for k, exact in enumerate(((), ("--exact",)) if fmt in ("jsonl", "csv") else ((),)):
            trace = d / f"{k}{name}"
            trace.write_text(write(_steps(random.Random(26 + k), 12)))
            out.append(Seed(trace, lambda p, exact=exact: [
                "check", str(spec), "--trace", str(p), "--input-format", fmt, *exact]))
        return out
    return seeds


def _spec_seeds(d: Path) -> list[Seed]:
    trace = d / "spec-trace.jsonl"
    trace.write_text('{"time": 0, "p": true, "q": false, "x": 1, "at": ["a"], "visit": ["a"]}\n'
                     '{"time": 1, "p": false, "q": true, "x": 4, "at": ["b"], "visit": ["b"],'
                     ' "link": [["a", "b"]]}\n')
    seeds = []
    for k, text in enumerate((SIGNAL_SPEC, FIRST_ORDER_SPEC)):
        spec = d / f"spec{k}.rv"
        spec.write_text(text)
        seeds.append(Seed(spec, lambda p: ["check", str(p), "--trace", str(trace)],
                          (str(trace),)))
    for name in ("safety.rv", "missions.rv", "routes.rv", "delivery.rv"):
        spec = d / name
        shutil.copy(ROOT / "specs" / name, spec)
        seeds.append(Seed(spec, lambda p: ["lint", str(p)]))
    return seeds


def _bag_messages(n=12):
    msgs = []
    for k in range(n):
        t = k * 100_000_000
        msgs.append(("/odom", "nav_msgs/msg/Odometry", t,
                     odom_msg(t, 1.0, 2.0, 0.1 * k, 1.0 + (k == 5) * 4)))
        if k in (0, 8):
            msgs.append(("/close", "std_msgs/msg/Bool", t + 50_000_000, bool_msg(k == 8)))
    return msgs


def _bag_argv(d: Path):
    spec, mapping = d / "bag.rv", d / "bag-map.yaml"
    spec.write_text(BAG_SPEC)
    mapping.write_text(BAG_MAP)
    return lambda p: ["check", str(spec), "--trace", str(p), "--map", str(mapping)]


def _ros2_seeds(kind: str, suffix: str) -> Callable[[Path], list[Seed]]:
    def seeds(d: Path) -> list[Seed]:
        bag = write_bag(d / f"{kind}-bag", kind, _bag_messages())
        argv = _bag_argv(d)
        (storage,) = bag.glob(f"*.{suffix}")
        # the storage file on its own, inside its bag directory, and the directory's
        # metadata.yaml
        return [Seed(storage, argv, binary=True),
                Seed(storage, lambda p: argv(p.parent), binary=True),
                Seed(bag / "metadata.yaml", lambda p: argv(p.parent))]
    return seeds


def _ros1_seeds(d: Path) -> list[Seed]:
    return [Seed(write_bag(d / "run.bag", "ros1", _bag_messages()), _bag_argv(d), binary=True)]


def _simulated(d: Path, duration: float) -> Path:
    path = d / "run.mcap"
    if not path.exists():
        result = CliRunner().invoke(main, ["simulate", str(SCENARIO), "--duration",
                                           str(duration), "--out", str(d / "sim"), "--quiet",
                                           "--mcap", str(path)])
        assert result.exit_code == 0, result.output
    return path


def _robot_map(d: Path) -> Path:
    mapping = d / "G1.yaml"
    mapping.write_text(ROBOT_MAP)
    return mapping


def _sim_argv(d: Path):
    mapping = _robot_map(d)
    return lambda p: ["check", str(SAFETY), "--trace", str(p), "--map", str(mapping),
                      "--scenario", str(SCENARIO)]


def _simulated_seeds(d: Path, duration: float = 1.6) -> list[Seed]:
    return [Seed(_simulated(d, duration), _sim_argv(d), binary=True, strict=True)]


def _scenario_seeds(d: Path) -> list[Seed]:
    """office.yaml where its spec paths (../specs/...) still lead to the specs."""
    mcap, mapping = _simulated(d, 1.6), _robot_map(d)
    (d / "scenarios").mkdir(exist_ok=True)
    if not (d / "specs").exists():
        (d / "specs").symlink_to(ROOT / "specs")
    scenario = d / "scenarios" / "office.yaml"
    shutil.copy(SCENARIO, scenario)
    return [Seed(scenario, lambda p: ["check", str(SAFETY), "--trace", str(mcap), "--map",
                                      str(mapping), "--scenario", str(p)], root=d)]


def _map_seeds(d: Path) -> list[Seed]:
    bag = write_bag(d / "map-bag", "mcap", _bag_messages())
    spec = d / "bag.rv"
    spec.write_text(BAG_SPEC)
    mapping = d / "signals.yaml"
    mapping.write_text(BAG_MAP)
    robot = _robot_map(d)
    mcap = _simulated(d, 1.6)
    return [Seed(mapping, lambda p: ["check", str(spec), "--trace", str(bag), "--map", str(p)],
                 files=(str(bag),)),
            Seed(robot, lambda p: ["check", str(SAFETY), "--trace", str(mcap), "--map", str(p),
                                   "--scenario", str(SCENARIO)], files=(str(mcap),))]


def _nav2_map_seeds(d: Path) -> list[Seed]:
    """A Nav2 map_server map: its YAML, and its image (the YAML beside the copy)."""
    seeds = []
    for name in ("turtlebot3_world", "office_grid"):
        yaml_file = ROOT / "scenarios" / "maps" / f"{name}.yaml"
        if not yaml_file.exists():
            continue
        own = d / f"{name}.yaml"
        shutil.copy(yaml_file, own)
        for image in (ROOT / "scenarios" / "maps").glob(f"{name}.*"):
            if image.suffix != ".yaml":
                shutil.copy(image, d / image.name)
                seeds.append(Seed(d / image.name, lambda p, n=name: [str(p.parent / f"{n}.yaml")],
                                  binary=True, call="rvspec.nav.model.occupancy:load_occupancy",
                                  errors=("OccupancyError",), files=()))
        seeds.append(Seed(own, lambda p: [str(p)], call="rvspec.nav.model.occupancy:load_occupancy",
                          errors=("OccupancyError",)))
    return seeds


def _geojson_seeds(d: Path) -> list[Seed]:
    seeds = []
    for path in sorted((ROOT / "scenarios" / "graphs").glob("*.geojson")):
        own = d / path.name
        shutil.copy(path, own)
        seeds.append(Seed(own, lambda p: [str(p)], call="rvspec.nav.model.route_graph:read_geojson",
                          errors=("GraphFileError",)))
    return seeds


FORMATS: dict[str, Format] = {
    "spec": Format(_spec_seeds),
    "jsonl": Format(_trace_seeds("jsonl")),
    "csv": Format(_trace_seeds("csv")),
    "monpoly": Format(_trace_seeds("monpoly")),
    "dejavu": Format(_trace_seeds("dejavu")),
    "ros2-mcap": Format(_ros2_seeds("mcap", "mcap"), note="rosbags-written: no checksums"),
    "ros2-db3": Format(_ros2_seeds("sqlite3", "db3")),
    "ros1-bag": Format(_ros1_seeds),
    "simulated-mcap": Format(_simulated_seeds, ci_cases=10,
                             note="rvspec simulate --mcap: checksummed"),
    "scenario": Format(_scenario_seeds, ci_cases=10),
    "signal-map": Format(_map_seeds, ci_cases=16),
    # readers of other branches: enabled once their modules and sample files are here
    "nav2-map": Format(_nav2_map_seeds, needs=("rvspec.nav.model.occupancy",)),
    "geojson-graph": Format(_geojson_seeds, needs=("rvspec.nav.model.route_graph",)),
}


# ---------------------------------------------------------------- running


@dataclass
class Tally:
    outcomes: Counter = field(default_factory=Counter)
    chunk: Counter = field(default_factory=Counter)  # mutations of MCAP chunk data only
    failures: list = field(default_factory=list)


def fuzz_format(name: str, seeds: list[Seed], cases: int, seed: int, work: Path,
                sandbox: fuzzing.Sandbox) -> Tally:
    """``cases`` seeded mutations spread over ``seeds``; every failure recorded."""
    rng = random.Random(f"{name}-{seed}")
    tally = Tally()
    case_dir = work / "case"
    for k, s in enumerate(seeds):  # each seed, unmutated, reads as a verdict
        if case_dir.exists():
            shutil.rmtree(case_dir)
        outcome = _run(s, s.path.read_bytes(), case_dir, sandbox)
        assert outcome.kind == "verdict", (name, k, outcome)
    originals = [s.path.read_bytes() for s in seeds]
    layouts = [fuzzing.mcap_layout(data) if s.strict else ((), ())
               for s, data in zip(seeds, originals, strict=True)]
    for i in range(cases):
        k = i % len(seeds)
        s, data, (chunks, fields) = seeds[k], originals[k], layouts[k]
        m = (fuzzing.mutate_binary(data, rng, fields) if s.binary and data
             else fuzzing.mutate_text(data, rng))
        outcome = _run(s, m.data, case_dir, sandbox)
        tally.outcomes[outcome.kind] += 1
        if outcome.failed:
            tally.failures.append((i, m.family, outcome))
        if s.strict and m.data != data:
            if outcome.kind == "verdict":
                tally.failures.append((i, m.family, "a verdict on a damaged checksummed file"))
            if chunks and m.inside(chunks):
                damage = outcome.kind == "error" and "damaged" in outcome.message
                tally.chunk["damage" if damage else outcome.kind] += 1
                if not damage:
                    tally.failures.append((i, m.family, "chunk data not reported as damage",
                                           outcome))
    return tally


def _run(s: Seed, data: bytes, case_dir: Path, sandbox: fuzzing.Sandbox) -> fuzzing.Outcome:
    """The reader call on ``data`` written in place of the seed (its directory copied)."""
    root = s.root or s.path.parent
    if not case_dir.exists():
        shutil.copytree(root, case_dir, symlinks=True)
    target = case_dir / s.path.relative_to(root)
    target.write_bytes(data)
    argv = s.argv(target)
    try:
        return sandbox.run(fuzzing.Case(argv, (str(target), str(target.parent), *s.files),
                                        call=s.call, errors=s.errors, dirs=(str(case_dir),)))
    finally:  # the next case, maybe of another seed in this directory, sees it whole
        shutil.copyfile(s.path, target)


def _enabled(name: str) -> Format:
    fmt = FORMATS[name]
    missing = [m for m in fmt.needs if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(f"{name}: the reader ({', '.join(missing)}) is not on this branch")
    return fmt


@pytest.fixture(scope="module")
def sandbox():
    with fuzzing.Sandbox() as box:
        yield box


@pytest.fixture(scope="module")
def seed_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz-seeds")


def _seeds(name, seed_dir):
    fmt = _enabled(name)
    d = seed_dir / name
    d.mkdir(exist_ok=True)
    seeds = fmt.seeds(d)
    if not seeds:
        pytest.skip(f"{name}: no seed files on this branch")
    return seeds


def _report(name, tally):
    lines = [f"{name}: {dict(tally.outcomes)}"]
    lines += [f"  case {i} ({family}): {what}" for i, family, *what in tally.failures[:10]]
    return "\n".join(lines)


@pytest.mark.parametrize("name", list(FORMATS))
def test_fuzz_format(name, seed_dir, sandbox, tmp_path):
    seeds = _seeds(name, seed_dir)
    tally = fuzz_format(name, seeds, FORMATS[name].ci_cases, seed=26, work=tmp_path,
                        sandbox=sandbox)
    assert not tally.failures, _report(name, tally)
    assert tally.outcomes["error"], _report(name, tally)  # the mutations reach the checks


@pytest.mark.deep
@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("name", list(FORMATS))
def test_fuzz_format_deep(name, seed, seed_dir, sandbox, tmp_path):
    seeds = _seeds(name, seed_dir)
    tally = fuzz_format(name, seeds, DEEP_CASES, seed=seed, work=tmp_path, sandbox=sandbox)
    assert not tally.failures, _report(name, tally)


@pytest.mark.deep
@pytest.mark.parametrize("kind", ["simulated-mcap", "db3"])
def test_a_thousand_damaged_bags(kind, tmp_path_factory, sandbox, tmp_path):
    """1,000 seeded mutations of a simulated office run of 20 s (about 380 kB of MCAP), or
    of the same messages as a db3 bag: no internal error, no hang, and every mutation of
    the MCAP's chunk data reported as damage."""
    import sys

    sys.path.insert(0, str(ROOT))
    from bench.damaged_bags import as_db3

    d = tmp_path_factory.mktemp("thousand")
    mcap = _simulated(d, 20.0)
    seed = (Seed(mcap, _sim_argv(d), binary=True, strict=True) if kind == "simulated-mcap"
            else Seed(as_db3(mcap, d), _sim_argv(d), binary=True))
    tally = fuzz_format(kind, [seed], 1000, seed=0, work=tmp_path, sandbox=sandbox)
    print(_report(kind, tally), dict(tally.chunk))
    assert not tally.failures, _report(kind, tally)
    if kind == "simulated-mcap":
        assert tally.chunk["damage"] > 200 and set(tally.chunk) == {"damage"}, tally.chunk
