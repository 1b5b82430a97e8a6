"""Trace readers: JSON Lines, CSV, MonPoly and DejaVu logs parsed to step
states, streamed lazily, and malformed input reported as located errors
(golden files tests/golden/traces_*.txt; regenerate with
RVSPEC_REGEN_GOLDEN=1, see tests/conftest.py)."""

from __future__ import annotations

import itertools
import sys

import pytest

from rvspec.errors import TraceError
from rvspec.traces import (
    Schema,
    event_value,
    guess_format,
    read_trace,
    route_trace,
    split_pred_key,
)

SCHEMA = Schema(booleans=frozenset({"p"}), numbers=frozenset({"x"}),
                predicates={"at": 1, "link": 2}, uses_time=True)


def read(tmp_path, name, text, schema=SCHEMA, fmt=None, monkeypatch=None):
    (tmp_path / name).write_text(text, encoding="utf-8")
    if monkeypatch is not None:
        monkeypatch.chdir(tmp_path)
        return list(read_trace(name, schema, fmt))
    return list(read_trace(str(tmp_path / name), schema, fmt))


# ---------------------------------------------------------------- formats


def test_jsonl(tmp_path):
    text = ('{"time": 0, "p": true, "x": 1.5, "at": ["a", 3], "link": [["a", "b"]]}\n'
            "\n"
            '{"time": 1, "p": false, "x": -2, "at(a)": true, "at(b)": false, "link(a, 2)": true}\n')
    steps = read(tmp_path, "t.jsonl", text)
    assert [ln for ln, _ in steps] == [1, 3]
    s0, s1 = (s for _, s in steps)
    assert s0 == {"time": 0, "p": True, "x": 1.5, "at": {"a", 3}, "link": {("a", "b")}}
    assert s1 == {"time": 1, "p": False, "x": -2, "at": {"a"}, "link": {("a", 2)}}


def test_csv(tmp_path):
    text = "time,p,x,at(a),at,link\n0,true,1.5,1,b;3,\n0.5,0,-2,false,,\n\n"
    steps = read(tmp_path, "t.csv", text)
    assert [ln for ln, _ in steps] == [2, 3]
    s0, s1 = (s for _, s in steps)
    assert s0["p"] is True and s0["x"] == 1.5 and s0["time"] == 0.0
    assert s0["at"] == {"a", "b", 3}
    assert s1 == {"time": 0.5, "p": False, "x": -2.0, "at": set(), "link": set()}


def test_monpoly(tmp_path):
    text = "# comment\n@0 p() at(a)(3) link(a,b)\n@1.5 at(\"x y\")\n"
    schema = Schema(booleans=frozenset({"p"}), predicates={"at": 1, "link": 2})
    steps = read(tmp_path, "t.log", text, schema)
    assert [ln for ln, _ in steps] == [2, 3]
    s0, s1 = (s for _, s in steps)
    assert s0 == {"p": True, "at": {"a", 3}, "link": {("a", "b")}, "time": 0.0}
    assert s1 == {"p": False, "at": {"x y"}, "time": 1.5}


def test_dejavu(tmp_path):
    text = "p\nat,a\nlink,a,7\n"
    schema = Schema(booleans=frozenset({"p"}), predicates={"at": 1, "link": 2})
    steps = [s for _, s in read(tmp_path, "t.dejavu", text, schema)]
    assert steps == [{"p": True}, {"p": False, "at": {"a"}}, {"p": False, "link": {("a", 7)}}]


def test_readers_stream_lazily(tmp_path):
    """Nothing past the steps consumed is parsed: an error late in the file
    does not stop the first steps."""
    text = '{"p": true}\n' * 3 + "not json\n"
    (tmp_path / "t.jsonl").write_text(text)
    it = read_trace(str(tmp_path / "t.jsonl"), SCHEMA)
    assert [ln for ln, _ in itertools.islice(it, 3)] == [1, 2, 3]
    with pytest.raises(TraceError, match="invalid JSON"):
        next(it)


def test_stdin_is_read_as_jsonl(monkeypatch):
    import io
    fake = io.TextIOWrapper(io.BytesIO(b'{"p": true}\n{"p": false}\n'))
    monkeypatch.setattr(sys, "stdin", fake)
    assert [s for _, s in read_trace("-", SCHEMA)] == [{"p": True}, {"p": False}]


