"""A seeded fuzz of the inputs a user hands rvspec: traces in all four formats,
routes and scenario files, mutated from valid ones or generated as garbage.

For every input: the result is a verdict or a located error (exit 0/1 or 2), never another
exception (exit 3), each within a time bound. Mutations that touch only fields no property
reads must leave the verdict exactly as it was (or be a located error: never a different
verdict). The short profile runs in CI; the deep one (``python -m pytest -m deep
tests/check/test_fuzz_inputs.py``) runs 30 to 50 times the cases over other seeds.
"""

from __future__ import annotations

import json
import random
import re
import time
from pathlib import Path

import pytest
from fuzzing import EVENT_SPEC, SIGNAL_SPEC, UNTIMED_SPEC, garbage, mutate_edit

from rvspec.check.run import run_check
from rvspec.check.traces import Schema, parse_route, read_trace
from rvspec.codegen.compile import load_spec_text
from rvspec.errors import TraceError
from rvspec.nav.model.scenario import Scenario, ScenarioError, load_scenario

OFFICE = Path(__file__).resolve().parents[2] / "scenarios" / "office.yaml"


# file-level errors, which have no line to point at
FILE_LEVEL = ("the trace has no steps", "the CSV trace is empty", "cannot read trace")
TIME_LIMIT = 5.0  # seconds per input (they take milliseconds)

# the mutations are tests/fuzzing.py's (test_fuzz_formats runs them on every format)
_mutate, _garbage = mutate_edit, garbage


# ---------------------------------------------------------------- valid traces


def _steps(rng: random.Random, n: int) -> list[dict]:
    out, t = [], 0.0
    for _ in range(n):
        t += rng.choice([0.5, 1.0, 1.5])
        out.append({"time": t, "p": rng.random() < 0.3, "q": rng.random() < 0.5,
                    "x": rng.choice([1, 2.5, 4, 7]),
                    "at": sorted(rng.sample(["a", "b", "c"], rng.randint(0, 2))),
                    "link": [["a", "b"]] if rng.random() < 0.3 else []})
    return out


def _jsonl(steps, extra=None) -> str:
    rows = []
    for i, s in enumerate(steps):
        row = dict(s)
        if extra:
            row.update(extra(i))
        rows.append(json.dumps(row))
    return "\n".join(rows) + "\n"


def _csv(steps, extra=None) -> str:
    cols = ["time", "p", "q", "x", "at", '"link(a, b)"']
    extra_cols = sorted(extra(0)) if extra else []
    lines = [",".join(cols + extra_cols)]
    for i, s in enumerate(steps):
        cells = [repr(s["time"]), str(s["p"]).lower(), str(s["q"]).lower(), str(s["x"]),
                 ";".join(s["at"]), str(bool(s["link"])).lower()]
        if extra:
            e = extra(i)
            cells += [str(e[k]) for k in extra_cols]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def _monpoly(steps, extra=None) -> str:
    lines = []
    for i, s in enumerate(steps):
        ev = ["p()"] * s["p"] + ["q()"] * s["q"] + [f"at({v})" for v in s["at"]]
        ev += [f"link({a},{b})" for a, b in s["link"]]
        if extra:
            ev += [f"{k}({v})" for k, v in sorted(extra(i).items())]
        lines.append(f"@{s['time']:g} " + " ".join(ev))
    return "\n".join(lines) + "\n"


def _dejavu(steps, extra=None) -> str:
    lines = []
    for i, s in enumerate(steps):
        if s["link"]:
            lines.append("link,a,b")
        elif s["at"]:
            lines.append(f"at,{s['at'][0]}")
        elif s["p"]:
            lines.append("p")
        else:
            # an event no property reads: a step of its own, whose arguments are unread
            lines.append("note," + (str(extra(i)["note"]) if extra else "x"))
    return "\n".join(lines) + "\n"


FORMATS = {
    "jsonl": (SIGNAL_SPEC, _jsonl, "t.jsonl"),
    "csv": (SIGNAL_SPEC, _csv, "t.csv"),
    "monpoly": (EVENT_SPEC, _monpoly, "t.log"),
    "dejavu": (UNTIMED_SPEC, _dejavu, "t.dejavu"),
}

_MODULES: dict[str, object] = {}


def _module(spec: str):
    if spec not in _MODULES:
        _MODULES[spec] = load_spec_text(spec, "fuzz.rv")
    return _MODULES[spec]


def _outcome(module, path: Path, fmt: str):
    """('verdict', per property (holds, step)) or ('error', TraceError); anything else
    raised is an internal error and fails the test."""
    start = time.perf_counter()
    try:
        report = run_check(module, read_trace(str(path), Schema.of_module(module), fmt),
                           str(path))
        result = ("verdict", tuple((p.holds, p.step) for p in report.properties))
    except TraceError as e:
        assert e.file == str(path), e.format()
        assert e.line is not None or any(m in e.message for m in FILE_LEVEL), e.format()
        e.format()  # the message itself must be printable in bounded time
        result = ("error", e)
    assert time.perf_counter() - start < TIME_LIMIT, path.read_bytes()[:200]
    return result


