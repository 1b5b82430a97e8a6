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

Every reader is exact: anything it cannot read as the spec means it (a byte
that is not UTF-8, a key given twice, a value of the wrong shape for its
predicate, an event without the arguments its predicate takes) is a
``TraceError`` at its line and column, never a guess. Keys the spec does not
read are passed through; ``read_trace(..., warn=...)`` reports, once per key,
those within a small edit distance of a name the spec does read.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import sys
import unicodedata
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from rvspec.errors import TraceError, did_you_mean, short_repr

FORMATS = ("jsonl", "csv", "monpoly", "dejavu")

# Python refuses to convert longer digit strings to int (sys.get_int_max_str_digits); an
# integer value this long is an error rather than an internal one.
MAX_INT_DIGITS = 4300
# Distinct unread keys remembered per trace (for the "did you mean" warnings): a trace with
# a fresh key on every line must not grow memory without bound.
MAX_UNREAD_KEYS = 1000
# Characters per trace line: a longer one is an error, not an unbounded read.
MAX_LINE = 16 * 1024 * 1024


@dataclass(frozen=True)
class Schema:
    """What a spec reads from each step."""

    booleans: frozenset[str] = frozenset()
    numbers: frozenset[str] = frozenset()
    predicates: dict[str, int] = field(default_factory=dict)  # name -> arity
    uses_time: bool = False
    declared: frozenset[str] | None = None  # the declared inputs; None: the spec declares none
    # With declared inputs: refuse every undeclared key (True), or only those near a
    # declared name, likely typos (False; the others are ignored and named in a note).
    strict: bool = False

    @classmethod
    def of_module(cls, module, strict: bool = False) -> Schema:
        declared = getattr(module, "DECLARED_INPUTS", None)
        return cls(frozenset(module.BOOLEAN_SIGNALS), frozenset(module.NUMERIC_SIGNALS),
                   dict(module.PREDICATES), bool(module.USES_TIME),
                   None if declared is None else frozenset(declared), strict)

    def read_names(self) -> frozenset[str]:
        """Every trace key the check reads (``time`` always: reports give it)."""
        return self.booleans | self.numbers | frozenset(self.predicates) | {"time"}


def guess_format(path: str) -> str:
    suffix = Path(path).suffix.lower()
    return {".jsonl": "jsonl", ".ndjson": "jsonl", ".json": "jsonl", ".csv": "csv",
            ".log": "monpoly", ".monpoly": "monpoly", ".dejavu": "dejavu"}.get(suffix, "jsonl")


def open_trace(path: str):
    """A text stream for ``path`` ('-' is stdin). Undecodable bytes are kept as lone
    surrogates (``surrogateescape``) so that ``read_trace`` can place them."""
    if path == "-":
        return io.TextIOWrapper(sys.stdin.buffer, encoding="utf-8-sig",
                                errors="surrogateescape", newline="")
    try:
        # utf-8-sig: a byte-order mark (as spreadsheets write) is not part of the header
        return open(path, encoding="utf-8-sig", errors="surrogateescape", newline="")
    except OSError as e:
        raise TraceError(f"cannot read trace: {e.strerror}", path) from None


def read_trace(path: str, schema: Schema, fmt: str | None = None,
               warn: Callable[[str], None] | None = None,
               display_name: str | None = None,
               ignored: set | None = None) -> Iterator[tuple[int, dict]]:
    """Stream (line number, state) pairs from a trace file.

    ``warn``, if given, receives one message per trace key that no property reads and
    that is within a small edit distance of a name that is read (a likely typo).
    ``display_name`` names the trace in errors (a copy of stdin: "<stdin>"); ``ignored``
    receives the undeclared keys that were ignored (``UnreadKeys``)."""
    fmt = fmt or ("jsonl" if path == "-" else guess_format(path))
    name = display_name or ("<stdin>" if path == "-" else path)
    stream = open_trace(path)
    reader = {"jsonl": _jsonl, "csv": _csv, "monpoly": _monpoly, "dejavu": _dejavu}[fmt]
    unread = UnreadKeys(schema, name, warn, ignored)
    try:
        for lineno, state in reader(_checked_lines(stream, name), name, schema, unread):
            check_arity(state, schema, name, lineno)
            yield lineno, state
    except UnicodeDecodeError as e:  # not expected with surrogateescape; kept as a guard
        raise TraceError(f"the trace is not UTF-8 text ({e.reason})", name) from None
    except OSError as e:
        raise TraceError(f"cannot read trace: {e.strerror or e}", name) from None
    finally:
        if stream is not sys.stdin:
            stream.close()


