"""Trace readers: a file (or stdin) -> a stream of (line number, step state).

Each reader is a generator, so a trace of any length is read in constant
memory. A step state is what ``Monitor.step`` takes: Boolean and numeric
signals by name, and each predicate's name mapped to the frozenset of values
it holds for (tuples for more than one argument). Readers are told what the
spec reads (``Schema``) so that untyped formats (CSV, event logs) are parsed
to the right types and a missing column is reported before the first step.

Formats:
- ``jsonl``: one JSON object per line. Predicates as lists (``"inside":
  ["eastway"]``, ``"open": [["f1", "r"]]``) or as Boolean keys written
  ``"inside(eastway)": true``.
- ``csv``: a header row of signal names; Boolean cells are true/false (or
  1/0); a predicate is a column ``name(arg, ...)`` of Booleans, or a column
  ``name`` of values separated by ``;``.
- ``monpoly``: MonPoly's ``@ts e1(a,b) e2(c)(d)`` lines, one time point each.
- ``dejavu``: DejaVu's CSV, one event ``name,arg1,arg2`` per line and step.
In event logs an event that does not occur is false, and an integer-looking
value is an integer, anything else a string.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from .errors import TraceError

FORMATS = ("jsonl", "csv", "monpoly", "dejavu")


@dataclass(frozen=True)
class Schema:
    """What a spec reads from each step."""

    booleans: frozenset[str] = frozenset()
    numbers: frozenset[str] = frozenset()
    predicates: dict[str, int] = field(default_factory=dict)  # name -> arity
    uses_time: bool = False

    @classmethod
    def of_module(cls, module) -> Schema:
        return cls(frozenset(module.BOOLEAN_SIGNALS), frozenset(module.NUMERIC_SIGNALS),
                   dict(module.PREDICATES), bool(module.USES_TIME))


def guess_format(path: str) -> str:
    suffix = Path(path).suffix.lower()
    return {".jsonl": "jsonl", ".ndjson": "jsonl", ".json": "jsonl", ".csv": "csv",
            ".log": "monpoly", ".monpoly": "monpoly", ".dejavu": "dejavu"}.get(suffix, "jsonl")


def open_trace(path: str):
    """A text stream for ``path`` ('-' is stdin)."""
    if path == "-":
        return io.TextIOWrapper(sys.stdin.buffer, encoding="utf-8-sig", errors="replace")
    try:
        # utf-8-sig: a byte-order mark (as spreadsheets write) is not part of the header
        return open(path, encoding="utf-8-sig", newline="")
    except OSError as e:
        raise TraceError(f"cannot read trace: {e.strerror}", path) from None


def read_trace(path: str, schema: Schema, fmt: str | None = None
               ) -> Iterator[tuple[int, dict]]:
    """Stream (line number, state) pairs from a trace file."""
    fmt = fmt or ("jsonl" if path == "-" else guess_format(path))
    name = "<stdin>" if path == "-" else path
    stream = open_trace(path)
    reader = {"jsonl": _jsonl, "csv": _csv, "monpoly": _monpoly, "dejavu": _dejavu}[fmt]
    try:
        for lineno, state in reader(stream, name, schema):
            check_arity(state, schema, name, lineno)
            yield lineno, state
    except UnicodeDecodeError as e:
        raise TraceError(f"the trace is not UTF-8 text ({e.reason})", name) from None
    finally:
        if stream is not sys.stdin:
            stream.close()


def read_lines(lines, name: str, schema: Schema, fmt: str) -> Iterator[tuple[int, dict]]:
    """The exact reader of ``fmt`` over any iterable of text lines (a hook for
    the fast path, rvspec/columnar.py, which re-reads a block of a file here)."""
    reader = {"jsonl": _jsonl, "csv": _csv, "monpoly": _monpoly, "dejavu": _dejavu}[fmt]
    for lineno, state in reader(lines, name, schema):
        check_arity(state, schema, name, lineno)
        yield lineno, state


def route_trace(route: str) -> Iterator[tuple[int, dict]]:
    """``N1,N2,...`` -> one step ``{"visit": {Ni}}`` per node."""
    nodes = [n.strip() for n in route.split(",")]
    for i, node in enumerate(nodes):
        if not node:
            raise TraceError(f"route has an empty node name at position {i + 1}", "--route")
        yield i + 1, {"visit": frozenset({node})}


def check_arity(state: dict, schema: Schema, name: str, lineno: int) -> None:
    """Every value of a predicate the spec reads has the spec's arity."""
    for pname, arity in schema.predicates.items():
        values = state.get(pname)
        if not values or not isinstance(values, (set, frozenset)):
            continue
        for v in values:
            got = len(v) if isinstance(v, tuple) else 1
            if got != arity:
                raise TraceError(f"predicate '{pname}' takes {arity} argument"
                                 f"{'' if arity == 1 else 's'}, but the trace gives it {v!r}",
                                 name, lineno)


