"""Trace readers: JSON Lines, CSV, MonPoly and DejaVu logs parsed to step
states, streamed lazily, and malformed input reported as located errors
(golden files tests/golden/traces_*.txt; regenerate with
RVSPEC_REGEN_GOLDEN=1, see tests/conftest.py)."""

from __future__ import annotations

import itertools
import sys

import pytest

from rvspec.check.traces import (
    Schema,
    event_value,
    guess_format,
    read_trace,
    route_trace,
    split_pred_key,
)
from rvspec.errors import TraceError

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
    # issue 13: every bad input a located error, never a silent verdict
    "jsonl_value_in_a_list": ("t.jsonl", '{"at": [["a"]]}\n', None, SCHEMA),
    "jsonl_value_an_object": ("t.jsonl", '{"p": true}\n{"at": [{}]}\n', None, SCHEMA),
    "jsonl_value_a_bool": ("t.jsonl", '{"link": [["a", true]]}\n', None, SCHEMA),
    "jsonl_malformed_pred_key": ("t.jsonl", '{"p": true, "at(a": true}\n', None, SCHEMA),
    "jsonl_duplicate_key": ("t.jsonl", '{"p": true, "x": 1, "p": false}\n', None, SCHEMA),
    "jsonl_5000_digits": ("t.jsonl", '{"p": true, "x": ' + "7" * 5000 + "}\n", None, SCHEMA),
    "jsonl_deep_unread": ("t.jsonl", '{"p": true, "junk": ' + "[" * 100_000 + "]" * 100_000
                          + "}\n", None, SCHEMA),
    "jsonl_long_int_in_key": ("t.jsonl", '{"at(' + "1" * 5000 + ')": true}\n', None, SCHEMA),
    "csv_duplicate_column": ("t.csv", "time,p,x,p\n0,true,1,false\n", None, SCHEMA),
    "csv_duplicate_pred_column": ("t.csv", "time,p,x,at(a),at( a )\n0,1,1,1,0\n", None,
                                  SCHEMA),
    "csv_empty_file": ("t.csv", "", None, SCHEMA),
    "csv_blank_header": ("t.csv", "\n0,true,1\n", None, SCHEMA),
    "csv_unnamed_column": ("t.csv", "time,p,x,\n0,true,1,\n", None, SCHEMA),
    "csv_malformed_column": ("t.csv", "time,p,x,at(a\n0,true,1,1\n", None, SCHEMA),
    "csv_unquoted_comma_in_column": ("t.csv", "time,p,x,link(a, b)\n0,true,1,true\n", None,
                                     SCHEMA),
    "csv_open_quote": ("t.csv", 'time,p,x\n0,true,1\n1,"true,2\n2,true,3\n', None, SCHEMA),
    "monpoly_bare_boolean": ("t.log", "@0 p()\n@1e3 p\n", None, Schema(frozenset({"p"}))),
    "monpoly_empty_tuple": ("t.log", "@1 at()\n", None, SCHEMA),
    "monpoly_arity": ("t.log", "@1 link(a)\n", None, SCHEMA),
    "monpoly_boolean_with_argument": ("t.log", "@1 p(a)\n", None, SCHEMA),
    "monpoly_infinite_timestamp": ("t.log", "@inf p()\n", None, SCHEMA),
    "monpoly_timestamp_with_letters": ("t.log", "@1p p()\n", None, SCHEMA),
    "monpoly_unterminated_quote": ("t.log", '@1 at("a)\n@2 at(b)\n', None, SCHEMA),
    "monpoly_unclosed_tuple": ("t.log", "@1 at(a\n", None, SCHEMA),
    "monpoly_two_time_points": ("t.log", "@1 p() @2 p()\n", None, SCHEMA),
    "dejavu_no_argument": ("t.dejavu", "p\nat\n", None, SCHEMA),
    "dejavu_too_many_arguments": ("t.dejavu", "at,a,b\n", None, SCHEMA),
    "dejavu_boolean_with_argument": ("t.dejavu", "p,a\n", None, SCHEMA),
    "dejavu_empty_argument": ("t.dejavu", "link,a,\n", None, SCHEMA),
    "dejavu_open_quote": ("t.dejavu", 'at,"a\nat,b\nat,c\n', None, SCHEMA),
    "not_utf8_csv": ("t.csv", b"time,p,x\n0,true,1\n1,tr\xc3ue,1\n", None, SCHEMA),
    "not_utf8_monpoly": ("t.log", b"@0 at(a)\n@1 at(\xe9t\xe9)\n", None, SCHEMA),
}


@pytest.mark.parametrize("name", list(TRACE_ERRORS))
def test_trace_error_golden(name, golden, tmp_path, monkeypatch):
    fname, text, fmt, schema = TRACE_ERRORS[name]
    monkeypatch.chdir(tmp_path)
    if text is None:
        (tmp_path / fname).write_bytes(b'{"p": true}\n{"p": "\xff\xfe"}\n')
    elif isinstance(text, bytes):
        (tmp_path / fname).write_bytes(text)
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


# ---------------------------------------------------------------- issue 13: exact reading


def test_monpoly_reads_timestamps_and_strings_as_monpoly_does(tmp_path):
    """MonPoly's lexer takes '1e3' whole and converts it as a float (MFOTL.ts_of_string):
    time 1000, not time 1 and an event 'e3'. Quoted strings keep commas and digits."""
    text = '@1e3 p()\n@2.5E3 at("x,y") at(7) at("7")\n@3000.5 link(a,-3)(b,c)\n'
    steps = read(tmp_path, "t.log", text)
    assert [s["time"] for _, s in steps] == [1000.0, 2500.0, 3000.5]
    assert steps[0][1]["p"] is True
    assert steps[1][1]["at"] == {"x,y", 7, "7"} and steps[1][1]["p"] is False
    assert steps[2][1]["link"] == {("a", -3), ("b", "c")}