_BAD_BYTE = re.compile("[\udc80-\udcff]")


def _checked_lines(stream, name: str) -> Iterator[str]:
    """The stream's lines; a byte that is not UTF-8 is an error at its line and column, and
    so is a line longer than MAX_LINE characters (a binary file, /dev/zero: memory stays
    bounded whatever the file)."""
    lines = (iter(lambda: stream.readline(MAX_LINE), "") if hasattr(stream, "readline")
             else stream)  # an iterable of lines (a block the fast path re-reads)
    for lineno, line in enumerate(lines, 1):
        if len(line) == MAX_LINE and not line.endswith(("\n", "\r")):
            raise TraceError(f"line {lineno} is longer than {MAX_LINE} characters (is this "
                             "a trace?)", name, lineno, line_text=line[:200])
        if not line.isascii():
            bad = _BAD_BYTE.search(line)
            if bad is not None:
                raise TraceError(
                    f"the trace is not UTF-8 text: byte 0x{ord(bad.group()) - 0xDC00:02x} "
                    "cannot be decoded", name, lineno, bad.start() + 1,
                    line_text=_BAD_BYTE.sub("\ufffd", line))
        yield line


# ------------------------------------------------------------------ routes


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_ROUTE_SEPARATORS = ";|/>-"


def parse_route(route: str) -> list:
    """``N1,N2,...`` -> the node values, names as strings and integers as ints (as in
    event logs). Spaces around an item are allowed; anything else that is not a name
    or an integer is an error at its column of the ``--route`` text."""
    nodes, col = [], 1
    for i, item in enumerate(route.split(","), 1):
        text = item.strip()
        start = col + (len(item) - len(item.lstrip()))

        def fail(message, at=0, text=text, start=start, i=i):
            return TraceError(f"route item {i} {text!r} {message}" if text else message,
                              "--route", 1, start + at, line_text=route)

        if not text:
            raise fail(f"route item {i} is empty (two commas in a row, or a comma at an end)")
        for j, c in enumerate(text):
            if c.isspace():
                raise fail("holds a space: separate the nodes with ','", j)
            if c in _ROUTE_SEPARATORS:
                raise fail(f"holds {c!r}: separate the nodes with ','", j)
            if not c.isascii():
                uname = unicodedata.name(c, "unnamed")
                raise fail(f"holds the non-ASCII character {c!r} (U+{ord(c):04X} {uname}); "
                           "node names are ASCII letters, digits and _", j)
        if _NAME.match(text):
            nodes.append(text)
        elif _INT.match(text) and len(text) <= MAX_INT_DIGITS:
            nodes.append(int(text))
        else:
            raise fail("is not a node name (letters, digits and _, not starting with a digit) "
                       "or an integer")
        col += len(item) + 1
    return nodes


def read_lines(lines, name: str, schema: Schema, fmt: str,
               unread: UnreadKeys | None = None) -> Iterator[tuple[int, dict]]:
    """The exact reader of ``fmt`` over any iterable of text lines (a hook for
    the fast path, rvspec/check/columnar.py, which re-reads a block of a file here;
    ``unread`` carries the typo warnings from block to block)."""
    reader = {"jsonl": _jsonl, "csv": _csv, "monpoly": _monpoly, "dejavu": _dejavu}[fmt]
    unread = unread if unread is not None else UnreadKeys(schema, name, None)
    for lineno, state in reader(_checked_lines(lines, name), name, schema, unread):
        check_arity(state, schema, name, lineno)
        yield lineno, state


def route_trace(route: str) -> Iterator[tuple[int, dict]]:
    """``N1,N2,...`` -> one step ``{"visit": {Ni}}`` per node (checked by ``parse_route``
    before the first step)."""
    for i, node in enumerate(parse_route(route)):
        yield i + 1, {"visit": frozenset({node})}