# ------------------------------------------------------------------ values


_INT = re.compile(r"[+-]?\d+\Z")


def event_value(text: str):
    """An event log's argument: an int if it looks like one, else the text."""
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        return text[1:-1]
    return int(text) if _INT.match(text) else text


def _json_value(v):
    return tuple(_json_value(x) for x in v) if isinstance(v, list) else v


_PRED_KEY = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*\((.*)\)\s*\Z")


def split_pred_key(key: str):
    """``inside(eastway)`` -> ("inside", "eastway"); ``p(a, 2)`` -> ("p", ("a", 2))."""
    m = _PRED_KEY.match(key)
    if not m:
        return None
    args = tuple(event_value(a) for a in m.group(2).split(",")) if m.group(2).strip() else ()
    return m.group(1), (args[0] if len(args) == 1 else args)


# ------------------------------------------------------------------ JSON Lines


def _jsonl(stream, name: str, schema: Schema):
    for lineno, line in enumerate(stream, 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as e:
            raise TraceError(f"invalid JSON: {e.msg}", name, lineno, e.colno,
                             line_text=line) from None
        if not isinstance(obj, dict):
            raise TraceError(f"each line must be a JSON object, got {type(obj).__name__}",
                             name, lineno, 1, line_text=line)
        state: dict = {}
        for key, value in obj.items():
            pred = split_pred_key(key) if "(" in key else None
            if pred is not None:
                pname, arg = pred
                if not isinstance(value, bool):
                    raise TraceError(f"'{key}' must be true or false, got {value!r}",
                                     name, lineno, _col(line, key), line_text=line)
                current = state.setdefault(pname, set())
                if not isinstance(current, set):
                    raise TraceError(f"predicate '{pname}' is given twice", name, lineno,
                                     _col(line, key), line_text=line)
                if value:
                    current.add(arg)
            elif key in schema.predicates:
                if not isinstance(value, list):
                    raise TraceError(f"predicate '{key}' must be a list of the values it "
                                     f"holds for, got {value!r}", name, lineno,
                                     _col(line, key), line_text=line)
                state.setdefault(key, set()).update(_json_value(v) for v in value)
            else:
                state[key] = value
        yield lineno, state


def _col(line: str, key: str) -> int:
    i = line.find(json.dumps(key))
    return i + 1 if i >= 0 else 1


# ------------------------------------------------------------------ CSV


def _parse_bool(text: str):
    t = text.strip().lower()
    if t in ("true", "1", "t", "yes"):
        return True
    if t in ("false", "0", "f", "no"):
        return False
    raise ValueError


def _csv(stream, name: str, schema: Schema):
    reader = csv.reader(stream)
    try:
        header = next(reader)
    except StopIteration:
        return
    except csv.Error as e:
        raise TraceError(f"malformed CSV: {e}", name, 1) from None
    header = [h.strip() for h in header]
    columns = []  # (index, kind, signal/pred name, pred value)
    for i, h in enumerate(header):
        pred = split_pred_key(h) if "(" in h else None
        if pred is not None:
            columns.append((i, "pred_bool", pred[0], pred[1]))
        elif h in schema.predicates:
            columns.append((i, "pred_list", h, None))
        elif h in schema.booleans:
            columns.append((i, "bool", h, None))
        elif h in schema.numbers or h == "time":
            columns.append((i, "num", h, None))
        else:
            columns.append((i, "other", h, None))
    present = set(header)
    for needed in sorted(schema.booleans | schema.numbers | ({"time"} if schema.uses_time
                                                            else set())):
        if needed not in present:
            raise TraceError(f"the CSV header has no column '{needed}', which the spec reads",
                             name, 1, 1)
    for lineno, row in _csv_rows(reader, name):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise TraceError(f"expected {len(header)} cells as in the header, got {len(row)}",
                             name, lineno, 1)
        state: dict = {}
        for i, kind, key, arg in columns:
            cell = row[i]
            col = _cell_col(row, i)
            try:
                if kind == "bool":
                    state[key] = _parse_bool(cell)
                elif kind == "num":
                    value = float(cell)
                    if math.isnan(value):
                        raise TraceError(f"'{key}' is NaN", name, lineno, col)
                    state[key] = value
                elif kind == "pred_bool":
                    s = state.setdefault(key, set())
                    if _parse_bool(cell):
                        s.add(arg)
                elif kind == "pred_list":
                    s = state.setdefault(key, set())
                    s.update(event_value(v) for v in cell.split(";") if v.strip())
                else:
                    state[key] = cell
            except ValueError:
                what = "true or false" if kind in ("bool", "pred_bool") else "a number"
                raise TraceError(f"column '{header[i]}' must be {what}, got {cell!r}",
                                 name, lineno, col) from None
        yield lineno, state


def _csv_rows(reader, name: str):
    """(line number, row) from a csv reader, its errors as TraceErrors."""
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            raise TraceError(f"malformed CSV: {e}", name, reader.line_num) from None
        yield reader.line_num, row


def _cell_col(row, i) -> int:
    return sum(len(c) + 1 for c in row[:i]) + 1


# ------------------------------------------------------------------ event logs


_MONPOLY_EVENT = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*((?:\([^()]*\)\s*)*)")
_TUPLE = re.compile(r"\(([^()]*)\)")


def _events_state(events: dict[str, set], schema: Schema) -> dict:
    state: dict = {}
    for b in schema.booleans:
        state[b] = b in events
    for pname, values in events.items():
        if pname in schema.booleans:
            continue
        state[pname] = values
    return state


def _monpoly(stream, name: str, schema: Schema):
    for lineno, line in enumerate(stream, 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        col0 = line.index(text[0]) + 1
        if not text.startswith("@"):
            raise TraceError("a MonPoly line starts with @timestamp", name, lineno, col0,
                             line_text=line)
        m = re.match(r"@\s*([0-9]+(?:\.[0-9]+)?)", text)
        if not m:
            raise TraceError("expected a timestamp after '@'", name, lineno, col0 + 1,
                             line_text=line)
        ts = float(m.group(1))
        pos = m.end()
        events: dict[str, set] = {}
        while pos < len(text):
            if text[pos:].strip() == "" or text[pos:].lstrip().startswith("#"):
                break
            em = _MONPOLY_EVENT.match(text, pos)
            if not em or em.end() == pos:
                raise TraceError("expected an event such as p(a,b)", name, lineno,
                                 col0 + pos + (len(text[pos:]) - len(text[pos:].lstrip())),
                                 line_text=line)
            pname, tuples = em.group(1), em.group(2)
            values = events.setdefault(pname, set())
            for t in _TUPLE.findall(tuples):
                args = tuple(event_value(a) for a in t.split(",")) if t.strip() else ()
                if len(args) == 1:
                    values.add(args[0])
                elif args:
                    values.add(args)
            pos = em.end()
        state = _events_state(events, schema)
        state["time"] = ts
        yield lineno, state


def _dejavu(stream, name: str, schema: Schema):
    for lineno, row in _csv_rows(csv.reader(stream), name):
        if not row or not row[0].strip():
            if row and any(c.strip() for c in row):
                raise TraceError("an event line starts with the event's name", name, lineno, 1)
            continue
        pname = row[0].strip()
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", pname):
            raise TraceError(f"invalid event name {pname!r}", name, lineno, 1)
        args = tuple(event_value(a) for a in row[1:])
        events = {pname: set()}
        if len(args) == 1:
            events[pname].add(args[0])
        elif args:
            events[pname].add(args)
        yield lineno, _events_state(events, schema)
