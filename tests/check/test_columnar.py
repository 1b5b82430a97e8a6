"""The columnar fast path of ``rvspec check`` (rvspec/check/columnar.py) against the
exact line-by-line readers: the same report, or the same error, on CSV and
JSON Lines files written in several spellings, with anomalies injected (bad
values, NaN, blank lines, missing keys, nulls, quotes, CRLF, non-increasing
time, wrong arity, big integers, a byte-order mark), cut into blocks of a few
bytes up to the whole file so that every kind of block boundary happens.
"""

from __future__ import annotations

import functools
import json
import re

import pytest
from hypothesis import given, note, settings
from hypothesis import strategies as st
from strategies import Signature, traces

from rvspec.check import columnar
from rvspec.check.run import run_check
from rvspec.check.traces import Schema, read_trace
from rvspec.codegen.compile import load_spec_text
from rvspec.errors import TraceError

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


# ---------------------------------------------------------------- JSON templates


def examples(fraction: float) -> int:
    """This fraction of the current hypothesis profile's examples (60 in CI, 2000 deep)."""
    return max(10, int(settings().max_examples * fraction))


# Mutations of one line of a regular JSON Lines file (every line json.dumps of the same
# keys in the same order, which the template reader reads), each something the template
# must not misread: a different order or spacing, values of another JSON type, numbers
# JSON does not allow (Python's float() does), keys and separators inside values, ...
TEMPLATE_MUTATIONS = [
    None,
    ("swap", None),  # the same keys in another order
    ("sub", ('"x": ', '"x":')), ("sub", ('"p": ', '"p" : ')), ("sub", ("}", " }")),
    ("sub", ('{"time"', ' {"time"')), ("sub", ('"x": ', '"x":  ')),
    ("value", ("x", "")), ("value", ("time", "")), ("value", ("p", "")), ("value", ("at", "")),
    ("value", ("x", "null")), ("value", ("x", "NaN")), ("value", ("x", "+1")),
    ("value", ("x", "01")), ("value", ("x", "1.")), ("value", ("x", ".5")),
    ("value", ("x", "1e2")), ("value", ("x", "-0")), ("value", ("x", "2E-1")),
    ("value", ("x", "12345678901234567890")), ("value", ("x", "1e400")),
    ("value", ("x", "true")), ("value", ("x", '"1"')), ("value", ("x", "[1]")),
    ("value", ("x", '{"p": 1, "x": 2}')), ("value", ("p", "1")), ("value", ("p", "True")),
    ("value", ("p", "null")), ("value", ("time", "-1")), ("value", ("time", '"soon"')),
    ("value", ("at", '["a", 3]')), ("value", ("at", '["a:b"]')), ("value", ("at", "[[\"a\"]]")),
    ("value", ("at", '["a", {"x": 1}]')), ("value", ("at", '[true]')), ("value", ("at", "[3.0]")),
    ("value", ("at", '"a"')), ("value", ("at", '["\\u0061"]')), ("value", ("at", '["c"]')),
    ("value", ("at", '[{"a": 1, "a": 2}]')), ("value", ("at", '["b", "b"]')),
    ("value", ("at", '[ "a" ,3 ]')), ("value", ("at", '["a"], "x": 5')),
    ("sub", ('"at": ', '"at(\tb)": true, "at": ')), ("value", ("at", '["a\tb"]')),
    ("dup", "x"), ("drop", "p"), ("extra", '"q": 1'), ("extra", '"at(b)": true'),
    ("extra", '"at(z, 2)": true'), ("truncate", None), ("two", None),
]