def check_arity(state: dict, schema: Schema, name: str, lineno: int) -> None:
    """Every value of a predicate the spec reads has the spec's arity (a value of a
    one-argument predicate is never a tuple)."""
    for pname, arity in schema.predicates.items():
        values = state.get(pname)
        if not values or not isinstance(values, (set, frozenset)):
            continue
        for v in values:
            if arity == 1:
                bad = isinstance(v, tuple)
            else:
                bad = not isinstance(v, tuple) or len(v) != arity
            if bad:
                raise TraceError(f"predicate '{pname}' takes {_args(arity)}, but the trace "
                                 f"gives it {_short(v)}", name, lineno)


def _args(n: int) -> str:
    return "no arguments" if n == 0 else f"{n} argument{'' if n == 1 else 's'}"


_short = short_repr


# ------------------------------------------------------------------ unread keys


class UnreadKeys:
    """Trace keys no property reads, each noted once (at its first place); those near a
    name that is read are reported to ``warn`` as likely typos."""

    def __init__(self, schema: Schema, file: str, warn: Callable[[str], None] | None,
                 ignored: set | None = None):
        self.read = sorted(schema.read_names())
        self.declared = schema.declared
        self.strict = schema.strict
        self.file = file
        self.warn = warn
        self.seen: set[str] = set()
        # the undeclared keys ignored (not likely typos), at most MAX_UNREAD_KEYS
        self.ignored: set[str] = set() if ignored is None else ignored
        # added to the line of a warning: a reader given part of a file (the fast path's
        # blocks, rvspec/check/columnar.py) numbers its lines from 1
        self.line_offset = 0

    def see(self, key: str, line: int, col: int) -> None:
        # With declared inputs an undeclared key near a declared name (or any, when strict)
        # is an error, here where its column is known (check.validate_declared, which sees
        # only the step, stays the backstop); other undeclared keys are ignored.
        if self.declared is not None and key not in self.declared and key != "time":
            if self.strict or closest_name(str(key), self.declared) is not None:
                raise TraceError(f"{key!r} is not an input the spec declares"
                                 f"{did_you_mean(str(key), self.declared)}", self.file,
                                 line, col)
            if len(self.ignored) < MAX_UNREAD_KEYS:
                self.ignored.add(key)
        if key in self.seen or len(self.seen) >= MAX_UNREAD_KEYS:
            return
        self.seen.add(key)
        if self.warn is None:
            return
        near = closest_name(key, self.read)
        if near is not None:
            self.warn(f"trace key {_short(key)} ({self.file}:{line + self.line_offset}:{col}) "
                      f"is read by no property; did you mean {near!r}?")


def closest_name(word: str, names: Iterable[str]) -> str | None:
    """The name nearest to ``word`` within a small edit distance (adjacent swaps count
    one; 1 edit for names of 3 to 5 letters, 2 for longer, none for shorter: any two
    one-letter names are one edit apart), or None."""
    best, best_d = None, None
    for name in names:
        limit = 0 if len(name) <= 2 else 1 if len(name) <= 5 else 2
        if limit == 0:
            continue
        d = edit_distance(word, name, limit)
        if d <= limit and (best_d is None or d < best_d):
            best, best_d = name, d
    return best


def edit_distance(a: str, b: str, limit: int) -> int:
    """Optimal string alignment distance between ``a`` and ``b``; any value above
    ``limit`` is returned as ``limit + 1`` (so long strings cost nothing)."""
    if abs(len(a) - len(b)) > limit:
        return limit + 1
    prev2: list[int] = []
    prev = list(range(len(b) + 1))
    for i in range(1, len(a) + 1):
        cur = [i] + [0] * len(b)
        for j in range(1, len(b) + 1):
            cost = a[i - 1] != b[j - 1]
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        if min(cur) > limit:
            return limit + 1
        prev2, prev = prev, cur
    return min(prev[-1], limit + 1)


# ------------------------------------------------------------------ values


_INT = re.compile(r"[+-]?\d+\Z")