def _unread_extra(rng: random.Random, fmt: str):
    """Values for fields no property reads, per step: nested JSON, long numbers, names."""
    def value():
        if fmt == "jsonl":
            return rng.choice([[[1, [2, {"k": [None]}]]], "a,b;c", 10 ** 30, -0.5,
                               {"p": True, "x": 99}, "visit(D6A)", "\u00e9t\u00e9", []])
        return rng.choice(["zz", "17", "-3", "a_b", "N13"])

    keys = {"jsonl": ["junk", "note", "pp", "meta"], "csv": ["junk", "note", "meta"],
            "monpoly": ["junk", "note", "zz"], "dejavu": ["note"]}[fmt]
    chosen = rng.sample(keys, rng.randint(1, len(keys)))
    table = {}

    def extra(i):
        if i not in table:
            table[i] = {k: value() for k in chosen}
        return table[i]
    return extra


def _fuzz_traces(fmt: str, seed: int, cases: int, tmp_path: Path):
    rng = random.Random(seed)
    spec, write, name = FORMATS[fmt]
    module = _module(spec)
    path = tmp_path / name
    counts = {"verdict": 0, "error": 0}
    for case in range(cases):
        steps = _steps(rng, rng.randint(1, 12))
        base_text = write(steps)
        path.write_text(base_text)
        base = _outcome(module, path, fmt)
        assert base[0] == "verdict", (fmt, base_text, base[1].format())
        # unread fields only: the same verdict, or a located error, never another verdict
        path.write_text(write(steps, _unread_extra(rng, fmt)))
        same = _outcome(module, path, fmt)
        assert same[0] == "error" or same == base, (fmt, path.read_text())
        # mutations and garbage: a verdict or a located error
        data = _mutate(base_text.encode(), rng) if case % 4 else _garbage(rng)
        path.write_bytes(data)
        counts[_outcome(module, path, fmt)[0]] += 1
    # the mutations reach both outcomes (the fuzz is not all rejected, nor all accepted)
    assert counts["verdict"] and counts["error"], counts


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_fuzz_traces(fmt, tmp_path):
    _fuzz_traces(fmt, seed=13, cases=80, tmp_path=tmp_path)


@pytest.mark.deep
@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("fmt", list(FORMATS))
def test_fuzz_traces_deep(fmt, seed, tmp_path):
    _fuzz_traces(fmt, seed=seed, cases=800, tmp_path=tmp_path)


# ---------------------------------------------------------------- routes


ROUTE_ALPHABET = ["D", "A", "D6A", "N13", "x", "_", "7", ",", ",", ",", " ", ";", "\t", "-",
                  "\u0410", "\u00e9", "\x00", "(", '"', "99", "+3"]
ROUTE_ITEM = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|[+-]?[0-9]+")


def _fuzz_routes(seed: int, cases: int):
    rng = random.Random(seed)
    accepted = 0
    for _ in range(cases):
        route = "".join(rng.choice(ROUTE_ALPHABET) for _ in range(rng.randint(0, 12)))
        try:
            nodes = parse_route(route)
        except TraceError as e:
            assert e.file == "--route" and e.line == 1, e.format()
            assert 1 <= e.column <= len(route) + 1, (route, e.column)
            continue
        # accepted: exactly the comma-separated items, each a name or an integer
        items = [item.strip() for item in route.split(",")]
        assert all(ROUTE_ITEM.fullmatch(item) for item in items), route
        assert nodes == [int(i) if i.lstrip("+-").isdigit() else i for i in items], route
        accepted += 1
    assert accepted, "no route was accepted"


def test_fuzz_routes():
    _fuzz_routes(seed=13, cases=2000)


@pytest.mark.deep
def test_fuzz_routes_deep():
    _fuzz_routes(seed=7, cases=100_000)


# ---------------------------------------------------------------- scenarios


def _fuzz_scenarios(seed: int, cases: int, tmp_path: Path):
    rng = random.Random(seed)
    base = OFFICE.read_bytes()
    path = tmp_path / "s.yaml"
    outcomes = {"ok": 0, "error": 0}
    for _ in range(cases):
        path.write_bytes(_mutate(base, rng) if rng.random() < 0.9 else _garbage(rng))
        start = time.perf_counter()
        try:
            result = load_scenario(path, check_files=False)
            assert isinstance(result, Scenario)
            outcomes["ok"] += 1
        except ScenarioError as e:
            assert str(e).startswith(f"{path}: "), str(e)
            outcomes["error"] += 1
        assert time.perf_counter() - start < TIME_LIMIT
    assert outcomes["error"], outcomes


def test_fuzz_scenarios(tmp_path):
    _fuzz_scenarios(seed=13, cases=30, tmp_path=tmp_path)


@pytest.mark.deep
def test_fuzz_scenarios_deep(tmp_path):
    _fuzz_scenarios(seed=5, cases=1000, tmp_path=tmp_path)


@pytest.mark.parametrize("exact", [(), ("--exact",)])
def test_an_integer_too_large_for_a_float_is_located(tmp_path, exact):
    """Found by test_fuzz_formats' deep profile: a JSON time of 10**400 reached the
    monitor, whose float arithmetic overflowed (an internal error)."""
    from click.testing import CliRunner

    from rvspec.cli import main

    spec, trace = tmp_path / "s.rv", tmp_path / "t.jsonl"
    spec.write_text("property C = once[0s:2s] q or not p\n")
    trace.write_text('{"time": 1, "p": true, "q": true}\n'
                     '{"time": 1' + "0" * 400 + ', "p": true, "q": false}\n')
    r = CliRunner().invoke(main, ["check", str(spec), "--trace", str(trace), *exact])
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith(f"{trace}:2:2: error: 'time': 1000"), r.stderr
    assert "is too large for a number" in r.stderr