def mutate(line, kind):
    if kind is None:
        return line
    what, arg = kind
    d = json.loads(line)
    if what == "swap":
        keys = list(d)
        keys[1], keys[2] = keys[2], keys[1]
        return json.dumps({k: d[k] for k in keys})
    if what == "sub":
        return line.replace(arg[0], arg[1], 1)
    if what == "value":
        key, text = arg
        return line.replace(f'"{key}": {json.dumps(d[key])}', f'"{key}": {text}', 1)
    if what == "dup":
        return line[:-1] + f', "{arg}": {json.dumps(d[arg])}}}'
    if what == "drop":
        return json.dumps({k: v for k, v in d.items() if k != arg})
    if what == "extra":
        return line[:-1] + f", {arg}}}"
    if what == "truncate":
        return line[:-1]
    return line + " " + line  # two objects on one line


@settings(max_examples=examples(1 / 3))
@given(traces(SIG, min_size=2, max_size=25), st.sampled_from(TEMPLATE_MUTATIONS),
       st.integers(0, 1000), st.integers(40, 2000), st.booleans())
def test_template_reader_equals_exact_reader(tmp_path_factory, module, trace, mutation, at,
                                             block, ints):
    lines = []
    for s in trace:
        d = {"time": s["time"], "p": s["p"], "x": s["x"], "at": sorted(s["at"], key=repr)}
        if ints and d["x"] == int(d["x"]):
            d["x"] = int(d["x"])
        lines.append(json.dumps(d))
    i = at % len(lines)
    lines[i] = mutate(lines[i], mutation)
    path = tmp_path_factory.mktemp("t") / "trace.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    note(path.read_text())
    exact = outcome(lambda: run_check(module, read_trace(str(path), Schema.of_module(module)),
                                      str(path)))
    fast = outcome(lambda: columnar.check_file(module, str(path), "jsonl", str(path),
                                               block_bytes=block))
    assert fast == exact


def test_json_template():
    t = columnar.json_template('{"time": 1.5, "at": ["a", "b"], "p(x)": true}\n')
    assert t.keys == ["time", "at", "p(x)"]
    assert t.head == '{"time"'
    assert t.cells == [(" ", ', "at"', "time"), (" ", ', "p(x)"', "at"), (" ", "}", "p(x)")]
    assert t.after_quotes
    t = columnar.json_template('{"a":1,"b" : [2]}')
    assert (t.head, t.cells, t.after_quotes) == ('{"a"', [("", ',"b" ', "a"), (" ", "}", "b")],
                                                 False)
    # nested objects: a cell for each colon, at every depth; colons inside strings are not cut
    t = columnar.json_template('{"s": "1:2", "o": {"x": 1, "y": {"z": []}}, "n": null}\n')
    assert t.keys == ["s", "o", "n"]
    assert t.cells == [(" ", ', "o"', "s"), (None, ' {"x"', "o"), (" ", ', "y"', None),
                       (None, ' {"z"', None), (" ", '}}, "n"', None), (" ", "}", "n")]
    # a list holding an object: its value runs past a colon
    assert columnar.json_template('{"l": [{"a": 1}]}\n') is None
    for bad in ['{"a": 1, "a": 2}\n', '{"a\tb": 1}\n', '{"a": [1, "\x01"]}\n', '{"a:b": 1}\n', '{"a": "\\u0061"}\n', '[1]\n',
                '{"a": 1} \n', '{"a": 1', ' {"a": 1}\n', '{"a": 1,}\n', "{}\n",
                '{"o": {"a": 1, "a": 2}}\n', '{"o": {"a:b": 1}}\n']:
        assert columnar.json_template(bad) is None, bad


def _without_pyarrow_json(monkeypatch):
    """Fail the test if a block reaches pyarrow's JSON reader or the exact reader."""
    def fail(self, *a):
        raise AssertionError("left the template reader")
    monkeypatch.setattr(columnar._Checker, "_read_json", fail)
    monkeypatch.setattr(columnar._Checker, "_exact", fail)