def event_value(text: str):
    """An event log's argument: an int if it looks like one, else the text.
    Raises ValueError for an integer of more than MAX_INT_DIGITS digits."""
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
        return text[1:-1]
    if _INT.match(text):
        if len(text) > MAX_INT_DIGITS:
            raise ValueError(f"an integer value of {len(text)} characters (at most "
                             f"{MAX_INT_DIGITS} digits)")
        return int(text)
    return text


_PRED_KEY = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*\((.*)\)\s*\Z")


def split_pred_key(key: str):
    """``inside(eastway)`` -> ("inside", "eastway"); ``p(a, 2)`` -> ("p", ("a", 2)).
    None if ``key`` is not of that form; ValueError for an over-long integer."""
    m = _PRED_KEY.match(key)
    if not m:
        return None
    args = tuple(event_value(a) for a in m.group(2).split(",")) if m.group(2).strip() else ()
    return m.group(1), (args[0] if len(args) == 1 else args)


def _is_scalar(v) -> bool:
    return isinstance(v, str) or (isinstance(v, int) and not isinstance(v, bool))


class _BadValue(Exception):
    """A predicate's value of the wrong shape (the message says which)."""


def _pred_values(values: list, pname: str, arity: int) -> set:
    """A JSON list of a predicate's values -> the set of values (tuples for arity != 1)."""
    out = set()
    for v in values:
        if arity == 1:
            if not _is_scalar(v):
                hint = (f" (write [{_short(v[0])}], not [[...]])"
                        if isinstance(v, list) and len(v) == 1 and _is_scalar(v[0]) else "")
                raise _BadValue(f"predicate '{pname}' takes 1 argument: each of its values "
                                f"is a name, an integer or a string, got {_short(v)}{hint}")
            out.add(v)
        elif isinstance(v, list) and len(v) == arity and all(_is_scalar(x) for x in v):
            out.add(tuple(v))
        else:
            raise _BadValue(f"predicate '{pname}' takes {_args(arity)}: each of its values "
                            f"is a list of {arity} names, integers or strings, got {_short(v)}")
    return out


# ------------------------------------------------------------------ JSON Lines


class _DuplicateKey(Exception):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def _unique_keys(pairs):
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen = set()
        for k, _ in pairs:
            if k in seen:
                raise _DuplicateKey(k)
            seen.add(k)
    return obj


_DECODER = json.JSONDecoder(object_pairs_hook=_unique_keys)
# The JSON Lines reader's own pieces, for the fast path (rvspec/check/columnar.py), which
# decodes the distinct predicate cells of a block exactly as this reader does.
JSON_DECODER, pred_values, BadValue = _DECODER, _pred_values, _BadValue
_LONG_DIGITS = re.compile(rf"\d{{{MAX_INT_DIGITS + 1},}}")


def _jsonl(lines, name: str, schema: Schema, unread: UnreadKeys):
    preds = schema.predicates
    known = schema.booleans | schema.numbers | {"time"}
    seen = unread.seen
    for lineno, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            obj = _DECODER.decode(line)
        except _DuplicateKey as e:
            raise TraceError(f"key {_short(e.key)} is given twice in one object", name,
                             lineno, _col(line, e.key, second=True), line_text=line) from None
        except json.JSONDecodeError as e:
            raise TraceError(f"invalid JSON: {e.msg}", name, lineno, e.colno,
                             line_text=line) from None
        except ValueError as e:  # an integer too long for Python to convert
            m = _LONG_DIGITS.search(line)
            raise TraceError(f"a number of more than {MAX_INT_DIGITS} digits", name, lineno,
                             m.start() + 1 if m else 1, line_text=line) from (
                None if m else e)
        except RecursionError:
            depth, col = _deepest(line)
            raise TraceError(f"JSON nested {depth} levels deep, too deep to read", name,
                             lineno, col, line_text=line) from None
        if not isinstance(obj, dict):
            raise TraceError(f"each line must be a JSON object, got {type(obj).__name__}",
                             name, lineno, 1, line_text=line)
        state: dict = {}
        for key, value in obj.items():
            if "(" in key or ")" in key:
                try:
                    pred = split_pred_key(key)
                except ValueError as e:
                    raise TraceError(f"in key {_short(key)}: {e}", name, lineno,
                                     _col(line, key), line_text=line) from None
                if pred is None:
                    raise TraceError(f"malformed predicate key {_short(key)}: expected "
                                     "name(arg, ...)", name, lineno, _col(line, key),
                                     line_text=line)
                pname, arg = pred
                if not isinstance(value, bool):
                    raise TraceError(f"'{key}' must be true or false, got {_short(value)}",
                                     name, lineno, _col(line, key), line_text=line)
                current = state.setdefault(pname, set())
                if not isinstance(current, set):
                    raise TraceError(f"predicate '{pname}' is given twice", name, lineno,
                                     _col(line, key), line_text=line)
                if value:
                    current.add(arg)
                if pname not in preds and pname not in seen:
                    unread.see(pname, lineno, _col(line, key))
            elif key in preds:
                if not isinstance(value, list):
                    raise TraceError(f"predicate '{key}' must be a list of the values it "
                                     f"holds for, got {_short(value)}", name, lineno,
                                     _col(line, key), line_text=line)
                try:
                    values = _pred_values(value, key, preds[key])
                except _BadValue as e:
                    raise TraceError(str(e), name, lineno, _col(line, key),
                                     line_text=line) from None
                state.setdefault(key, set()).update(values)
            else:
                state[key] = value
                if key not in known and key not in seen:
                    unread.see(key, lineno, _col(line, key))
        yield lineno, state