def test_csv_quotes_span_lines_when_closed(tmp_path):
    """A quoted CSV field may hold a newline (RFC 4180); only an open quote is an error."""
    steps = read(tmp_path, "t.csv", 'time,p,x,at\n0,true,1,"a;\nb"\n1,false,2,c\n')
    assert [ln for ln, _ in steps] == [3, 4]
    assert steps[0][1]["at"] == {"a", "b"}


def test_dejavu_quote_is_one_line(tmp_path):
    steps = read(tmp_path, "t.dejavu", 'at,"a,b"\np\n')
    assert [s for _, s in steps] == [{"p": False, "at": {"a,b"}}, {"p": True}]


def test_bad_byte_on_stdin_is_located(monkeypatch):
    import io
    fake = io.TextIOWrapper(io.BytesIO(b'{"p": true}\n{"p": tr\x80ue}\n'))
    monkeypatch.setattr(sys, "stdin", fake)
    with pytest.raises(TraceError) as e:
        list(read_trace("-", SCHEMA))
    assert e.value.format().startswith("<stdin>:2:9: error: the trace is not UTF-8 text: "
                                       "byte 0x80")


def test_long_lines_are_shown_as_a_window(tmp_path):
    """A located error in a megabyte line shows a window around the column, caret
    included, not the whole line."""
    text = '{"p": true, "pad": "' + "x" * 1_000_000 + '", "at": "a"}\n'
    with pytest.raises(TraceError) as e:
        read(tmp_path, "t.jsonl", text)
    shown = e.value.format().splitlines()
    assert shown[0].startswith("t.jsonl:1:".replace("t.jsonl", str(tmp_path / "t.jsonl")))
    assert len(shown[1]) < 200 and shown[1].lstrip().startswith("...")
    caret = shown[2].index("^")
    assert shown[1][caret:caret + 4] == '"at"'


def _warnings(tmp_path, name, text, schema=SCHEMA):
    got = []
    (tmp_path / name).write_text(text, encoding="utf-8")
    steps = list(read_trace(str(tmp_path / name), schema, warn=got.append))
    return steps, [w.replace(str(tmp_path) + "/", "") for w in got]


@pytest.mark.parametrize("name, text, key, near, place", [
    ("t.jsonl", '{"p": true, "tme": 0}\n{"p": true, "tme": 1}\n', "tme", "time", "1:13"),
    ("t.jsonl", '{"p": true, "at(a)": true, "link(a, b)": false, "lnik(a, b)": true}\n',
     "lnik", "link", "1:49"),
    ("t.csv", "time,p,x,att\n0,true,1,a\n1,true,2,b\n", "att", "at", None),
    ("t.log", "@0 p() lnk(a,b)\n@1 lnk(a,b)\n", "lnk", "link", "1:8"),
    ("t.dejavu", "p\nlinkk,a,b\nlinkk,a,b\n", "linkk", "link", "2:1"),
])
def test_misspelt_keys_warn_once(tmp_path, name, text, key, near, place):
    """A key no property reads, near one that is read, is a warning (once per key);
    'att' is 1 edit from 'at', but two-letter names are too short to suggest."""
    _, got = _warnings(tmp_path, name, text)
    if key == "att":
        assert got == []
        return
    assert got == [f"trace key {key!r} ({name}:{place}) is read by no property; "
                   f"did you mean {near!r}?"]


def test_unread_keys_far_from_every_name_are_silent(tmp_path):
    _, got = _warnings(tmp_path, "t.jsonl", '{"p": true, "battery": 3, "comment": "x"}\n')
    assert got == []


def test_unread_keys_are_remembered_in_bounded_memory(tmp_path):
    from rvspec.check.traces import MAX_UNREAD_KEYS
    text = "".join(f'{{"p": true, "k{i}": 1}}\n' for i in range(3 * MAX_UNREAD_KEYS))
    (tmp_path / "t.jsonl").write_text(text)
    reader = read_trace(str(tmp_path / "t.jsonl"), SCHEMA)
    assert sum(1 for _ in reader) == 3 * MAX_UNREAD_KEYS


def test_edit_distance_and_closest_name():
    from rvspec.check.traces import closest_name, edit_distance
    assert edit_distance("dangerously_clsoe", "dangerously_close", 2) == 1  # a swap
    assert edit_distance("vsit", "visit", 2) == 1
    assert edit_distance("abc", "abcdef", 2) == 3  # over the limit: limit + 1
    assert closest_name("vist", ["visit", "inside"]) == "visit"
    assert closest_name("q", ["p"]) is None
    assert closest_name("orientatoin", ["orientation", "time"]) == "orientation"


ROUTE_ERRORS = {
    "semicolons": "D;D6A;A",
    "spaces": "D D6A A",
    "empty_item": "D,,A",
    "trailing_comma": "D,A,",
    "cyrillic": "D,D1,N13,N15,D6\u0410,A",
    "not_a_name": "D,6-A",
    "digit_first": "D,1A",
}


@pytest.mark.parametrize("name", list(ROUTE_ERRORS))
def test_route_error_golden(name, golden):
    with pytest.raises(TraceError) as e:
        list(route_trace(ROUTE_ERRORS[name]))
    golden(f"traces_route_{name}", e.value.format())


def test_route_values():
    from rvspec.check.traces import parse_route
    assert parse_route(" D , D1,7 ,N_2") == ["D", "D1", 7, "N_2"]
