"""The columnar fast path of ``rvspec check`` (rvspec/columnar.py) against the
exact line-by-line readers: the same report, or the same error, on CSV and
JSON Lines files written in several spellings, with anomalies injected (bad
values, NaN, blank lines, missing keys, nulls, quotes, CRLF, non-increasing
time, wrong arity, big integers, a byte-order mark), cut into blocks of a few
bytes up to the whole file so that every kind of block boundary happens.
"""

from __future__ import annotations

import json

import pytest
from hypothesis import given, note
from hypothesis import strategies as st
from strategies import Signature, traces

from rvspec import columnar
from rvspec.check import run_check
from rvspec.compile import load_spec_text
from rvspec.errors import TraceError
from rvspec.traces import Schema, read_trace

pytest.importorskip("pyarrow")

SIG = Signature(booleans=("p",), numbers=("x",), predicates={"at": (1, ("a", 3, "b"))})

SPEC = """
property A = historically[0:2] (p or x < 1)
property B = at(a) since[0.5s:1.5s] (x >= 0)
property C = once[1:3] at(3)
property D = not at(b) or previously p
property E = x + x * x < 6
"""


def jsonl_line(s, style):
    d = {"time": s["time"], "p": s["p"], "x": s["x"]}
    if style == "lists":
        d["at"] = sorted(s["at"], key=repr)
    elif style == "keys":
        for v in ("a", 3, "b"):
            d[f"at({v})"] = v in s["at"]
    else:  # ints where they are integral, absent keys for empty lists
        d["x"] = int(s["x"]) if s["x"] == int(s["x"]) else s["x"]
        if s["at"]:
            d["at"] = sorted(s["at"], key=repr)
    return json.dumps(d)


def csv_lines(trace, style):
    if style == "lists":
        yield "time,p,x,at"
        for s in trace:
            yield (f"{s['time']},{str(s['p']).lower()},{s['x']},"
                   + ";".join(str(v) for v in sorted(s["at"], key=repr)))
    else:
        yield "time,p,x,at(a),at(3),at(b)"
        for s in trace:
            yield (f"{s['time']},{int(s['p'])},{s['x']},"
                   + ",".join(str(v in s["at"]).lower() for v in ("a", 3, "b")))


ANOMALIES = [None, "blank", "nan", "bad_bool", "bad_number", "missing", "null", "quote",
             "crlf", "time_back", "arity", "big_int", "bom", "extra_object", "no_newline"]


def inject(lines, fmt, kind, at):
    i = 1 + at % (len(lines) - 1) if len(lines) > 1 else 0
    line = lines[i]
    if kind == "blank":
        lines.insert(i, "")
    elif kind == "nan":
        lines[i] = line.replace('"x": ', '"x": NaN, "_x": ') if fmt == "jsonl" else \
            _cell(line, 2, "nan")
    elif kind == "bad_bool":
        lines[i] = line.replace('"p": ', '"p": 2, "_p": ') if fmt == "jsonl" else \
            _cell(line, 1, "maybe")
    elif kind == "bad_number":
        lines[i] = line.replace('"x": ', '"x": "7", "_x": ') if fmt == "jsonl" else \
            _cell(line, 2, "seven")
    elif kind == "missing":
        lines[i] = line.replace('"p": ', '"_p": ') if fmt == "jsonl" else _cell(line, 1, "")
    elif kind == "null":
        lines[i] = line.replace('"x": ', '"x": null, "_x": ') if fmt == "jsonl" else \
            _cell(line, 2, "NULL")
    elif kind == "quote":
        lines[i] = line.replace('"x"', '"\\"x\\""') if fmt == "jsonl" else \
            _cell(line, 2, '"' + line.split(",")[2] + '"')
    elif kind == "time_back" and i > 1:
        lines[i] = line.replace('"time": ', '"time": -1, "_t": ') if fmt == "jsonl" else \
            _cell(line, 0, "-1")
    elif kind == "arity":
        lines[i] = line.replace('"p": ', '"at(a, b)": true, "p": ') if fmt == "jsonl" else \
            line
    elif kind == "big_int":
        lines[i] = line.replace('"x": ', '"x": 12345678901234567890, "_x": ') \
            if fmt == "jsonl" else line
    elif kind == "extra_object" and fmt == "jsonl":
        lines[i] = line + " " + line
    return lines


