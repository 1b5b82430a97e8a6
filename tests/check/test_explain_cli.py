"""rvspec check --all and --explain, end to end; the check's corners of bad input."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from rvspec.check.explain import spec_formulas
from rvspec.cli import main
from rvspec.codegen.compile import load_spec
from rvspec.semantics import reference
from rvspec.semantics.explain import check as check_proof


def cli(*args, input=None):
    return CliRunner().invoke(main, list(args), input=input)


SPEC = """\
property S = a since b
property W = once[0:3] b
property X = x < 5
property F = forall X. at(X) implies once seen(X)
"""


def rows():
    out = []
    for i in range(40):
        out.append({"time": i * 0.5, "a": i % 7 != 3, "b": i % 9 == 0, "x": i % 6,
                    "at": ["r1"] + (["r2"] if i % 13 == 5 else []), "seen": ["r1"]})
    return out


@pytest.fixture
def files(tmp_path):
    spec = tmp_path / "s.rv"
    spec.write_text(SPEC)
    trace = tmp_path / "t.jsonl"
    trace.write_text("".join(json.dumps(r) + "\n" for r in rows()))
    return spec, trace


def intervals(flags):
    """The intervals of False in a list of verdicts."""
    out, start = [], None
    for i, v in enumerate([*flags, True]):
        if not v and start is None:
            start = i
        elif v and start is not None:
            out.append((start, i - 1))
            start = None
    return out


@pytest.mark.parametrize("mode", [[], ["--exact"]])
def test_all_lists_every_interval_as_the_reference_says(files, mode):
    spec, trace = files
    r = cli("check", str(spec), "--trace", str(trace), "--all", "--format", "json", *mode)
    assert r.exit_code == 1, r.output
    out = json.loads(r.output)
    formulas, _ = spec_formulas(load_spec(spec))
    for p in out["properties"]:
        verdicts = reference.evaluate(formulas[p["property"]], rows())
        want = intervals(verdicts)
        assert [(v["from"], v["to"]) for v in p["violations"]] == want
        assert p["violating_steps"] == verdicts.count(False)
        assert all(v["lines"] == [v["from"] + 1, v["to"] + 1] and v["count"] == v["to"] -
                   v["from"] + 1 and v["times"] == [v["from"] * 0.5, v["to"] * 0.5]
                   for v in p["violations"])


def test_fast_and_exact_reports_agree_with_all(files):
    spec, trace = files
    fast = cli("check", str(spec), "--trace", str(trace), "--all", "--explain")
    exact = cli("check", str(spec), "--trace", str(trace), "--all", "--explain", "--exact")
    assert fast.output == exact.output and fast.exit_code == exact.exit_code == 1


def test_without_all_the_report_adds_the_count(files):
    spec, trace = files
    r = cli("check", str(spec), "--trace", str(trace))
    assert "X: VIOLATED at step 5, time 2.5, " in r.output
    assert "\n    6 violating steps\n" in r.output and "violated on" not in r.output


def test_explanations_check_against_the_trace(files):
    spec, trace = files
    r = cli("check", str(spec), "--trace", str(trace), "--all", "--explain", "--format", "json")
    out = json.loads(r.output)
    formulas, _ = spec_formulas(load_spec(spec))
    for p in out["properties"]:
        for v in p["violations"]:
            e = v["explanation"]
            assert (e["step"], e["value"], e["line"]) == (v["from"], False, v["from"] + 1)
            assert e["location"].startswith(f"{spec}:")
    # the bounded window cites exactly its 4 steps
    w = next(p for p in out["properties"] if p["property"] == "W")
    e = w["violations"][0]["explanation"]
    assert [c["step"] for c in e["children"]] == list(range(e["step"] - 3, e["step"] + 1))
    # forall names its witness
    f = next(p for p in out["properties"] if p["property"] == "F")
    assert f["violations"][0]["explanation"]["children"][0]["binding"] == {"X": "r2"}


def test_explain_on_stdin_is_the_same_as_on_the_file(files):
    spec, trace = files
    on_file = cli("check", str(spec), "--trace", str(trace), "--all", "--explain")
    on_stdin = cli("check", str(spec), "--trace", "-", "--all", "--explain",
                   input=trace.read_text())
    assert on_stdin.output == on_file.output.replace(str(trace), "<stdin>")


def test_the_producer_s_proofs_of_the_cli_pass_the_checker(files):
    from rvspec.codegen.explain import Explainer

    spec, _ = files
    formulas, text = spec_formulas(load_spec(spec))
    trace = [dict(r, at=frozenset(r["at"]), seen=frozenset(r["seen"])) for r in rows()]
    for f in formulas.values():
        verdicts = reference.evaluate(f, trace)
        for i in (k for k, v in enumerate(verdicts) if not v):
            check_proof(Explainer(f, trace[:i + 1], spec_text=text).prove(i), f, trace)


def test_undeclared_keys_are_ignored_unless_near_a_declared_one(tmp_path):
    spec = tmp_path / "d.rv"
    spec.write_text("input p: bool\ninput speed: number\nproperty P = p and speed < 3\n")
    trace = tmp_path / "t.jsonl"
    trace.write_text('{"p": true, "speed": 1, "battery": 0.9, "odom": 3}\n')
    for mode in ([], ["--exact"]):
        r = CliRunner().invoke(main, ["check", str(spec), "--trace",
                                       str(trace), *mode])
        assert r.exit_code == 0 and "P: holds" in r.stdout
        assert r.stderr.count("note:") == 1 and "battery, odom" in r.stderr
        strict = cli("check", str(spec), "--trace", str(trace), "--strict", *mode)
        assert strict.exit_code == 2 and "'battery' is not an input" in strict.output
    trace.write_text('{"p": true, "sped": 1, "speed": 2}\n')
    r = cli("check", str(spec), "--trace", str(trace))
    assert r.exit_code == 2 and "did you mean 'speed'?" in r.output and ":1:13:" in r.output


def test_deep_json_is_a_located_error_on_both_paths(tmp_path):
    spec = tmp_path / "p.rv"
    spec.write_text("property P = p\n")
    trace = tmp_path / "t.jsonl"
    trace.write_text('{"p": true}\n{"p": ' + "[" * 100_000 + "]" * 100_000 + "}\n")
    for mode in ([], ["--exact"]):
        r = cli("check", str(spec), "--trace", str(trace), *mode)
        assert r.exit_code == 2 and f"{trace}:2:" in r.output and "too deep" in r.output


def test_monpoly_event_that_is_not_a_name(tmp_path):
    spec = tmp_path / "p.rv"
    spec.write_text("property P = not once q(a)\n")
    log = tmp_path / "t.log"
    log.write_text("@1 1p\n@2 q(b)\n")
    r = cli("check", str(spec), "--trace", str(log), "--input-format", "monpoly")
    assert r.exit_code == 2 and f"{log}:1:4:" in r.output and "not an event name" in r.output


@pytest.mark.parametrize("suffix,text", [(".jsonl", b'{"p": true}\n{"p": "\xff"}\n'),
                                         (".csv", b"p\ntrue\n\xff\n")])
def test_non_utf8_is_placed_at_its_line_and_column(tmp_path, suffix, text):
    spec = tmp_path / "p.rv"
    spec.write_text("property P = p\n")
    trace = tmp_path / ("t" + suffix)
    trace.write_bytes(text)
    r = cli("check", str(spec), "--trace", str(trace))
    line = 2 if suffix == ".jsonl" else 3
    assert r.exit_code == 2 and f"{trace}:{line}:" in r.output and "0xff" in r.output


def test_all_and_explain_on_a_route(tmp_path):
    spec = tmp_path / "r.rv"
    spec.write_text("property NV = not once visit(B)\n")
    r = cli("check", str(spec), "--route", "A,B,C", "--all", "--explain")
    assert r.exit_code == 1
    assert "violated on steps 1-2, nodes 2-3 of the route (2 steps)" in r.output
    assert "visit(B) is true at step 1 (node 2 of the route): visit = {B}, args = (B)" \
        in r.output


def test_explain_a_mission_s_death(tmp_path):
    spec = tmp_path / "m.rv"
    spec.write_text("domain region = {A, B}\ninput inside(region), outside(region)\n"
                    "def reach(L) = (outside(L))*; inside(L)\nmission M = reach(A); reach(B)\n")
    trace = tmp_path / "m.jsonl"
    trace.write_text('{"inside": [], "outside": ["A", "B"]}\n{"inside": ["A"], "outside": ["B"]}\n'
                     '{"inside": [], "outside": ["A"]}\n')
    r = cli("check", str(spec), "--trace", str(trace), "--explain", "--format", "json")
    (m,) = json.loads(r.output)["missions"]
    proof = m["explanation"]
    assert (m["died_step"], proof["step"], proof["value"]) == (2, 2, False)
    assert [(c["formula"], c["values"]["args"]) for c in proof["children"]] == [
        ("outside(L)", ["B"]), ("inside(L)", ["B"])]