def _col(line: str, key: str, second: bool = False) -> int:
    """The column of ``key`` in a JSON line (its second occurrence with ``second``); 1 if
    the key is written with escapes of its own."""
    for quoted in (json.dumps(key, ensure_ascii=False), json.dumps(key)):
        i = line.find(quoted)
        if second and i >= 0:
            i = line.find(quoted, i + 1)
        if i >= 0:
            return i + 1
    return 1


def _deepest(line: str) -> tuple[int, int]:
    """The greatest nesting depth of a JSON text and the column where it is first reached
    (strings skipped); only run on the error path."""
    depth = best = 0
    col = 1
    in_string = escaped = False
    for i, c in enumerate(line):
        if in_string:
            if escaped:
                escaped = False
            elif c == "\\":
                escaped = True
            elif c == '"':
                in_string = False
        elif c == '"':
            in_string = True
        elif c in "[{":
            depth += 1
            if depth > best:
                best, col = depth, i + 1
        elif c in "]}":
            depth -= 1
    return best, col


# ------------------------------------------------------------------ CSV


def _parse_bool(text: str):
    t = text.strip().lower()
    if t in ("true", "1", "t", "yes"):
        return True
    if t in ("false", "0", "f", "no"):
        return False
    raise ValueError


def _csv(lines, name: str, schema: Schema, unread: UnreadKeys):
    # strict: a quote left open is an error, not a field that runs to the end of the file
    reader = csv.reader(lines, strict=True)
    try:
        header = next(reader)
    except StopIteration:
        raise TraceError("the CSV trace is empty: its first line must be a header of "
                         "column names", name) from None
    except csv.Error as e:
        raise TraceError(f"malformed CSV: {e}", name, 1) from None
    if not any(h.strip() for h in header):
        raise TraceError("the CSV header is blank: the first line must name the columns",
                         name, 1, 1)
    raw_header = header
    header = [h.strip() for h in header]
    columns = []  # (index, kind, signal/pred name, pred value)
    first: dict = {}  # column identity -> its index, for duplicates
    for i, h in enumerate(header):
        col = _cell_col(raw_header, i)
        if not h:
            raise TraceError(f"column {i + 1} of the header has no name", name, 1, col)
        if "(" in h or ")" in h:
            try:
                pred = split_pred_key(h)
            except ValueError as e:
                raise TraceError(f"in column {_short(h)}: {e}", name, 1, col) from None
            if pred is None:
                split = (" (a ',' splits a column name unless the name is quoted, as in "
                         '"link(a, b)")') if "(" in h and ")" not in h else ""
                raise TraceError(f"malformed column name {_short(h)}: expected a signal "
                                 f"name or name(arg, ...){split}", name, 1, col)
            ident = ("pred", pred[0], pred[1])
            columns.append((i, "pred_bool", pred[0], pred[1]))
            if pred[0] not in schema.predicates:
                unread.see(pred[0], 1, col)
        else:
            ident = h
            if h in schema.predicates:
                columns.append((i, "pred_list", h, None))
            elif h in schema.booleans:
                columns.append((i, "bool", h, None))
            elif h in schema.numbers or h == "time":
                columns.append((i, "num", h, None))
            else:
                columns.append((i, "other", h, None))
                unread.see(h, 1, col)
        if ident in first:
            raise TraceError(f"column {_short(h)} appears twice (columns {first[ident] + 1} "
                             f"and {i + 1})", name, 1, col)
        first[ident] = i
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
            if kind == "pred_list":
                try:
                    values = [event_value(v) for v in cell.split(";") if v.strip()]
                except ValueError as e:
                    raise TraceError(f"column '{header[i]}': {e}", name, lineno, col) from None
                state.setdefault(key, set()).update(values)
                continue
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
                else:
                    state[key] = cell
            except ValueError:
                what = "true or false" if kind in ("bool", "pred_bool") else "a number"
                raise TraceError(f"column '{header[i]}' must be {what}, got {_short(cell)}",
                                 name, lineno, col) from None
        yield lineno, state