def _cell(line, k, text):
    cells = line.split(",")
    if k < len(cells):
        cells[k] = text
    return ",".join(cells)


def outcome(fn):
    try:
        r = fn()
    except TraceError as e:
        return ("error", e.format())
    return ("report", r.steps, [p.as_json() for p in r.properties])


@pytest.fixture(scope="module")
def module():
    return load_spec_text(SPEC, "cols.rv")


@given(traces(SIG, min_size=1, max_size=25), st.sampled_from(["jsonl", "csv"]),
       st.sampled_from(["lists", "keys", "sparse"]), st.sampled_from(ANOMALIES),
       st.integers(0, 1000), st.integers(1, 400))
def test_fast_path_equals_exact_reader(tmp_path_factory, module, trace, fmt, style, anomaly,
                                       at, block):
    lines = ([jsonl_line(s, style) for s in trace] if fmt == "jsonl"
             else list(csv_lines(trace, style)))
    lines = inject(lines, fmt, anomaly, at)
    eol = "\r\n" if anomaly == "crlf" else "\n"
    text = eol.join(lines) + ("" if anomaly == "no_newline" else eol)
    if anomaly == "bom":
        text = "\ufeff" + text
    path = tmp_path_factory.mktemp("t") / f"trace.{fmt}"
    path.write_text(text, encoding="utf-8", newline="")
    note(text)
    exact = outcome(lambda: run_check(module, read_trace(str(path), Schema.of_module(module)),
                                      str(path)))
    fast = outcome(lambda: columnar.check_file(module, str(path), fmt, str(path),
                                               block_bytes=block))
    assert fast == exact


def test_blocks_really_are_fast(tmp_path, module, monkeypatch):
    """A clean file is checked without the exact reader (so the tests above
    compare two different paths)."""
    path = tmp_path / "t.jsonl"
    path.write_text("".join(json.dumps({"time": i / 4, "p": True, "x": 0.5, "at": ["a"]}) + "\n"
                            for i in range(100)))
    calls = []
    monkeypatch.setattr(columnar._Checker, "_exact", lambda self, *a: calls.append(a))
    r = columnar.check_file(module, str(path), "jsonl", "t", block_bytes=300)
    assert r.steps == 100 and not calls


def test_not_applicable(module, tmp_path):
    quant = load_spec_text("property F = forall f. open(f) -> once open(f)", "f.rv")
    assert columnar.check_file(quant, "x.jsonl", "jsonl", "x") is None
    assert columnar.check_file(module, "-", "jsonl", "-") is None
    assert columnar.check_file(module, "x.log", "monpoly", "x") is None


def test_without_pyarrow_the_exact_reader_is_used(module, tmp_path, monkeypatch):
    from click.testing import CliRunner

    from rvspec.cli import main

    (tmp_path / "s.rv").write_text(SPEC)
    path = tmp_path / "t.csv"
    path.write_text("time,p,x,at\n0,true,0.5,a\n0.5,false,2,3\n1,true,2,b\n")
    outputs = []
    for fast in (True, False):
        monkeypatch.setattr(columnar, "available", lambda fast=fast: fast)
        assert (columnar.check_file(module, str(path), "csv", "t") is None) is not fast
        r = CliRunner().invoke(main, ["check", str(tmp_path / "s.rv"), "--trace", str(path)])
        outputs.append((r.exit_code, r.output))
    r = CliRunner().invoke(main, ["check", str(tmp_path / "s.rv"), "--trace", str(path), "--exact"])
    assert outputs[0] == outputs[1] == (r.exit_code, r.output)
    assert outputs[0][0] == 1 and "VIOLATED" in outputs[0][1]