def test_template_blocks_are_read_by_the_template(tmp_path, module, monkeypatch):
    path = tmp_path / "t.jsonl"
    path.write_text("".join(json.dumps({"time": i / 4, "p": i % 3 > 0, "x": i % 5 - 1.5,
                                        "at": ["a", 3][: i % 3]}) + "\n" for i in range(300)))
    want = run_check(module, read_trace(str(path), Schema.of_module(module)), "t")
    _without_pyarrow_json(monkeypatch)
    got = columnar.check_file(module, str(path), "jsonl", "t", block_bytes=1000)
    assert got.steps == 300
    assert [p.as_json() for p in got.properties] == [p.as_json() for p in want.properties]
    assert any(not p.holds for p in got.properties)


MULTI = """
property OPEN = not opened(f1, r) or once opened(f1, w)
property TWO = historically (not link(a, 2) or previously link(b, 3))
"""


@functools.cache
def multi_module():
    return load_spec_text(MULTI, "multi.rv")


@settings(max_examples=examples(1 / 4))
@given(st.lists(st.tuples(st.sets(st.sampled_from([("f1", "r"), ("f1", "w"), ("f2", "r")])),
                          st.sets(st.sampled_from([("a", 2), ("b", 3), ("a", "2")]))),
                min_size=1, max_size=20),
       st.sampled_from([None, '[["f1"]]', '[["f1", "r", 1]]', '["f1"]', '[["f1", 2.5]]',
                        '[["f1", true]]', '[["f1", null]]', '[["f1", "r"], []]']),
       st.integers(0, 100), st.integers(30, 600), st.sampled_from(["jsonl", "csv"]))
def test_multi_argument_predicates(tmp_path_factory, data, bad, at, block, fmt):
    """Predicates of two arguments: JSON lists of lists (the template reader decodes
    each distinct cell as the exact reader does), CSV columns ``p(a, b)``."""
    module = multi_module()
    if fmt == "jsonl":
        lines = [json.dumps({"opened": sorted(map(list, o)), "link": sorted(map(list, k),
                                                                            key=repr)})
                 for o, k in data]
        if bad is not None:
            i = at % len(lines)
            lines[i] = lines[i].replace('"opened": [', f'"opened": {bad[:-1]}, ', 1) \
                if bad != '[["f1", "r"], []]' else lines[i].replace(
                    '"opened": [', '"opened": [["f1", "r"], [], ', 1)
    else:
        cols = [("opened", ("f1", "r")), ("opened", ("f1", "w")), ("link", ("a", 2)),
                ("link", ("b", 3))]
        lines = ["opened(f1, r),opened(f1, w),link(a, 2),link(b, 3)"]
        lines += [",".join(str(v in (o if n == "opened" else k)).lower() for n, v in cols)
                  for o, k in data]
    path = tmp_path_factory.mktemp("m") / f"trace.{fmt}"
    path.write_text("\n".join(lines) + "\n")
    note(path.read_text())
    exact = outcome(lambda: run_check(module, read_trace(str(path), Schema.of_module(module)),
                                      str(path)))
    fast = outcome(lambda: columnar.check_file(module, str(path), fmt, str(path),
                                               block_bytes=block))
    assert fast == exact


def test_multi_argument_lists_take_the_fast_path(tmp_path, monkeypatch):
    module = multi_module()
    path = tmp_path / "t.jsonl"
    path.write_text("".join(json.dumps({"opened": [["f1", "r"]] if i == 7 else [["f2", "r"]],
                                        "link": [["a", 2], ["b", 3]]}) + "\n"
                            for i in range(50)))
    _without_pyarrow_json(monkeypatch)
    r = columnar.check_file(module, str(path), "jsonl", "t", block_bytes=400)
    assert [(p.name, p.step) for p in r.properties] == [("OPEN", 7), ("TWO", 0)]