def _csv_rows(reader, name: str):
    """(line number, row) from a csv reader, its errors as TraceErrors (placed at the
    line where the failing row starts: an open quote is reported where it opened)."""
    while True:
        start = reader.line_num + 1
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            raise TraceError(f"malformed CSV: {e} (in the row starting here)", name,
                             start) from None
        yield reader.line_num, row


def _cell_col(row, i) -> int:
    return sum(len(c) + 1 for c in row[:i]) + 1


# ------------------------------------------------------------------ event logs


def _events_state(events: dict[str, set], schema: Schema) -> dict:
    state: dict = {}
    for b in schema.booleans:
        state[b] = b in events
    for pname, values in events.items():
        if pname in schema.booleans:
            continue
        state[pname] = values
    return state


def _check_event_args(pname: str, n_args: int, schema: Schema) -> str | None:
    """Why an event with ``n_args`` arguments cannot be what the spec reads as
    ``pname``, or None when it can."""
    if pname in schema.booleans:
        return None if n_args == 0 else f"'{pname}' is a Boolean signal: it takes no arguments"
    arity = schema.predicates.get(pname)
    if arity is not None and n_args != arity:
        return f"predicate '{pname}' takes {_args(arity)}, the event gives {n_args}"
    return None


# MonPoly's log lexer: a string is a run of letters, digits and _ [ ] / : - . !, or a
# double-quoted text without quotes in it; '#' starts a comment.
_MP_TOKEN = re.compile(r'([A-Za-z0-9_\[\]/:\-.!]+)|"([^"]*)"|([@(),])|(#.*)|(\S)', re.S)
_TIMESTAMP = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")


_EVENT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _mp_tokens(line: str, fail):
    """(kind, text, column) tokens of a MonPoly line; kind is 's' (a string, quoted or
    not), 'q' (quoted) or the punctuation itself. Blanks between tokens match nothing."""
    out = []
    for m in _MP_TOKEN.finditer(line):
        k = m.lastindex
        if k == 1:
            out.append(("s", m.group(1), m.start() + 1))
        elif k == 2:
            out.append(("q", m.group(2), m.start() + 1))
        elif k == 3:
            out.append((m.group(3), m.group(3), m.start() + 1))
        elif k == 4:
            break
        elif m.group(5) == '"':
            raise fail("unterminated quoted string", m.start() + 1)
        else:
            raise fail(f"unexpected character {m.group(5)!r} in a MonPoly log", m.start() + 1)
    return out


