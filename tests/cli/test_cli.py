"""The command line: exit codes (0 hold, 1 violation, 2 bad input), --format
json, stdin, constant memory on a long stream, and no traceback on any bad
input (every bad-input case is run through the CLI)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from click.testing import CliRunner

from rvspec.cli import main, module_name

ROOT = Path(__file__).resolve().parents[2]
SAFETY = ROOT / "specs" / "safety.rv"
ROUTES = ROOT / "specs" / "routes.rv"


def cli(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


@pytest.fixture
def spec(tmp_path):
    path = tmp_path / "s.rv"
    path.write_text("property A = never p\nproperty B = x < 3 since q\n")
    return path


def jsonl(tmp_path, rows, name="t.jsonl"):
    path = tmp_path / name
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


OK_ROWS = [{"p": False, "q": True, "x": 5}, {"p": False, "q": False, "x": 1}]
BAD_ROWS = OK_ROWS + [{"p": True, "q": False, "x": 4}]


def test_exit_0_when_all_hold(spec, tmp_path):
    r = cli("check", spec, "--trace", jsonl(tmp_path, OK_ROWS))
    assert r.exit_code == 0, r.output
    assert "A: holds" in r.output and "B: holds" in r.output


def test_exit_1_on_violation(spec, tmp_path):
    r = cli("check", spec, "--trace", jsonl(tmp_path, BAD_ROWS))
    assert r.exit_code == 1
    assert "A: VIOLATED at step 2" in r.output and "B: VIOLATED at step 2" in r.output


def test_json_output(spec, tmp_path):
    trace = jsonl(tmp_path, BAD_ROWS)
    r = cli("check", spec, "--trace", trace, "--format", "json")
    assert r.exit_code == 1
    out = json.loads(r.output)
    assert out == {
        "trace": str(trace), "steps": 3, "ok": False,
        "properties": [
            {"property": "A", "location": f"{spec}:1:10", "holds": False, "step": 2,
             "time": None, "line": 3, "violating_steps": 1},
            {"property": "B", "location": f"{spec}:2:10", "holds": False, "step": 2,
             "time": None, "line": 3, "violating_steps": 1}],
        "missions": []}


def test_property_selection(spec, tmp_path):
    rows = [{"p": True, "q": True, "x": 0}]
    r = cli("check", spec, "--trace", jsonl(tmp_path, rows), "-p", "B", "--format", "json")
    assert r.exit_code == 0
    assert [p["property"] for p in json.loads(r.output)["properties"]] == ["B"]


def test_stdin(spec):
    text = "".join(json.dumps(r) + "\n" for r in BAD_ROWS)
    r = cli("check", spec, "--trace", "-", input=text)
    assert r.exit_code == 1
    assert r.output.startswith("<stdin>: 3 steps")


def test_csv_and_input_format(spec, tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("p,q,x\nfalse,true,5\ntrue,false,1\n")
    r = cli("check", spec, "--trace", path, "--input-format", "csv")
    assert r.exit_code == 1 and "A: VIOLATED at step 1" in r.output


def test_route():
    r = cli("check", ROUTES, "--route", "D,D1,N13,N15,D6A,A")
    assert r.exit_code == 1
    assert "ND: VIOLATED at step 5, node 6 of the route" in r.output
    r = cli("check", ROUTES, "--route", "D,D1,N13,N15,A")
    assert r.exit_code == 0


def test_compile_writes_a_module(tmp_path):
    r = cli("compile", SAFETY, "-o", tmp_path / "gen")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "gen" / "safety_monitor.py").exists()
    assert module_name("3-d.rv") == "spec_3_d_monitor"


# ---------------------------------------------------------------- bad input


BAD_SPECS = {
    "syntax": "property P = p and\n",
    "unbalanced": "property P = (p\n",
    "unknown_domain": "property P = forall X in Z. at(X)\n",
    "arity": "def d(X) = at(X)\nproperty P = d(a, b)\n",
    "bool_as_number": "def f = p and q\nproperty P = f + 1 > 0\n",
    "number_as_bool": "property P = x + 1\n",
    "recursion": "def a = a\nproperty P = a\n",
    "regex": "property P = p ; q\n",
    "duplicate": "property P = p\nproperty P = p\n",
    "mixed_units": "property P = once[1:2s] p\n",
    "empty_interval": "property P = once[3:1] p\n",
    "time_as_bool": "property P = time\n",
    "not_utf8": b"property P = \xff\n",
}

BAD_TRACES = {
    "missing_signal.jsonl": '{"p": true}\n',
    "nan.jsonl": '{"p": true, "x": NaN, "q": true}\n',
    "bad_line.jsonl": '{"p": true, "x": 1, "q": true}\n{oops\n',
    "nan.csv": "p,q,x\ntrue,true,nan\n",
    "cells.csv": "p,q,x\ntrue,true\n",
    "no_column.csv": "p,x\ntrue,1\n",
    "bad.log": "@0 p() q()\nq()\n",
    "bad.dejavu": "p\n,1\n",
    "not_object.jsonl": "[1]\n",
    "wrong_type.jsonl": '{"p": "true", "x": 1, "q": true}\n',
}


@pytest.mark.parametrize("name", list(BAD_SPECS))
def test_bad_spec_exit_2_without_traceback(name, tmp_path):
    path = tmp_path / f"{name}.rv"
    content = BAD_SPECS[name]
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    trace = jsonl(tmp_path, [{"p": True}])
    for args in (("check", path, "--trace", trace), ("compile", path, "-o", tmp_path)):
        r = cli(*args)
        assert r.exit_code == 2, (args, r.output)
        assert "Traceback" not in r.output and "internal error" not in r.output
        assert f"{path}:" in r.output and ": error: " in r.output


@pytest.mark.parametrize("name", list(BAD_TRACES))
def test_bad_trace_exit_2_without_traceback(name, spec, tmp_path):
    path = tmp_path / name
    path.write_text(BAD_TRACES[name])
    r = cli("check", spec, "--trace", path)
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and "internal error" not in r.output
    assert r.output.startswith(f"{path}:") and ": error: " in r.output


@pytest.mark.parametrize("args", [
    ("check", "{spec}"),  # neither --trace nor --route
    ("check", "{spec}", "--trace", "x", "--route", "A"),
    ("check", "{spec}", "--route", "A,,B"),
    ("check", "{spec}", "--trace", "{tmp}/does-not-exist.jsonl"),
    ("check", "{tmp}/no-such-spec.rv", "--route", "A"),
    ("check", "{spec}", "--trace", "{tmp}/ok.jsonl", "-p", "nope"),
])
def test_bad_usage_exit_2(args, spec, tmp_path):
    jsonl(tmp_path, OK_ROWS, "ok.jsonl")
    r = cli(*[a.format(spec=spec, tmp=tmp_path) for a in args])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output


def test_bad_input_through_a_real_process(tmp_path):
    """The same in a real process, stderr included (CliRunner mixes streams)."""
    spec = tmp_path / "s.rv"
    spec.write_text("property P = once[1:2s] p\n")
    r = subprocess.run([sys.executable, "-m", "rvspec.cli", "check", str(spec), "--route", "A"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr + r.stdout
    assert r.stderr.startswith(f"{spec}:1:18: error: an interval's bounds")
    r = subprocess.run([sys.executable, "-m", "rvspec.cli", "check", str(SAFETY), "--trace", "-"],
                       input='{"orientation": 90}\n{"orientation": "x"}\n',
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.startswith("<stdin>:2: error: signal 'orientation' must be a number")


# ---------------------------------------------------------------- constant memory


PRODUCER = textwrap.dedent("""
    import sys
    n = int(sys.argv[1])
    w = sys.stdout.write
    ok, hot = '{"p": false, "x": 0.25}\\n', '{"p": true, "x": 0.75}\\n'
    for i in range(n):
        w(hot if i % 7 == 0 else ok)
