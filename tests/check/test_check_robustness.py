"""``rvspec check --robustness`` and ``--robustness-csv``: per property the least robustness,
where it was (step, trace line, time) and the final value, in text and JSON, the per-step CSV
(every value against the reference robustness), missions reported as without it, and bad
combinations refused with exit status 2."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from click.testing import CliRunner

from rvspec.cli import main
from rvspec.codegen.compile import analyse
from rvspec.semantics.robustness import robustness

ROOT = Path(__file__).resolve().parents[2]
SPEC = """property A = x > 1.5
property B = p since x < 0
property C = historically[0:2] x != 2
mission M = (p; not p)*
"""
ROWS = [{"time": 0.0, "x": 3.0, "p": True}, {"time": 0.5, "x": 2.0, "p": False},
        {"time": 1.0, "x": -1.0, "p": True}, {"time": 1.5, "x": 1.75, "p": True}]


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def files(tmp_path):
    spec = tmp_path / "s.rv"
    spec.write_text(SPEC)
    trace = tmp_path / "t.jsonl"
    trace.write_text("\n" + "".join(json.dumps(r) + "\n" for r in ROWS))
    return spec, trace


def test_text_json_and_csv(tmp_path):
    spec, trace = files(tmp_path)
    out = tmp_path / "rob.csv"
    r = cli("check", spec, "--trace", trace, "--robustness-csv", out)
    assert r.exit_code == 1, r.output  # A fails at step 2
    assert "A: VIOLATED at step 2, time 1" in r.output
    assert f"robustness: min -2.5 at step 2, time 1, {trace}:4; final 0.25" in r.output
    assert "M: dead, 1 round; died at step 3" in r.output
    want = {p.name: robustness(p.formula, [{k: v for k, v in s.items()} for s in ROWS])
            for p in analyse(SPEC).properties}
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert [row["step"] for row in rows] == ["0", "1", "2", "3"]
    assert [row["line"] for row in rows] == ["2", "3", "4", "5"]
    assert [float(row["time"]) for row in rows] == [0.0, 0.5, 1.0, 1.5]
    for name, values in want.items():
        assert [float(row[name]) for row in rows] == values, name
    r = cli("check", spec, "--trace", trace, "--robustness", "--format", "json")
    report = json.loads(r.output)
    by_name = {p["property"]: p for p in report["properties"]}
    assert by_name["A"]["robustness"] == {"min": -2.5, "min_step": 2, "min_line": 4,
                                          "min_time": 1.0, "final": 0.25}
    b = by_name["B"]["robustness"]
    assert b["min"] == min(want["B"]) and b["final"] == want["B"][-1]
    assert report["missions"][0]["mission"] == "M" and "robustness" not in report["missions"][0]
    # without --robustness, no robustness in the report
    r = cli("check", spec, "--trace", trace, "--format", "json")
    assert "robustness" not in r.output


def test_infinities_are_strings_in_json(tmp_path):
    spec = tmp_path / "s.rv"
    spec.write_text("property P = p\n")
    trace = tmp_path / "t.jsonl"
    trace.write_text('{"p": true}\n{"p": true}\n')
    r = cli("check", spec, "--trace", trace, "--robustness", "--format", "json")
    assert r.exit_code == 0
    rob = json.loads(r.output)["properties"][0]["robustness"]
    assert rob == {"min": "inf", "min_step": 0, "min_line": 1, "min_time": None, "final": "inf"}


def test_a_route(tmp_path):
    spec = tmp_path / "r.rv"
    spec.write_text("property P = visit(a) or once visit(b)\n")
    r = cli("check", spec, "--route", "b,c", "--robustness")
    assert r.exit_code == 0
    assert "robustness: min inf at step 0, node 1 of the route; final inf" in r.output


def test_refused_with_exit_status_2(tmp_path):
    spec, trace = files(tmp_path)
    r = cli("check", spec, "--trace", trace, "--robustness", "--jobs", "2")
    assert r.exit_code == 2 and "not with --jobs" in r.output
    fo = tmp_path / "fo.rv"
    fo.write_text("property P = forall X. at(X) implies once ready(X)\n")
    r = cli("check", fo, "--trace", trace, "--robustness")
    assert r.exit_code == 2 and f"{fo}:1:14" in r.output
    assert "quantifiers over every value" in r.output and "Traceback" not in r.output
    r = cli("check", spec, "--trace", trace, "--robustness-csv", tmp_path / "no" / "dir.csv")
    assert r.exit_code == 2 and "cannot write the robustness CSV" in r.output


def test_compile_robustness(tmp_path):
    spec, _ = files(tmp_path)
    r = cli("compile", spec, "-o", tmp_path / "gen", "--robustness")
    assert r.exit_code == 0
    source = (tmp_path / "gen" / "s_monitor.py").read_text()
    namespace: dict = {}
    exec(compile(source, "s_monitor.py", "exec"), namespace)
    mon = namespace["Monitor"]()
    mon.step(dict(ROWS[0]))
    assert mon.robustness("A") == 1.5 and mon.robustness("B") == -3.0