def _monpoly(lines, name: str, schema: Schema, unread: UnreadKeys):
    read = schema.booleans | frozenset(schema.predicates)
    for lineno, line in enumerate(lines, 1):

        def fail(message, col, line=line, lineno=lineno):
            return TraceError(message, name, lineno, col, line_text=line)

        toks = _mp_tokens(line, fail)
        if not toks:
            continue
        if toks[0][0] != "@":
            raise fail("a MonPoly line starts with @timestamp", toks[0][2])
        if len(toks) < 2 or toks[1][0] != "s":
            raise fail("expected a timestamp after '@'", toks[1][2] if len(toks) > 1
                       else toks[0][2] + 1)
        stamp, scol = toks[1][1], toks[1][2]
        ts = float(stamp) if _TIMESTAMP.match(stamp) else None
        if ts is None or not math.isfinite(ts):
            raise fail(f"expected a finite number as the timestamp, got {_short(stamp)}", scol)
        events: dict[str, set] = {}
        i = 2
        while i < len(toks):
            kind, pname, pcol = toks[i]
            if kind == "@":
                raise fail("one time point per line: this '@' starts a second one", pcol)
            if kind not in ("s", "q"):
                raise fail("expected an event such as p(a,b)", pcol)
            if kind == "q" or not _EVENT_NAME.fullmatch(pname):
                raise fail(f"{_short(pname)} is not an event name (a letter or '_', then "
                           "letters, digits or '_')", pcol)
            i += 1
            tuples = []
            while i < len(toks) and toks[i][0] == "(":
                args, i = _mp_tuple(toks, i + 1, fail)
                tuples.append(args)
            if pname in read:
                if not tuples:
                    raise fail(f"event '{pname}' has no tuple: write {pname}() for an event "
                               "without arguments (MonPoly reads a bare name as no event)",
                               pcol)
                for args in tuples:
                    why = _check_event_args(pname, len(args), schema)
                    if why is not None:
                        raise fail(why, pcol)
            elif pname not in unread.seen and pname not in schema.numbers:
                unread.see(pname, lineno, pcol)
            values = events.setdefault(pname, set())
            for args in tuples:
                if len(args) == 1:
                    values.add(args[0])
                elif args:
                    values.add(args)
        state = _events_state(events, schema)
        state["time"] = ts
        yield lineno, state


def _mp_tuple(toks, i, fail):
    """The values of a tuple whose '(' precedes ``toks[i]``; (values, index after ')')."""
    args = []
    while True:
        if i >= len(toks):
            raise fail("unclosed '(' in an event", toks[-1][2])
        kind, text, col = toks[i]
        if kind == ")" and not args:
            return (), i + 1
        if kind not in ("s", "q"):
            raise fail("expected a value", col)
        if kind == "q":
            args.append(text)
        else:
            try:
                args.append(event_value(text))
            except ValueError as e:
                raise fail(str(e), col) from None
        i += 1
        if i < len(toks) and toks[i][0] == ",":
            i += 1
            continue
        if i < len(toks) and toks[i][0] == ")":
            return tuple(args), i + 1
        raise fail("expected ',' or ')' after a value", toks[i][2] if i < len(toks)
                   else col + len(text))


def _dejavu(lines, name: str, schema: Schema, unread: UnreadKeys):
    for lineno, line in enumerate(lines, 1):
        text = line.rstrip("\r\n")
        if not text.strip():
            continue
        if '"' in text:
            # one line at a time: an open quote cannot swallow the lines after it
            try:
                row = next(csv.reader([text], strict=True))
            except csv.Error as e:
                raise TraceError(f"malformed quoting: {e}", name, lineno, text.index('"') + 1,
                                 line_text=text) from None
        else:
            row = text.split(",")
        if not row[0].strip():
            raise TraceError("an event line starts with the event's name", name, lineno, 1,
                             line_text=text)
        pname = row[0].strip()
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", pname):
            raise TraceError(f"invalid event name {_short(pname)}", name, lineno, 1,
                             line_text=text)
        args = []
        for k, a in enumerate(row[1:], 1):
            col = _cell_col(row, k)
            if not a.strip():
                raise TraceError(f"argument {k} of '{pname}' is empty", name, lineno, col,
                                 line_text=text)
            try:
                args.append(event_value(a))
            except ValueError as e:
                raise TraceError(str(e), name, lineno, col, line_text=text) from None
        why = _check_event_args(pname, len(args), schema)
        if why is not None:
            raise TraceError(why, name, lineno, 1, line_text=text)
        if (pname not in schema.booleans and pname not in schema.predicates
                and pname not in unread.seen):
            unread.see(pname, lineno, 1)
        events = {pname: set()}
        if len(args) == 1:
            events[pname].add(args[0])
        elif args:
            events[pname].add(tuple(args))
        yield lineno, _events_state(events, schema)