""")

MEASURE = textwrap.dedent("""
    import resource, subprocess, sys
    n, spec = sys.argv[1], sys.argv[2]
    prod = subprocess.Popen([sys.executable, "-c", sys.argv[3], n], stdout=subprocess.PIPE)
    chk = subprocess.run([sys.executable, "-m", "rvspec.cli", "check", spec, "--trace", "-",
                          "--format", "json"], stdin=prod.stdout, capture_output=True, text=True)
    prod.stdout.close()
    prod.wait()
    print(chk.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    print(chk.stdout)
""")


def _max_rss(n: int, spec: Path) -> tuple[int, int, dict]:
    out = subprocess.run([sys.executable, "-c", MEASURE, str(n), str(spec), PRODUCER],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    first, rest = out.stdout.split("\n", 1)
    rc, rss = map(int, first.split())
    return rc, rss, json.loads(rest)


def test_constant_memory_on_a_long_stdin_stream(tmp_path):
    spec = tmp_path / "m.rv"
    spec.write_text("property P = once[0:10] p or x > 0.5\nproperty Q = never (p and x < 0.5)\n")
    rc_small, rss_small, rep_small = _max_rss(10_000, spec)
    rc_big, rss_big, rep_big = _max_rss(1_000_000, spec)
    assert rc_small == rc_big == 0
    assert rep_big["steps"] == 1_000_000 and rep_big["ok"]
    # ru_maxrss is in KiB on Linux: 100x the steps may not cost 20 MiB more.
    assert rss_big - rss_small < 20 * 1024, (rss_small, rss_big)


def test_unwritable_output_is_an_input_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = cli("compile", SAFETY, "-o", blocker / "gen")
    assert r.exit_code == 2 and "cannot write the module" in r.output
    r = cli("simulate", ROOT / "scenarios" / "office.yaml", "--duration", "1", "--quiet",
            "--out", blocker / "out")
    assert r.exit_code == 2 and "cannot create the output directory" in r.output


def test_csv_with_a_byte_order_mark(tmp_path):
    trace = tmp_path / "t.csv"
    trace.write_bytes(b"\xef\xbb\xbforientation,inside(eastway),dangerously_close(obstacles)\n"
                      b"90,true,false\n")
    r = cli("check", SAFETY, "--trace", trace)
    assert r.exit_code == 0, r.output