def test_every_template_mutation(tmp_path, module):
    """Each mutation above, at the first line of a block and inside one."""
    base = [json.dumps({"time": i / 4, "p": i % 4 != 1, "x": [0.5, 2, -1.25][i % 3],
                        "at": [["a"], [3, "b"], []][i % 3]}) for i in range(12)]
    for mutation in TEMPLATE_MUTATIONS:
        for i in (0, 5):
            lines = list(base)
            lines[i] = mutate(lines[i], mutation)
            path = tmp_path / "trace.jsonl"
            path.write_text("\n".join(lines) + "\n", encoding="utf-8")
            exact = outcome(lambda path=path: run_check(
                module, read_trace(str(path), Schema.of_module(module)), str(path)))
            for block in (150, 1 << 20):
                fast = outcome(lambda path=path, block=block: columnar.check_file(
                    module, str(path), "jsonl", str(path), block_bytes=block))
                assert fast == exact, (mutation, i, block)


JSON_NUMBER = re.compile(r"-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?")


def _floats_are_json(texts):
    """columnar.floats_are_json over ``texts``, given only what Arrow's cast accepts
    (as in the reader), or None when the cast refuses one of them."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.compute as pc

    arr = pa.array(texts, pa.string())
    try:
        floats = pc.cast(arr, pa.float64()).to_pylist()
    except pa.ArrowInvalid:
        return None
    data = b"".join(t.encode() for t in texts)
    offsets = np.cumsum([0] + [len(t.encode()) for t in texts])
    return columnar.floats_are_json(np.frombuffer(data, dtype=np.uint8), offsets), floats


@settings(max_examples=examples(1))
@given(st.lists(st.text("0123456789-+.eEinfaxd ", max_size=7), min_size=1, max_size=4))
def test_floats_are_json_is_the_json_number_grammar(texts):
    """The fast check of the template reader (numbers Arrow accepts, narrowed to
    JSON's) accepts exactly JSON's numbers, and their floats are Python's."""
    json_ok = all(JSON_NUMBER.fullmatch(t) for t in texts)
    got = _floats_are_json(texts)
    if got is None:
        assert not json_ok  # every JSON number is one Arrow reads
        return
    ok, floats = got
    assert ok == json_ok
    if ok:
        assert floats == [float(json.loads(t)) for t in texts]


def test_floats_are_json_cases():
    for good in ["0", "-0", "10", "1.5", "-0.25e-3", "1E+05", "0e5", "123456789012345678901"]:
        assert _floats_are_json([good, "7"])[0], good
    for bad in ["01", "-01", "+1", ".5", "1.", "-.5", "1.e5", "inf", "nan", "Infinity", "00"]:
        got = _floats_are_json(["7", bad, "8"])
        assert got is None or not got[0], bad


@pytest.mark.parametrize("cell", ["[3.0]", "[2.5]", "[1e20]", "[12345678901234567890]", "[null]",
                                  '["3"]', "[3, 1]", "[true]", "[-9223372036854775809]"])
def test_number_lists(tmp_path, cell):
    """Predicate lists of numbers only (pyarrow types them numbers): floats, nulls
    and integers beyond int64 are errors of the exact reader, not values."""
    module = load_spec_text("property A = not at(3)\nproperty B = once at(1)", "n.rv")
    path = tmp_path / "t.jsonl"
    for first in ('{"at": [1]}', '{"at":[1]}'):  # with and without the template
        path.write_text(f'{first}\n{{"at": {cell}}}\n{{"at": []}}\n')
        exact = outcome(lambda: run_check(module, read_trace(str(path),
                                                             Schema.of_module(module)),
                                          str(path)))
        fast = outcome(lambda: columnar.check_file(module, str(path), "jsonl", str(path)))
        assert fast == exact, cell


@pytest.mark.parametrize("fmt,text", [("jsonl", '{"x": 1}\n\ufeff{"x": 2}\n{"x": 3}\n'),
                                      ("csv", "x\n1\n\ufeff2\n3\n")])
def test_a_byte_order_mark_inside_the_file(tmp_path, fmt, text):
    """pyarrow skips a byte-order mark at the start of what it parses: one that starts
    a block in the middle of the file is the exact reader's error, not skipped."""
    module = load_spec_text("property A = x < 5", "b.rv")
    path = tmp_path / f"t.{fmt}"
    path.write_text(text, encoding="utf-8")
    exact = outcome(lambda: run_check(module, read_trace(str(path), Schema.of_module(module)),
                                      str(path)))
    assert exact[0] == "error"
    for block in range(1, len(text.encode()) + 1):
        assert outcome(lambda block=block: columnar.check_file(
            module, str(path), fmt, str(path), block_bytes=block)) == exact


def test_template_keys_are_decoded_as_the_exact_reader_does(tmp_path, module):
    """A raw tab in a key is invalid JSON: on every line of a block, not one template."""
    path = tmp_path / "t.jsonl"
    path.write_text("".join('{"time": ' + str(i) + ', "p": true, "x": 0, "at(\tb)": true}\n'
                            for i in range(5)))
    exact = outcome(lambda: run_check(module, read_trace(str(path), Schema.of_module(module)),
                                      str(path)))
    assert exact[0] == "error"
    assert outcome(lambda: columnar.check_file(module, str(path), "jsonl", str(path))) == exact


# ---------------------------------------------------------------- keys no property reads

# Values of keys no property reads, as real logs have them: numbers, strings with colons
# and commas, nested objects, lists, null; and texts that are not JSON, or not JSON the
# exact reader reads (a raw tab or control character in a string, a key given twice in a
# nested object, a number of more than 4300 digits, NaN, which it reads), or that look
# like the template's separators.
UNREAD_VALUES = st.one_of(
    st.integers(-10**6, 10**6), st.floats(allow_nan=False, allow_infinity=False),
    st.booleans(), st.none(), st.text(st.sampled_from('ab:,{}[] é-"'), max_size=6),
    st.lists(st.integers(0, 9) | st.text(st.sampled_from("ab: "), max_size=2), max_size=3),
    st.fixed_dictionaries({"x": st.integers(0, 9), "y": st.text(st.sampled_from("a:"),
                                                               max_size=2)}))
UNREAD_TEXTS = ["01", "NaN", "-Infinity", '"a\tb"', '"a\x01b"', "[1,]", '{"a": 1, "a": 2}',
                '":a:b"', '[":", "b"]', '"a\x02"', '"a"', '"a":"', "[1, 2]",
                "[" * 3000 + "]" * 3000, "1" * 4400, "1." + "1" * 4400, '"x:y"', '": y"',
                '":"', "tru", "1 2", '{"a": {"b": 1}}', "-", "1e5", '"é"', "[]", "{}",
                '"a", "p": true', '1, "q": 2', '[{"a": 1}]', '"\\u0061"', " 3", "3 ", "-0",
                '"a"b"', '{"x": 1, "y": "a"}', '{"y": "a", "x": 1}']
UNREAD_KEYS = ["seq", "stamp", "pose", "tme", "at2"]  # "tme": one edit from "time"


@settings(max_examples=examples(1 / 2))
@given(traces(SIG, min_size=2, max_size=30),
       st.fixed_dictionaries({k: st.sampled_from(["same", "vary", "mixed"]) for k in
                              UNREAD_KEYS}),
       st.data(), st.sampled_from([None] + UNREAD_TEXTS), st.integers(0, 1000),
       st.integers(30, 3000), st.booleans(), st.sampled_from(["colons", "masked", "columns"]))
def test_unread_keys_equal_exact_reader(tmp_path_factory, module, trace, kinds, data, bad, at,
                                        block, declared, whole):
    """Lines with keys no property reads (present in every line, as loggers write them), one
    of their values now and then replaced by a text that is not what it seems: the fast
    path gives the exact reader's report or error, and the same typo warnings."""
    keys = [k for k, kind in kinds.items() if kind != "absent"]
    firsts = {k: data.draw(UNREAD_VALUES) for k in keys}
    lines = []
    for s in trace:
        d = {"time": s["time"], "p": s["p"]}
        for k in keys:
            if kinds[k] == "same":
                d[k] = firsts[k]
            elif kinds[k] == "vary":  # the same JSON type, other values
                d[k] = data.draw(st.from_type(type(firsts[k])) if isinstance(
                    firsts[k], (int, float, str)) and not isinstance(firsts[k], bool)
                    else st.just(firsts[k]))
            else:
                d[k] = data.draw(UNREAD_VALUES)
        d["x"], d["at"] = s["x"], sorted(s["at"], key=repr)
        lines.append(json.dumps(d, ensure_ascii=data.draw(st.booleans())))
    if bad is not None:
        i = at % len(lines)
        k = keys[at % len(keys)]
        d = json.loads(lines[i])
        lines[i] = lines[i].replace(f'"{k}": {json.dumps(d[k])}', f'"{k}": {bad}', 1)
    mod = declared_module() if declared else module
    path = tmp_path_factory.mktemp("t") / "trace.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    note(path.read_text()[:3000])
    warned = ([], [])
    exact = outcome(lambda: run_check(mod, read_trace(str(path), Schema.of_module(mod),
                                                      warn=warned[0].append), str(path)))
    fast = outcome(lambda: _check_whole(whole, mod, path, block, warned[1].append))
    assert fast == exact
    assert warned[1] == warned[0]


def _check_whole(whole: str, mod, path, block, warn=None):
    """check_file with the lines of many values no property reads checked whole and cut
    at their key's colons (``colons``), checked whole and parsed as cells between masked
    colons (``masked``), or checked column by column (``columns``)."""
    slots, cut = columnar._WHOLE_LINE_SLOTS, columnar._Checker._read_whole_lines
    if whole == "columns":
        columnar._WHOLE_LINE_SLOTS = 1000
    elif whole == "masked":
        columnar._Checker._read_whole_lines = lambda *a: None
    try:
        return columnar.check_file(mod, str(path), "jsonl", str(path), block_bytes=block,
                                   warn=warn)
    finally:
        columnar._WHOLE_LINE_SLOTS, columnar._Checker._read_whole_lines = slots, cut


UNREAD_FILLER = {"seq": 17, "stamp": "2026-12-22T10:00:01.200Z", "frame": "map",
                 "cov": [0.5, 0.0, -1], "pose": {"x": 1.5, "y": "a:b"}, "err": None,
                 "z": 0.0}


@settings(max_examples=examples(1 / 3))
@given(traces(SIG, min_size=2, max_size=25), st.sampled_from(TEMPLATE_MUTATIONS),
       st.integers(0, 1000), st.integers(200, 4000), st.booleans(),
       st.sampled_from(["colons", "masked"]))
def test_template_reader_with_unread_keys_equals_exact_reader(
        tmp_path_factory, module, trace, mutation, at, block, ints, whole):
    """The template mutations in lines that also carry values no property reads (enough
    for the lines to be checked whole): the read values cut at the colons are what the
    exact reader reads, or the block goes to it."""
    lines = []
    for s in trace:
        d = {"time": s["time"], "p": s["p"], "x": s["x"], "at": sorted(s["at"], key=repr)}
        if ints and d["x"] == int(d["x"]):
            d["x"] = int(d["x"])
        lines.append(json.dumps(dict(d, **UNREAD_FILLER)))
    i = at % len(lines)
    lines[i] = mutate(lines[i], mutation)
    path = tmp_path_factory.mktemp("t") / "trace.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    note(path.read_text())
    exact = outcome(lambda: run_check(module, read_trace(str(path), Schema.of_module(module)),
                                      str(path)))
    assert outcome(lambda: _check_whole(whole, module, path, block)) == exact


DECLARED = SPEC + """
input p: bool
input x: number
input at(thing)
domain thing = {a, 3, b}
input seq: number
input stamp: number
input tme: number
input at2(thing)
"""


@functools.cache
def declared_module():
    """SPEC with declared inputs: "pose" is not one (an error where it first appears), at2 a
    declared predicate no property reads (its values are checked against the domain)."""
    return load_spec_text(DECLARED, "declared.rv")


def test_unread_keys_take_the_fast_path(tmp_path, module, monkeypatch):
    """A log with many keys no property reads, colons in its strings, nested objects and
    lists: after the first block (where the keys are first seen) every block is read by
    the template reader, and the report is the exact reader's."""
    path = tmp_path / "t.jsonl"
    path.write_text("".join(json.dumps({
        "time": i / 4, "stamp": f"2026-12-22T10:{i // 60 % 60:02d}:{i % 60:02d}Z", "p": i % 3 > 0,
        "seq": i, "pose": {"x": i * 0.5, "y": -i, "frame": "map:odom"}, "x": i % 5 - 1.5,
        "cov": [i * 0.1, 0.0, -i], "mode": ["auto", "manual"][i % 2], "err": None,
        "at": ["a", 3][: i % 3]}) + "\n" for i in range(400)))
    want = run_check(module, read_trace(str(path), Schema.of_module(module)), "t")
    for whole in (True, False):  # the lines checked whole, and column by column
        if not whole:
            monkeypatch.setattr(columnar, "_WHOLE_LINE_SLOTS", 1000)
        wholes = []
        original = columnar._Checker._read_whole_lines
        def spy(self, *a, wholes=wholes, original=original):
            got = original(self, *a)
            wholes.append(got is not None)
            return got

        monkeypatch.setattr(columnar._Checker, "_read_whole_lines", spy)
        stats = columnar.Stats()
        got = columnar.check_file(module, str(path), "jsonl", "t", block_bytes=2000,
                                  stats=stats)
        assert [p.as_json() for p in got.properties] == [p.as_json() for p in want.properties]
        assert stats.blocks.get("exact reader", 0) == 0, stats.format()
        assert stats.steps["fast path, JSON template reader"] == 400, stats.format()
        assert (wholes and all(wholes)) if whole else not wholes


@settings(max_examples=examples(1 / 3))
@given(traces(SIG, min_size=1, max_size=25), st.sampled_from(["lists", "keys"]),
       st.lists(st.sampled_from(["seq", "tme", "pose", "q(a)", "note"]), unique=True,
                max_size=4),
       st.sampled_from([None, "bad_bool", "blank", "short"]), st.integers(0, 1000),
       st.integers(1, 400), st.booleans())
def test_csv_unread_columns_equal_exact_reader(tmp_path_factory, module, trace, style, extra,
                                               anomaly, at, block, declared):
    """CSV columns no property reads (plain ones, whatever their cells hold, and Boolean
    predicate columns, which the exact reader parses): the same report or error, and the
    same warnings."""
    lines = list(csv_lines(trace, style))
    cells = {"seq": lambda i: str(i), "tme": lambda i: "soon", "pose": lambda i: "1:2",
             "q(a)": lambda i: ["true", "false"][i % 2], "note": lambda i: ""}
    lines = [lines[0] + "".join("," + k for k in extra)] + [
        line + "".join("," + cells[k](i) for k in extra) for i, line in enumerate(lines[1:])]
    if anomaly and len(lines) > 1:
        i = 1 + at % (len(lines) - 1)
        if anomaly == "bad_bool" and "q(a)" in extra:
            lines[i] = _cell(lines[i], lines[0].split(",").index("q(a)"), "maybe")
        elif anomaly == "blank":
            lines[i] = "," * lines[0].count(",")
        elif anomaly == "short":
            lines[i] = lines[i].rsplit(",", 1)[0]
    mod = declared_module() if declared else module
    path = tmp_path_factory.mktemp("t") / "trace.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    note(path.read_text())
    warned = ([], [])
    exact = outcome(lambda: run_check(mod, read_trace(str(path), Schema.of_module(mod),
                                                      warn=warned[0].append), str(path)))
    fast = outcome(lambda: columnar.check_file(mod, str(path), "csv", str(path),
                                               block_bytes=block, warn=warned[1].append))
    assert fast == exact
    assert warned[1] == warned[0]


def test_stats_say_how_the_trace_was_read(tmp_path):
    """``rvspec check --stats``: blocks and lines by reader on stderr, and why a block went to
    the exact reader; the report and exit status are those without it."""
    from click.testing import CliRunner

    from rvspec.cli import main

    spec = tmp_path / "s.rv"
    spec.write_text("property A = never p\n")
    rows = [json.dumps({"p": False, "n": i}) for i in range(50)]
    rows[30] = json.dumps({"p": False, "n": "thirty", "m": [1, {"a": 2}]})
    trace = tmp_path / "t.jsonl"
    trace.write_text("\n".join(rows) + "\n")
    plain = CliRunner().invoke(main, ["check", str(spec), "--trace", str(trace)])
    r = CliRunner().invoke(main, ["check", str(spec), "--trace", str(trace), "--stats"])
    assert r.exit_code == plain.exit_code == 0
    assert r.stdout == plain.stdout
    assert r.stderr.startswith("read: ")
    assert "exact reader: 1 block, 50 lines" in r.stderr
    assert "to the exact reader for JSON pyarrow's reader refuses: 1 block" in r.stderr
    r = CliRunner().invoke(main, ["check", str(spec), "--trace", str(trace), "--stats", "--exact"])
    assert r.stderr == "read: the exact reader, line by line (50 steps)\n"


@pytest.mark.parametrize("value", ['[{"a": 1}]', '[[1, 2]]'])
def test_an_unhashable_value_of_a_declared_predicate_is_a_located_error(tmp_path, value):
    """A JSON object or list among a declared predicate's values is in no domain: the
    exact reader and the fast path report it at its line (not an internal error)."""
    mod = declared_module()
    path = tmp_path / "t.jsonl"
    path.write_text('{"time": 0.0, "p": false, "x": 1, "at": [], "at2": []}\n'
                    f'{{"time": 0.5, "p": false, "x": 1, "at": [], "at2": {value}}}\n')
    exact = outcome(lambda: run_check(mod, read_trace(str(path), Schema.of_module(mod)),
                                      str(path)))
    assert exact[0] == "error" and ":2: error:" in exact[1] and "not in the domain" in exact[1]
    assert outcome(lambda: columnar.check_file(mod, str(path), "jsonl", str(path))) == exact


@pytest.mark.parametrize("whole", ["colons", "masked", "columns"])
@pytest.mark.parametrize("text", ['"a\x01b"', '"a\x02b"', '"a:\x01"', '[1, "\x01"]'])
@pytest.mark.parametrize("colons", [True, False])
def test_a_raw_mask_byte_in_a_value_no_property_reads_is_an_error(tmp_path, module, whole,
                                                                   text, colons):
    """The control bytes the template reader masks colons with, raw in a string no property
    reads (which json refuses), with and without colons in other strings of the block: the
    exact reader's error at that line, whichever way the lines are checked."""
    filler = UNREAD_FILLER if colons else dict(UNREAD_FILLER, stamp="t", pose={"x": 1})
    lines = [json.dumps(dict({"time": i / 4, "p": True, "x": 0.5, "at": ["a"]}, **filler))
             for i in range(8)]
    lines[5] = lines[5].replace('"frame": "map"', f'"frame": {text}')
    path = tmp_path / "t.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    exact = outcome(lambda: run_check(module, read_trace(str(path), Schema.of_module(module)),
                                      str(path)))
    assert exact[0] == "error" and ":6:" in exact[1]
    assert outcome(lambda: _check_whole(whole, module, path, 10_000)) == exact