def test_route_trace():
    assert list(route_trace("D, D1 ,A")) == [(1, {"visit": {"D"}}), (2, {"visit": {"D1"}}),
                                            (3, {"visit": {"A"}})]
    with pytest.raises(TraceError, match="route item 2 is empty"):
        list(route_trace("D,,A"))


@pytest.mark.parametrize("path, fmt", [("a.jsonl", "jsonl"), ("a.ndjson", "jsonl"),
                                       ("a.CSV", "csv"), ("a.log", "monpoly"),
                                       ("a.dejavu", "dejavu"), ("a.txt", "jsonl")])
def test_guess_format(path, fmt):
    assert guess_format(path) == fmt


def test_values_and_keys():
    assert event_value(" 12 ") == 12 and event_value("-3") == -3
    assert event_value("1.5") == "1.5" and event_value('"7"') == "7"
    assert split_pred_key("inside(eastway)") == ("inside", "eastway")
    assert split_pred_key("p(a, 2)") == ("p", ("a", 2))
    assert split_pred_key("no parens") is None


# ---------------------------------------------------------------- errors


TRACE_ERRORS = {
    # name: (file name, content, format or None, schema)
    "jsonl_bad_line": ("t.jsonl", '{"p": true, "x": 1}\n{"p": tru}\n', None, SCHEMA),
    "jsonl_not_object": ("t.jsonl", '{"p": true}\n\n[1, 2]\n', None, SCHEMA),
    "jsonl_pred_key_not_bool": ("t.jsonl", '{"p": true}\n{"at(a)": 1}\n', None, SCHEMA),
    "jsonl_pred_not_list": ("t.jsonl", '{"at": "a"}\n', None, SCHEMA),
    "jsonl_pred_arity": ("t.jsonl", '{"link": ["a"]}\n', None, SCHEMA),
    "csv_nan": ("t.csv", "time,p,x\n0,true,1\n1,true,nan\n", None, SCHEMA),
    "csv_cell_count": ("t.csv", "time,p,x\n0,true,1\n1,true\n", None, SCHEMA),
    "csv_bad_bool": ("t.csv", "time,p,x\n0,maybe,1\n", None, SCHEMA),
    "csv_bad_number": ("t.csv", "time,p,x\n0,true,fast\n", None, SCHEMA),
    "csv_missing_column": ("t.csv", "time,x\n0,1\n", None, SCHEMA),
    "monpoly_no_timestamp": ("t.log", "@0 p()\n  q()\n", None, Schema(frozenset({"p"}))),
    "monpoly_bad_timestamp": ("t.log", "@0 p()\n@x p()\n", None, Schema(frozenset({"p"}))),
    "monpoly_bad_event": ("t.log", "@0 p()\n@1 p() $$\n", None, Schema(frozenset({"p"}))),
    "dejavu_no_event_name": ("t.dejavu", "p\n,a\n", None, Schema(frozenset({"p"}))),
    "dejavu_bad_event_name": ("t.dejavu", "p\n9x,a\n", None, Schema(frozenset({"p"}))),
    "not_utf8": ("t.jsonl", None, None, SCHEMA),
    "no_such_file": ("missing.jsonl", False, None, SCHEMA),
}


@pytest.mark.parametrize("name", list(TRACE_ERRORS))
def test_trace_error_golden(name, golden, tmp_path, monkeypatch):
    fname, text, fmt, schema = TRACE_ERRORS[name]
    monkeypatch.chdir(tmp_path)
    if text is None:
        (tmp_path / fname).write_bytes(b'{"p": true}\n{"p": "\xff\xfe"}\n')
    elif text is not False:
        (tmp_path / fname).write_text(text, encoding="utf-8")
    with pytest.raises(TraceError) as e:
        list(read_trace(fname, schema, fmt))
    golden(f"traces_{name}", e.value.format())


def test_error_line_is_shown_for_stdin(monkeypatch):
    """Errors on stdin cannot re-read the file: the reader hands the line over
    (before the fix only line 1 was ever shown, from a one-line 'source')."""
    import io
    fake = io.TextIOWrapper(io.BytesIO(b'{"p": true}\n{"p": true}\n{"p": nope}\n'))
    monkeypatch.setattr(sys, "stdin", fake)
    with pytest.raises(TraceError) as e:
        list(read_trace("-", SCHEMA))
    assert e.value.format() == ('<stdin>:3:7: error: invalid JSON: Expecting value\n'
                                '    {"p": nope}\n'
                                '          ^')
