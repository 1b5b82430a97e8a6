"""The fast path of ``rvspec check`` for CSV and JSON Lines files.

The file is read a block of lines at a time (``BLOCK_BYTES``, cut after a
newline); pyarrow parses each block into columns, which go to the generated
module's ``Monitor.run_columns``: the monitor's batch code over the block as
one row, starting from the monitor's state and leaving the state after the
block's last step, exactly as stepping would. Memory is one block, whatever
the length of the file.

The columns must mean exactly what the line-by-line readers of
``rvspec/check/traces.py`` would read. Wherever they might not (a parse or type
error, a blank line, a null, a missing or duplicated column, NaN, quotes in
CSV, integers arithmetic could treat differently, non-increasing time, a
predicate's arity, ...), the block is re-read by the exact reader instead and
stepped through the monitor's own stream loop from the same state: the
verdicts are the same, and so is the ``file:line:col`` of any error. Every
check below is a condition under which the two readers are known to agree;
none decides a verdict.

Used when pyarrow is installed (``pip install 'rvspec[fast]'``), the trace is
a file (not stdin) and the spec has no missions and no quantifiers over every
value (their monitors have no ``run_columns``); otherwise ``check_file``
returns None and the caller reads the trace line by line.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
from typing import NamedTuple

import numpy as np

from rvspec.check import traces
from rvspec.check.run import (
    Report,
    _declared_values,
    _require_steps,
    _run_properties,
    new_report,
    validate_declared,
    validated,
)
from rvspec.errors import TraceError

BLOCK_BYTES = 4 << 20

# JSON integers are Python ints in the exact path (exact arithmetic), floats
# here: integral values up to this size give the same results through
# +, -, * of up to three factors (products stay below 2**53). Times are only
# subtracted, so 2**53 suffices for them.
INT_LIMIT = 2.0**17
TIME_INT_LIMIT = 2.0**53

_TRUE = ["true", "True", "TRUE", "1", "t", "T", "yes", "Yes", "YES"]
_FALSE = ["false", "False", "FALSE", "0", "f", "F", "no", "No", "NO"]
_BLANK_LINE = re.compile(rb"\n[ \t\r]*\n")
_JSON_NULL = re.compile(rb":\s*null")


def available() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def supports(module) -> bool:
    return hasattr(module.Monitor, "run_columns") and available()


class _Exact(Exception):
    """This block must be read by the exact reader (``reason``: why, for ``--stats``)."""

    def __init__(self, reason: str = "other"):
        super().__init__(reason)
        self.reason = reason


class Stats:
    """How a check read its trace, for ``rvspec check --stats``: blocks and steps by
    reader, and why each block the fast path left to the exact reader went there."""

    def __init__(self):
        self.blocks: dict[str, int] = {}  # reader -> blocks
        self.steps: dict[str, int] = {}  # reader -> lines
        self.reasons: dict[str, int] = {}  # why exact -> blocks

    def count(self, reader: str, lines: int, reason: str | None = None) -> None:
        self.blocks[reader] = self.blocks.get(reader, 0) + 1
        self.steps[reader] = self.steps.get(reader, 0) + lines
        if reason is not None:
            self.reasons[reason] = self.reasons.get(reason, 0) + 1

    def format(self) -> str:
        out = [f"{reader}: {self.blocks[reader]} block{'' if self.blocks[reader] == 1 else 's'}"
               f", {self.steps[reader]} lines" for reader in sorted(self.blocks)]
        out += [f"  to the exact reader for {why}: {k} block{'' if k == 1 else 's'}"
                for why, k in sorted(self.reasons.items(), key=lambda x: -x[1])]
        return "\n".join(out)


def check_file(module, path: str, fmt: str, trace_name: str, properties=None,
               goals: bool = False, block_bytes: int = BLOCK_BYTES,
               warn=None, stats: Stats | None = None, every: bool = False, strict: bool = False,
               ignored: set | None = None) -> Report | None:
    """Check a CSV or JSON Lines file through ``run_columns``; None when the
    fast path does not apply (the caller then reads the file line by line).
    ``warn`` receives the exact reader's typo warnings (``traces.read_trace``);
    ``stats``, if given, counts the blocks by reader."""
    if fmt not in ("csv", "jsonl") or path == "-" or not supports(module):
        return None
    report = new_report(module, trace_name, properties, every)  # names checked
    schema = traces.Schema.of_module(module, strict)
    try:
        f = open(path, "rb")
    except OSError as e:
        raise TraceError(f"cannot read trace: {e.strerror}", path) from None
    with f, _system_memory_pool():
        report = _Checker(module, schema, f, fmt, trace_name, report, block_bytes,
                          traces.UnreadKeys(schema, trace_name, warn, ignored),
                          stats if stats is not None else Stats()).run()
    _require_steps(report.steps, trace_name)
    return report


@contextlib.contextmanager
def _system_memory_pool():
    """pyarrow's allocations from the C library's malloc while checking: its default
    pool (mimalloc) keeps the blocks' freed memory, which made the peak RSS grow by
    15-24 MB from 1 M to 10 M steps; malloc returns it (and measured no slower)."""
    import pyarrow as pa

    before = pa.default_memory_pool()
    pa.set_memory_pool(pa.system_memory_pool())
    try:
        yield
    finally:
        pa.set_memory_pool(before)


class _Checker:
    def __init__(self, module, schema, f, fmt, name, report, block_bytes, unread, stats):
        self.module, self.schema, self.f, self.fmt, self.name = module, schema, f, fmt, name
        self.report, self.block_bytes, self.unread = report, block_bytes, unread
        self.stats = stats
        self.reader = ""  # which fast reader read the last block
        self.whole_patterns: dict = {}  # template -> the pattern of its lines
        # Keys no property reads are left to the exact reader, which decides whether each
        # is an error (declared inputs, malformed keys), a typo warning, or passed through.
        self.read_names = schema.read_names()
        self.declared = getattr(module, "DECLARED_INPUTS", None) is not None
        self.mon = module.Monitor()
        self.header_line: str | None = None  # CSV: the header, as the exact reader reads it
        self.csv_columns: dict[str, tuple] = {}

    # ------------------------------------------------------------ driver

    def run(self) -> Report:
        head = self.f.read(3)
        if head != b"\xef\xbb\xbf":  # utf-8-sig: a byte-order mark is not part of the text
            self.f.seek(0)
        line = 1  # the line number of the block's first line
        if self.fmt == "csv":
            header = self.f.readline()
            if not header.strip():
                return self._exact_rest(line, header, "a blank header")
            self.header_line = header.decode("utf-8", errors="strict") if header.isascii() \
                else None
            if self.header_line is None:
                return self._exact_rest(line, header, "a header not ASCII")
            why = self._plan_csv(header)
            if why is not None:
                return self._exact_rest(line, header, why)
            line += _count_lines(header)
        tail = b""
        while True:
            data = self.f.read(self.block_bytes)
            if not data:
                block, tail = tail, b""
            else:
                data = tail + data
                cut = data.rfind(b"\n") + 1
                if cut == 0:
                    tail = data
                    continue
                block, tail = data[:cut], data[cut:]
            if not block:
                break
            if self.fmt == "csv" and b'"' in block:
                # a quoted cell may run over lines (and over blocks): from here on,
                # the exact reader reads the rest of the file as one stream
                return self._exact_rest(line, block + tail, "a quote in CSV")
            lines = _count_lines(block)
            self.block, self.block_line = block, line
            try:
                columns, times, report_times = self._columns(block, lines)
                self._fast(columns, times, report_times, line, lines)
                self.stats.count(self.reader, lines)
            except _Exact as e:
                self.stats.count("exact reader", lines, e.reason)
                self._exact(line, [block])
            except self.module.MonitorInputError:  # the state is left as it was
                self.stats.count("exact reader", lines, "the monitor refused the block")
                self._exact(line, [block])
            line += lines
        self.report.steps = self.mon.steps
        return self.report

    def _fast(self, columns, times, report_times, line, lines):
        verdicts: dict = {}
        with np.errstate(all="ignore"):  # inf and nan as in Python floats, silently
            first = self.mon.run_columns(columns, time=times, length=lines, verdicts=verdicts)
        n0 = self.mon.steps - lines

        def time_at(k):
            t = None if report_times is None else report_times[k]
            return t.item() if isinstance(t, np.generic) else t

        for p in self.report.properties:
            step = first.get(p.name, -1)
            if step < 0:
                continue
            if p.holds:
                p.violated_at(step, line + step - n0, {"time": time_at(step - n0)})
            bad = ~verdicts[p.name]
            p.count += int(np.count_nonzero(bad))
            if p.intervals is not None:
                # the runs of violating steps: where ``bad`` turns on and off
                edges = np.flatnonzero(np.diff(np.concatenate(([0], bad.view(np.int8), [0]))))
                for a, b in zip(edges[0::2].tolist(), (edges[1::2] - 1).tolist(), strict=True):
                    p.add_violations(n0 + a, n0 + b, line + a, line + b, time_at(a), time_at(b))

    def _exact(self, line, chunks, text=()):
        """Step the exact reader's states for the text of ``chunks`` (whole
        lines, bytes) or ``text`` (lines), which starts at ``line`` of the
        file, from the monitor's state. The reader numbers the lines it is
        given (after the CSV header, line 1); they are moved to the file's."""
        header = self.header_line is not None
        offset = line - 1 - header

        def text_lines():
            if header:
                yield self.header_line
            for chunk in chunks:
                yield from io.TextIOWrapper(io.BytesIO(chunk), encoding="utf-8",
                                            errors="surrogateescape", newline="")
            for t in text:  # noqa: UP028 - yield from would close ``text`` with this
                yield t

        lines = text_lines()

        def steps():
            try:
                for lineno, state in validated(self.module, traces.read_lines(
                        lines, self.name, self.schema, self.fmt, self.unread), self.name,
                        self.schema.strict, self.unread.ignored):
                    yield lineno + offset, state
            except UnicodeDecodeError as e:
                raise TraceError(f"the trace is not UTF-8 text ({e.reason})",
                                 self.name) from None
            except TraceError as e:  # the reader's own errors, at its line numbers
                if e.line is not None and not (header and e.line == 1):
                    e.line += offset
                raise

        stream = steps()
        self.unread.line_offset = offset
        try:
            _run_properties(self.module, self.mon, stream, self.name, self.report.properties)
        finally:
            self.unread.line_offset = 0
            # an error's traceback keeps the readers alive: end the line source now,
            # before the caller lets go of the file it reads
            stream.close()
            lines.close()

    def _exact_rest(self, line, first: bytes, why: str) -> Report:
        """The exact reader from ``first`` (the bytes just read, starting at
        ``line``) to the end of the file, as one stream."""
        steps = self.mon.steps
        if line == 1:
            self.header_line = None
        self.f.seek(self.f.tell() - len(first))
        # undecodable bytes kept as surrogates: the exact reader places them (line, column)
        text = io.TextIOWrapper(self.f, encoding="utf-8", errors="surrogateescape", newline="")
        try:
            self._exact(line, [], text)
        finally:
            text.detach()
        self.stats.count("exact reader (the rest of the file)", self.mon.steps - steps, why)
        self.report.steps = self.mon.steps
        return self.report

    # ------------------------------------------------------------ blocks

    def _columns(self, block: bytes, lines: int):
        """The block's columns for ``run_columns``, the clock, and the time to
        report at each step (None without a time column); _Exact when the
        exact reader might read the block differently."""
        if b"\r" in block and b"\r" in block.replace(b"\r\n", b""):
            raise _Exact('a lone CR')  # it ends a line there
        if block.startswith(b"\xef\xbb\xbf"):
            raise _Exact("a byte-order mark inside the file")  # pyarrow would skip it
        if not block.isascii():
            try:
                block.decode("utf-8")
            except UnicodeDecodeError:
                raise _Exact('not UTF-8') from None
        resolved, vouched = None, ()
        if self.fmt == "csv":
            self.reader = "fast path, CSV"
            table = self._read_csv(block)
        else:
            # (a blank line is a row of one cell there: not of the template)
            read = self._read_template(block, lines)
            if read is None:
                self.reader = "fast path, pyarrow's JSON reader"
                self._refuse_blank_lines(block)
                _refuse_deep_nesting(block)
                table, time_text = self._read_json(block), None
            else:
                self.reader = "fast path, JSON template reader"
                table, resolved, time_text, vouched = read
        if table.num_rows != lines:
            raise _Exact('rows are not lines')
        if self.fmt == "csv":
            return self._csv_columns(table)
        return self._json_columns(table, block, resolved, time_text, vouched)

    @staticmethod
    def _refuse_blank_lines(block: bytes) -> None:
        """Blank lines are skipped by both readers, which changes the numbering. In
        CSV a line gives at most one row, so rows == lines excludes them; in JSON
        two objects on one line could make up for one: _Exact."""
        if block[:1] in (b"\n", b"\r", b" ", b"\t") or (
                _maybe_blank(block) and _BLANK_LINE.search(block)):
            raise _Exact('a blank line')

    # ------------------------------------------------------------ CSV

    def _plan_csv(self, header: bytes) -> str | None:
        """Classify the header's columns as the exact CSV reader does; why the
        exact reader should read the whole file instead, or None.

        A column no property reads is a string the exact reader stores and
        nothing reads, whatever its cells hold; the only thing it decides about
        such a column is at the header (an undeclared key is an error there, a
        name near a read one a warning). So the header alone is given to the
        exact reader first, which raises its error or warns exactly as it would
        reading the file, and the column is then left out of the parse (pyarrow
        still checks that every row has the header's number of cells, the exact
        reader's other check on a row)."""
        if b'"' in header or b"\r" in header.replace(b"\r\n", b""):
            return "a quote or a lone CR in the CSV header"
        names = [h.strip() for h in self.header_line.rstrip("\r\n").split(",")]
        if len(set(names)) != len(names):
            return "a CSV column given twice"
        s = self.schema
        needed = s.booleans | s.numbers | ({"time"} if s.uses_time else set())
        if not needed <= set(names):
            return "a missing CSV column"  # the exact reader reports it
        if not names or names == [""]:
            return "a blank CSV header"
        self.csv_names = names
        for h in names:
            if "(" in h or ")" in h:
                try:
                    pred = traces.split_pred_key(h)
                except ValueError:
                    return "a malformed column name"
                if pred is None:
                    return "a malformed column name"
            else:
                pred = None
            if pred is not None:
                # read or not, the exact reader parses the cells as Booleans
                self.csv_columns[h] = ("pred_bool",) + pred
            elif h not in self.read_names:
                continue
            elif h in s.predicates:
                self.csv_columns[h] = ("pred_list", h, None)
            elif h in s.booleans:
                self.csv_columns[h] = ("bool", h, None)
            elif h in s.numbers or h == "time":
                self.csv_columns[h] = ("num", h, None)
        for _ in traces.read_lines([self.header_line], self.name, self.schema, "csv",
                                   self.unread):
            pass  # a header has no steps
        # A row of blank cells is skipped by the exact reader; one typed cell
        # (Boolean or number) cannot be blank here, so it would be noticed.
        self.csv_typed = any(k != "pred_list" for k, _, _ in self.csv_columns.values())
        return None if self.csv_columns else "no column a property reads"

    def _read_csv(self, block: bytes):
        import pyarrow as pa
        import pyarrow.csv as pcsv

        types = {}
        for h, (kind, _, _) in self.csv_columns.items():
            types[h] = {"pred_bool": pa.bool_(), "bool": pa.bool_(), "num": pa.float64(),
                        "pred_list": pa.string()}[kind]
        try:
            return pcsv.read_csv(
                _arrow_input(block),
                read_options=pcsv.ReadOptions(column_names=self.csv_names),
                parse_options=pcsv.ParseOptions(quote_char=False),
                convert_options=pcsv.ConvertOptions(
                    column_types=types, include_columns=list(types), true_values=_TRUE,
                    false_values=_FALSE, strings_can_be_null=False))
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError):
            raise _Exact("CSV cells pyarrow cannot type") from None

    def _csv_columns(self, table):
        s = self.schema
        columns: dict = {}
        report_times = None
        for h, (kind, key, arg) in self.csv_columns.items():
            col = table.column(h)
            if col.null_count:
                raise _Exact('a null cell')
            if kind == "pred_bool":
                x = col.to_numpy()
                if key in s.predicates:
                    if _arity(arg) != s.predicates[key] and x.any():
                        raise _Exact("a predicate's arity")  # the exact reader reports the arity
                    if x.any():
                        self._require_domain(key, {arg})
                    self._add_pred(columns, key, arg, x)
            elif kind == "pred_list":
                self._csv_list(columns, key, col)
            elif kind == "bool":
                columns[key] = col.to_numpy()
            else:
                x = col.to_numpy()
                if np.isnan(x).any():
                    raise _Exact('NaN')
                if key == "time":
                    report_times = x
                if key in s.numbers:
                    columns[key] = x
        times = report_times if s.uses_time else None
        return columns, times, report_times

    def _csv_list(self, columns, key, col):
        """A column of ``;``-separated values: each distinct cell's values as
        the exact reader parses them (``traces.event_value``)."""
        arity = self.schema.predicates[key]
        encoded = _arrow("dictionary_encode", col.combine_chunks())
        cells = encoded.dictionary.to_pylist()
        indices = encoded.indices.to_numpy()
        if not self.csv_typed and any(not cell.strip() for cell in cells):
            raise _Exact('perhaps a blank row')
        values = [{traces.event_value(v) for v in cell.split(";") if v.strip()}
                  for cell in cells]
        if arity != 1 and any(values):
            raise _Exact("a predicate's arity")
        self._require_domain(key, set().union(*values))
        for c in self.module.PREDICATE_VALUES.get(key) or ():
            hit = np.array([c in vs for vs in values], dtype=bool)
            self._add_pred(columns, key, c, hit[indices])

    # ------------------------------------------------------------ JSON Lines

    def _read_template(self, block: bytes, lines: int):
        """(table, predicate lists as {value: bool array}, times' texts, the keys
        no property reads whose every value was vouched for) of a block whose
        lines all follow its first line's template (``json_template``); None
        when they do not, or when a cell is not what the schema reads there
        (the other readers decide).

        pyarrow's CSV parser cuts the block at every colon that is not inside
        a string (``_mask_string_colons`` hides those). In a line of the
        template these are the colons after the keys, at every depth (a key
        has none, and a value with one gives the line a cell too many: an
        error, so None), so cell 0 is the ``{`` and first key and cell j the
        text between colons j and j+1: the value after colon j between the
        template's start and end (whitespace before it; after it what closes
        it and the next key), or, for a colon followed by an object, the
        object's opening and first key, which must be the template's exactly.
        Each value is checked to be a JSON value: of the kind the spec reads
        there for the keys it reads (a number, true or false, or what json
        decodes for a predicate's list, the same JSON value in every line),
        and any JSON value the exact reader's decoder accepts elsewhere
        (``_unread_values_ok``). The line is then the template's object with
        its keys once each (at every depth) and these values, which is what
        the exact reader reads."""
        import pyarrow as pa
        import pyarrow.csv as pcsv

        if b"\\" in block or _MASK.encode() in block or _KEPT.encode() in block:
            # (the mask's bytes: raw control characters, which no JSON line holds; a
            # pattern below takes the first for a masked colon)
            return None
        first = block[:block.find(b"\n") + 1] or block
        template = json_template(first.decode("utf-8"))
        if template is None:
            return None
        reads = [self._reads_key(key) for _, _, key in template.cells]
        if template.after_quotes and sum(
                start is not None and not r for (start, _, _), r in
                zip(template.cells, reads, strict=True)) >= _WHOLE_LINE_SLOTS:
            read = self._read_whole_lines(block, template, reads, lines)
            if read is not None:
                return read
        if block.count(b":") != lines * len(template.cells):  # a colon inside a string
            if not template.after_quotes:
                return None
            block = _mask_string_colons(block)
            if block is None:
                return None
        names = [f"\x00{j}" for j in range(len(template.cells) + 1)]
        # With many values no property reads, one pattern over whole lines checks the
        # template's text and all those values at once; pyarrow then converts only the cells
        # read (the pattern's colons are the line's: its values have none)
        whole = sum(start is not None and not r for (start, _, _), r in
                    zip(template.cells, reads, strict=True)) >= _WHOLE_LINE_SLOTS and \
            self._whole_lines_ok(block, template, reads, lines)
        include = [names[j + 1] for j, r in enumerate(reads)
                   if r and template.cells[j][0] is not None] if whole else names
        try:
            table = pcsv.read_csv(
                _arrow_input(block),
                read_options=pcsv.ReadOptions(column_names=names),
                parse_options=pcsv.ParseOptions(delimiter=":", quote_char=False,
                                                ignore_empty_lines=False),
                convert_options=pcsv.ConvertOptions(
                    column_types=dict.fromkeys(include, pa.string()), include_columns=include,
                    strings_can_be_null=False, quoted_strings_can_be_null=False))
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError):
            return None
        if table.num_rows != lines:
            return None
        if not whole and not _all(_arrow("equal", table.column(names[0]), template.head)):
            return None
        s = self.schema
        keys, columns, resolved, time_text, vouched = [], [], {}, None, set()
        placeholder = None
        for j, ((start, end, key), read) in enumerate(zip(template.cells, reads, strict=True)):
            if whole and not (read and start is not None):
                if read:  # a key read by a property, holding an object
                    return None
                if key is not None:  # checked by the pattern
                    if placeholder is None:
                        placeholder = pa.chunked_array([pa.nulls(lines)])
                    keys.append(key)
                    columns.append(placeholder)
                    vouched.add(key)
                continue
            cells = table.column(names[j + 1])
            if start is None:  # the opening of an object, written as in the template
                if read or not _all(_arrow("equal", cells, end)):
                    return None
                if key is not None:
                    keys.append(key)
                    columns.append(cells)
                    vouched.add(key)
                continue
            if not read:
                if not _unread_values_ok(cells, start, end):
                    return None
                if key is not None:
                    keys.append(key)
                    columns.append(cells)
                    vouched.add(key)
                continue
            h = key
            pred = traces.split_pred_key(h) if "(" in h else None
            col = cells
            if h in s.numbers or h == "time":
                numbers = _template_numbers(cells, start, end)
                if numbers is None:
                    return None
                col, texts = numbers
                if h == "time":
                    time_text = texts
            elif h in s.booleans or pred is not None:
                col = _arrow("equal", cells, f"{start}true{end}")
                if not _all(_arrow("or", col, _arrow("equal", cells, f"{start}false{end}"))):
                    return None
            elif h in s.predicates:
                values = self._template_list(h, cells, start, end)
                if values is None:
                    return None
                resolved[h] = values
            keys.append(h)
            columns.append(col)
        return pa.table(columns, names=keys), resolved, time_text, vouched

    def _read_whole_lines(self, block: bytes, template, reads, lines: int):
        """``_read_template``'s result for a block whose every line is the template's
        text with, at each colon, a value (``_JSON_FLAT_COLONS`` where no property
        reads it, any text without a colon where one does), checked by one pattern over
        whole lines; None when a line is not, or a value read is not what the schema
        reads there.

        Such a line has exactly the template's colons after a quote (``":``) and they
        are its colons, in order: the template's text has no colon and each of its
        colons follows its key's closing quote (``after_quotes``); a value read has no
        colon; in a value no property reads, a quote is a string's (strings hold no
        quote: the block has no backslash), and a string's colon never follows its
        opening quote (the pattern refuses a string that starts with one) nor can its
        closing quote be followed by a colon (what follows a value is the template's
        text, or a comma, a bracket or blanks inside a list). So each value read lies
        between two known colons, less the template's text around it; its cells are cut
        there without a parse of the rest (the values no property reads are the
        pattern's, ``_unread_values_ok`` says why those are JSON the exact reader
        decodes)."""
        import pyarrow as pa

        a = np.frombuffer(block, np.uint8)
        ends = np.flatnonzero(a == 10)
        starts = np.concatenate(([0], ends + 1))[:lines]
        stops = np.concatenate((ends, [len(a)]))[:lines]  # each line's end, without its \n
        offsets = np.concatenate((starts, [len(a)])).astype(np.int32)
        if len(starts) != lines or int(np.diff(offsets).max()) > _MAX_VOUCHED_CELL:
            return None
        texts = pa.StringArray.from_buffers(lines, pa.py_buffer(offsets), pa.py_buffer(block))
        if not _all(_arrow("match_substring_regex", texts, options=_compute().
                           MatchSubstringOptions(self._whole_pattern(template, reads)))):
            return None
        colons = np.flatnonzero(a == 58)
        colons = colons[a[colons - 1] == 34]  # a line starts with "{": colons[0] > 0
        k = len(template.cells)
        if len(colons) != lines * k:
            return None  # cannot be, once every line matched: a guard
        colons = colons.reshape(lines, k)
        s = self.schema
        keys, columns, resolved, time_text, vouched = [], [], {}, None, set()
        placeholder = None
        for j, ((start, end, key), read) in enumerate(zip(template.cells, reads, strict=True)):
            if not (read and start is not None):
                if read:  # a key read by a property, holding an object
                    return None
                if key is not None:  # checked by the pattern
                    if placeholder is None:
                        placeholder = pa.chunked_array([pa.nulls(lines)])
                    keys.append(key)
                    columns.append(placeholder)
                    vouched.add(key)
                continue
            first = colons[:, j] + 1 + len(start.encode())
            last = (colons[:, j + 1] if j + 1 < k else stops) - len(end.encode())
            data, value_offsets = _gather(a, first, last)
            h = key
            pred = traces.split_pred_key(h) if "(" in h else None
            if h in s.numbers or h == "time":
                if not floats_are_json(data, value_offsets):
                    return None
                binary = pa.Array.from_buffers(pa.binary(), lines, [
                    None, pa.py_buffer(value_offsets.astype(np.int32)), pa.py_buffer(data)])
                try:
                    col = _cast(binary, pa.float64())
                except pa.ArrowInvalid:
                    return None
                if h == "time":
                    time_text = binary
            else:
                cells = pa.chunked_array([pa.StringArray.from_buffers(
                    lines, pa.py_buffer(value_offsets.astype(np.int32)), pa.py_buffer(data))])
                col = cells
                if h in s.booleans or pred is not None:
                    col = _arrow("equal", cells, "true")
                    if not _all(_arrow("or", col, _arrow("equal", cells, "false"))):
                        return None
                elif h in s.predicates:
                    values = self._template_list(h, cells, "", "")
                    if values is None:
                        return None
                    resolved[h] = values
            keys.append(h)
            columns.append(col)
        return pa.table(columns, names=keys), resolved, time_text, vouched

    def _whole_pattern(self, template, reads) -> str:
        """The pattern of ``_read_whole_lines``: the template's text, at each colon a
        value (``_JSON_FLAT_COLONS`` where no property reads it, text without a colon
        where one does), and the line's newline if it has one."""
        return self._line_pattern(template, reads, "[^:\n]*", _JSON_FLAT_COLONS, "\n?$")

    def _line_pattern(self, template, reads, read_value: str, unread_value: str,
                      tail: str) -> str:
        """The template's text as a pattern, at each colon ``read_value`` where the
        check reads the value and ``unread_value`` where no property does; cached."""
        cache_key = (read_value, unread_value, tail, template.head, tuple(template.cells),
                     tuple(reads))
        pattern = self.whole_patterns.get(cache_key)
        if pattern is None:
            parts = [re.escape(template.head)]
            for (start, end, _), read in zip(template.cells, reads, strict=True):
                if start is None:
                    parts.append(":" + re.escape(end))
                else:
                    value = read_value if read else unread_value
                    parts.append(f":{re.escape(start)}{value}{re.escape(end)}")
            pattern = self.whole_patterns[cache_key] = "^" + "".join(parts) + tail
        return pattern

    def _reads_key(self, key) -> bool:
        """Whether the value of a template's cell is read by the check (a
        predicate key of a predicate no property reads counts as read: the
        exact reader parses it); False for a key of a nested object."""
        if key is None:
            return False
        if "(" in key or ")" in key:
            return True
        return key in self.read_names

    def _whole_lines_ok(self, block: bytes, template, reads, lines: int) -> bool:
        """Whether every line of the (masked) block is the template's text with,
        at each colon, a value: one of ``_JSON_FLAT`` where no property reads
        it, any text without a colon where one does (checked when converted).
        Each such line has exactly the template's colons, so pyarrow cuts it
        where the pattern does, and its values no property reads are JSON the
        exact reader decodes (``_unread_values_ok`` says why)."""
        pattern = self._line_pattern(template, reads, "[^:]*", _JSON_FLAT, "$")
        texts = block.split(b"\n")
        if texts[-1] == b"":
            texts.pop()
        if len(texts) != lines or max(map(len, texts)) > _MAX_VOUCHED_CELL:
            return False
        return _all(_arrow("match_substring_regex", pa_array(texts),
                           options=_compute().MatchSubstringOptions(pattern)))

    def _template_list(self, key, cells, start: str, end: str):
        """A predicate's cells (``start + JSON text + end``): {value: bool array}
        for the values the spec reads, each distinct cell decoded as the exact
        reader decodes it; None for a cell the exact reader would refuse (it says
        where)."""
        encoded = _arrow("dictionary_encode", cells.combine_chunks())
        indices = encoded.indices.to_numpy()
        arity = self.schema.predicates[key]
        values = []
        for cell in encoded.dictionary.to_pylist():
            if len(cell) <= len(start) + len(end) or not (
                    cell.startswith(start) and cell.endswith(end)):
                return None
            try:
                v = traces.JSON_DECODER.decode(
                    cell[len(start):len(cell) - len(end)].replace(_MASK, ":"))
                if not isinstance(v, list):
                    return None
                values.append(traces.pred_values(v, key, arity))
            except Exception:  # noqa: BLE001 - whatever it is, the exact reader says it
                return None
        self._require_domain(key, set().union(*values))
        out = {}
        for c in self.module.PREDICATE_VALUES.get(key) or ():
            hit = np.array([c in vs for vs in values], dtype=bool)
            out[c] = hit[indices]
        return out

    def _read_json(self, block: bytes):
        import pyarrow as pa
        import pyarrow.json as pjson

        try:
            return pjson.read_json(_arrow_input(block))
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError):
            raise _Exact("JSON pyarrow's reader refuses") from None

    def _json_columns(self, table, block: bytes, resolved=None, time_text=None, vouched=()):
        """The columns of a JSON table (pyarrow's, or the template reader's with
        ``resolved``: its predicate lists already as {value: bool array}, the
        text of its times, and ``vouched``: the keys no property reads whose
        values it checked to be JSON the exact reader reads)."""
        import pyarrow as pa

        s = self.schema
        columns: dict = {}
        names = table.column_names
        plain = set(names)
        nulls_are_missing = None  # decided once per block when needed

        def missing_ok(col):
            nonlocal nulls_are_missing
            if not col.null_count:
                return True
            if nulls_are_missing is None:  # a null literal would be an error
                nulls_are_missing = _JSON_NULL.search(block) is None
            return nulls_are_missing

        for h in names:
            col = table.column(h)
            pred = traces.split_pred_key(h) if "(" in h else None
            if (pred[0] if pred is not None else h) not in self.read_names:
                if h not in vouched:
                    raise _Exact("a key no property reads (its values not vouched for)")
                self._unread_key(h)
                continue
            if pred is not None:
                pname, arg = pred
                if not pa.types.is_boolean(col.type) and not pa.types.is_null(col.type):
                    raise _Exact('a predicate key not true/false')
                if pname in plain and pname not in s.predicates:
                    raise _Exact('a predicate given twice')  # or overwritten: the exact reader decides
                if not missing_ok(col):
                    raise _Exact('a null')
                if pname in s.predicates:
                    x = _bools(col)
                    if _arity(arg) != s.predicates[pname] and x.any():
                        raise _Exact("a predicate's arity")
                    if x.any():
                        self._require_domain(pname, {arg})
                    self._add_pred(columns, pname, arg, x)
            elif h in s.predicates and resolved is not None:
                for value, x in resolved[h].items():
                    self._add_pred(columns, h, value, x)
            elif h in s.predicates:
                if not missing_ok(col):
                    raise _Exact('a Boolean not true/false')
                self._json_list(columns, h, col)
            elif h in s.booleans:
                if not pa.types.is_boolean(col.type) or col.null_count:
                    raise _Exact('a null')
                columns[h] = col.to_numpy()
            elif h in s.numbers:
                columns[h] = _json_numbers(col, INT_LIMIT)
        for needed in s.booleans | s.numbers:
            if needed not in columns:
                raise _Exact('a missing signal')  # the exact reader reports it
        report_times = None
        if "time" in plain:
            col = table.column("time")
            times = _json_numbers(col, TIME_INT_LIMIT)
            if time_text is not None:  # the time as json reads it: 3 stays an int, 3.0 a float
                report_times = _JsonTexts(time_text)
            else:
                report_times = col.to_pylist() if pa.types.is_integer(col.type) \
                    else times.tolist()
        elif s.uses_time:
            raise _Exact('a missing time')
        return columns, times if s.uses_time else None, report_times

    def _json_list(self, columns, key, col):
        import pyarrow as pa

        t = col.type
        if not pa.types.is_list(t):
            if pa.types.is_null(t):
                return  # the key is missing from every line: no values
            raise _Exact('a predicate list not a list')
        item = t.value_type
        if pa.types.is_null(item):
            return  # only empty lists
        if self.schema.predicates[key] != 1 or not (
                pa.types.is_string(item) or pa.types.is_integer(item)):
            # tuples, Booleans (True == 1 in a Python set), nesting; and floats, which
            # the exact reader refuses (pyarrow also makes integers beyond int64 floats)
            raise _Exact('a predicate list of other values')
        col = col.combine_chunks()
        offsets = col.offsets.to_numpy()
        flat = col.values.slice(offsets[0], offsets[-1] - offsets[0])
        if flat.null_count:
            raise _Exact('a null predicate value')  # the exact reader refuses it
        if self.declared:
            self._require_domain(key, set(_arrow("unique", flat).to_pylist()))
        parents = np.repeat(np.arange(len(col)), np.diff(offsets))
        n = len(col)
        for c in self.module.PREDICATE_VALUES.get(key) or ():
            if isinstance(c, str) != pa.types.is_string(item):
                continue  # a JSON string never equals a number
            if not isinstance(c, str) and abs(c) >= 2**63:
                continue  # never an int64
            hit = _arrow("equal", flat, c).to_numpy(zero_copy_only=False)
            x = np.zeros(n, dtype=bool)
            x[parents[hit]] = True
            self._add_pred(columns, key, c, x)

    # ------------------------------------------------------------ shared

    def _see_first_line(self) -> None:
        """The exact reader over the block's first line alone, for what it
        does on a key's first sighting (the block follows its first line's
        template, so every key of the block is there): its error there, at
        that line, or its warning."""
        block = self.block
        first = block[:block.find(b"\n") + 1] or block
        self.unread.line_offset = self.block_line - 1
        try:
            for _ in traces.read_lines([first.decode("utf-8")], self.name, self.schema,
                                       "jsonl", self.unread):
                pass
        except TraceError as e:
            if e.line is not None:
                e.line += self.block_line - 1
            raise
        finally:
            self.unread.line_offset = 0

    def _unread_key(self, key) -> None:
        """A key no property reads, whose values the template reader vouched
        for: what the exact reader does with it then depends on the key alone
        (``UnreadKeys.see``: an error for an undeclared key, a warning once for
        a name near a read one, at its first place) and, with declarations, on
        ``validate_declared``, which checks only declared predicates' values.
        So the block goes to the exact reader while the key is not yet seen (it
        says its error or warning there; an undeclared key is never noted as
        seen), and with declarations unless the key is a declared signal."""
        if key not in self.unread.seen:
            self._see_first_line()
            if key not in self.unread.seen:  # UnreadKeys remembers that many
                raise _Exact("a key no property reads, beyond those remembered")
        if self.declared and (_declared_values(self.module) or {}).get(key) != ():
            raise _Exact("a declared predicate no property reads")

    def _require_domain(self, name, values) -> None:
        """_Exact when a value lies outside the declared domain of predicate
        ``name``: the exact reader reports it at its line."""
        if self.declared and values:
            try:
                validate_declared(self.module, {name: values}, self.name, None)
            except TraceError:
                raise _Exact('a value outside a declared domain') from None

    @staticmethod
    def _add_pred(columns, name, value, x):
        """Predicate ``name`` holds for ``value`` where x (OR with earlier
        columns for the same value: the exact readers take the union)."""
        table = columns.setdefault(name, {})
        table[value] = table[value] | x if value in table else x


def _maybe_blank(block: bytes) -> bool:
    """False when no line of ``block`` can be blank (the exact test is a regular
    expression, ten times slower than these searches)."""
    return any(x in block for x in (b"\n\n", b"\n ", b"\n\t", b"\n\r"))


# ---------------------------------------------------------------- JSON templates

_MAX_TEMPLATE_KEYS = 200
_WS = " \t"


class Template(NamedTuple):
    """A JSON object line cut at its colons (those outside strings): ``head``
    is the text before the first colon, and per later colon ``(start, end,
    key)``: the text after that colon is ``start + value + end`` up to the next
    colon (or the line's end, without its newline), ``key`` the top-level key
    the value belongs to (None for a key of a nested object). A colon followed
    by an object has ``start`` None: ``end`` is then all of the text up to the
    next colon (the object's opening and first key)."""

    keys: list[str]  # the top-level keys, in order
    head: str
    cells: list[tuple[str | None, str, str | None]]
    after_quotes: bool  # whether each colon is written right after its key's closing quote


def json_template(line: str) -> Template | None:
    """The template of a JSON object line; None when the line is not one (or
    has a key twice at any depth, a backslash: a quote is then never inside a
    string, a colon inside a value after which the value goes on past the
    next colon: an object inside a list, spaces after its closing brace, ...)."""
    if "\\" in line or not line.startswith("{"):
        return None
    text = line[:-1] if line.endswith("\n") else line
    if not text.endswith("}"):
        return None
    try:  # the keys as the exact reader decodes them (a raw control character is an error)
        obj = traces.JSON_DECODER.decode(line)
    except Exception:  # noqa: BLE001 - any refusal: the other readers say what it is
        return None
    if not isinstance(obj, dict) or not obj or len(obj) > _MAX_TEMPLATE_KEYS:
        return None
    colons: list[tuple[int, int]] = []  # (position, depth) of the colons outside strings
    in_string, depth = False, 0
    for i, c in enumerate(text):
        if c == '"':
            in_string = not in_string
        elif in_string:
            continue
        elif c in "{[":
            depth += 1
        elif c in "}]":
            depth -= 1
        elif c == ":":
            colons.append((i, depth))
    ends = [i for i, _ in colons[1:]] + [len(text)]
    decoder = json.JSONDecoder()
    keys: list[str] = []
    cells: list[tuple[str | None, str, str | None]] = []
    for (at, d), nxt in zip(colons, ends, strict=True):
        close = text.rindex('"', 0, at)
        key = text[text.rindex('"', 0, close) + 1:close] if d == 1 else None
        if key is not None:
            keys.append(key)
        i = at + 1
        while i < nxt and text[i] in _WS:
            i += 1
        if i < nxt and text[i] == "{":
            cells.append((None, text[at + 1:nxt], key))
            continue
        try:
            _, e = decoder.raw_decode(text, i)
        except ValueError:
            return None
        if e > nxt:
            return None
        cells.append((text[at + 1:i], text[e:nxt], key))
    if keys != list(obj):
        return None
    head = text[:colons[0][0]]
    if ":" in head or any(":" in (start or "") + end for start, end, _ in cells):
        return None  # a key with a colon: the mask would hide it
    return Template(keys, head, cells, all(text[i - 1] == '"' for i, _ in colons))


# A colon inside a string, while cutting a block at the colons, and a colon after a key
# while the others are masked (no block with either byte is masked: both are control
# characters, which JSON allows nowhere raw).
_MASK, _KEPT = "\x01", "\x02"


def _mask_string_colons(block: bytes) -> bytes | None:
    """The block with every colon not written right after a quote replaced by
    ``_MASK`` (for a template whose colons all follow their keys' closing
    quotes, as ``json.dumps`` writes them, these are the colons inside strings,
    bar one that starts a string); None when the block holds either byte.

    The mask only decides where the block is cut. Whatever it hides, a line
    is read only if its cuts give the template's literal text (which has no
    colon) around values that are each one JSON value once every mask is a
    colon again, so a line the mask cut wrongly is refused, never misread."""
    if _MASK.encode() in block or _KEPT.encode() in block:
        return None
    return block.replace(b'":', b'"' + _KEPT.encode()).replace(b":", _MASK.encode()).replace(
        _KEPT.encode(), b":")


# A JSON value of the kinds the check can vouch for without decoding it (a number; a
# string without quotes, backslashes or control characters but the mask; true, false,
# null; a flat list of these), as an RE2 pattern. An integer of more than 4300 digits,
# which Python's int() refuses, is longer than any cell matched against it
# (_MAX_VOUCHED_CELL).
_JSON_NUMBER = r"-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?"
_JSON_SCALAR = rf'(?:{_JSON_NUMBER}|"[^"\\:\x00\x02-\x1f]*"|true|false|null)'
_JSON_FLAT = rf"(?:{_JSON_SCALAR}|\[[ \t]*(?:{_JSON_SCALAR}(?:[ \t]*,[ \t]*{_JSON_SCALAR})*)?[ \t]*\])"

# The same, unmasked: a string may hold colons, but not first (``_read_whole_lines``)
_JSON_SCALAR_COLONS = (rf'(?:{_JSON_NUMBER}|"(?:[^"\\:\x00-\x1f][^"\\\x00-\x1f]*)?"'
                       r'|true|false|null)')
_JSON_FLAT_COLONS = (rf"(?:{_JSON_SCALAR_COLONS}|\[[ \t]*(?:{_JSON_SCALAR_COLONS}"
                     rf"(?:[ \t]*,[ \t]*{_JSON_SCALAR_COLONS})*)?[ \t]*\])")

_MAX_VOUCHED_CELL = traces.MAX_INT_DIGITS
# Values no property reads from which on a block's lines are checked whole (_whole_lines_ok)
_WHOLE_LINE_SLOTS = 4

# Distinct cells up to which a column no property reads is checked by the exact reader's
# own decoder, one distinct value at a time (beyond, by the pattern above first)
_DISTINCT_DECODED = 64


def _unread_values_ok(cells, start: str, end: str) -> bool:
    """Whether every cell is ``start + value + end`` with ``value`` a JSON text
    the exact reader's decoder reads without an error (the value of a key no
    property reads, or inside one: the exact reader only decodes it). Columns
    of few distinct cells are decoded by that decoder itself, distinct cell by
    distinct cell (which also refuses keys given twice and nesting too deep);
    others must match ``_JSON_FLAT`` between ``start`` and ``end`` (JSON's own
    grammar for numbers, strings, literals and flat lists; what it matches,
    json decodes without an error: the block is UTF-8, checked), or are decoded
    distinct cell by distinct cell as well."""
    encoded = _arrow("dictionary_encode", cells.combine_chunks())
    dictionary = encoded.dictionary
    if len(dictionary) > _DISTINCT_DECODED and _max_length(dictionary) <= _MAX_VOUCHED_CELL:
        pattern = f"^{re.escape(start)}{_JSON_FLAT}{re.escape(end)}$"
        if _all(_arrow("match_substring_regex", dictionary,
                       options=_compute().MatchSubstringOptions(pattern))):
            return True
    a, b = len(start), len(end)
    for cell in dictionary.to_pylist():
        if len(cell) < a + b or not (cell.startswith(start) and cell.endswith(end)):
            return False
        try:
            traces.JSON_DECODER.decode(cell[a:len(cell) - b].replace(_MASK, ":"))
        except Exception:  # noqa: BLE001 - whatever it is, the exact reader says it
            return False
    return True


def _compute():
    # pyarrow.compute builds a Python wrapper for each of its hundreds of functions
    # when imported (0.1-0.3 s of a check's start-up here); its kernels are called
    # by name instead
    import pyarrow._compute

    return pyarrow._compute


def _arrow(name: str, *args, options=None):
    """Arrow's compute function ``name`` on ``args``."""
    return _compute().call_function(name, list(args), options)


def _all(mask) -> bool:
    return _arrow("all", mask).as_py()


def _substring(pattern: str):
    return _compute().MatchSubstringOptions(pattern)


def _cast(x, target):
    return _arrow("cast", x, options=_compute().CastOptions.safe(target))


# pyarrow's JSON reader crashes (a C stack overflow, between 5 000 and 20 000 levels) on
# deeply nested values: blocks nested deeper than this go to the exact reader, which
# reports them at their line and column.
MAX_FAST_DEPTH = 1000


def _refuse_deep_nesting(block: bytes) -> None:
    """_Exact when some line may nest brackets more than MAX_FAST_DEPTH deep. Only a line
    longer than 2 * MAX_FAST_DEPTH bytes can; only then is the depth measured (brackets
    inside strings count too: that errs toward the exact reader)."""
    a = np.frombuffer(block, np.uint8)
    ends = np.flatnonzero(a == 10)
    if len(ends) and np.diff(ends, prepend=-1).max() <= 2 * MAX_FAST_DEPTH and (
            len(a) - ends[-1] <= 2 * MAX_FAST_DEPTH):
        return
    d = ((a == 91).view(np.int8) + (a == 123).view(np.int8)
         - (a == 93).view(np.int8) - (a == 125).view(np.int8))
    depth = np.cumsum(d, dtype=np.int64)
    # within a line, the depth reached is at most the spread of the running sum
    if len(depth) and int(depth.max()) - min(int(depth.min()), 0) > MAX_FAST_DEPTH:
        raise _Exact(f"values nested deeper than {MAX_FAST_DEPTH} levels")


def _gather(a: np.ndarray, first: np.ndarray, last: np.ndarray):
    """The bytes ``a[first[i]:last[i]]`` for every i, one after the other, and their
    offsets (None-free: a span with last < first is empty)."""
    lengths = np.maximum(last - first, 0)
    offsets = np.zeros(len(first) + 1, dtype=np.int64)
    np.cumsum(lengths, out=offsets[1:])
    index = np.repeat(first - offsets[:-1], lengths) + np.arange(offsets[-1])
    return a[index], offsets


def _arrow_input(block: bytes):
    """The block as an Arrow input stream over a copy in Arrow's own memory. Arrow's
    reader threads may let go of their slices of the input after the read has returned;
    a buffer backed by a Python object (``py_buffer``, a file object) must take the GIL
    to be released, which a thread cannot do while the interpreter shuts down: the
    process then aborts at exit ("terminate called without an active exception", exit
    status 134). The copy costs a few milliseconds a 4 MB block (7 ms on the loaded
    machine here, where pyarrow's parse of it takes about 30)."""
    import pyarrow as pa

    own = pa.allocate_buffer(len(block))
    np.frombuffer(own, np.uint8)[:] = np.frombuffer(block, np.uint8)
    return pa.BufferReader(own)


def _count_lines(block: bytes) -> int:
    """Lines as Python's text streams count them (LF, CRLF or a lone CR ends
    a line; a last line without an end counts)."""
    ends = block.count(b"\n")
    if b"\r" in block:
        ends += block.count(b"\r") - block.count(b"\r\n")
    return ends + (1 if block and block[-1:] not in (b"\n", b"\r") else 0)


def _arity(arg) -> int:
    return len(arg) if isinstance(arg, tuple) else 1


def _bools(col) -> np.ndarray:
    import pyarrow as pa

    if pa.types.is_null(col.type):
        return np.zeros(len(col), dtype=bool)
    x = col.to_numpy(zero_copy_only=False)  # nulls (missing keys) become None
    return x.astype(bool) if x.dtype == object else x


class _JsonTexts:
    """A column of JSON texts, each decoded when it is looked at."""

    def __init__(self, texts):
        self.texts = texts

    def __getitem__(self, i: int):
        return json.loads(self.texts[i].as_py())


# byte classes of JSON numbers (0: no byte of a number)
_DIGIT, _MINUS, _PLUS, _DOT, _EXP = 1, 2, 3, 4, 5
_NUMBER_BYTES = np.zeros(256, dtype=np.uint8)
_NUMBER_BYTES[ord("0"):ord("9") + 1] = _DIGIT
_NUMBER_BYTES[[ord("-"), ord("+"), ord("."), ord("e"), ord("E")]] = [_MINUS, _PLUS, _DOT,
                                                                    _EXP, _EXP]


def floats_are_json(data: np.ndarray, offsets: np.ndarray) -> bool:
    """Whether every text ``data[offsets[i]:offsets[i + 1]]``, each one that
    Arrow's text-to-float cast accepts, is a JSON number
    ``-?(0|[1-9][0-9]*)(\\.[0-9]+)?([eE][+-]?[0-9]+)?`` (ten times faster than
    pyarrow's regular expressions). Arrow's parser takes ``[+-]?``, digits with
    a dot anywhere among them and an optional exponent (``[eE][+-]?digits``),
    ``inf``, ``nan``, ``infinity``; JSON wants no letters but e and E, no plus
    sign in front, a digit on each side of the dot, and no leading zero, which
    is what is checked (tests/check/test_columnar.py compares the two grammars)."""
    if len(offsets) < 2:
        return True
    base = offsets[0]
    cls = _NUMBER_BYTES[data[base:offsets[-1]]]
    if not cls.all():
        return False  # a byte no number has: inf, nan
    starts, ends = offsets[:-1] - base, offsets[1:] - base - 1
    if (ends < starts).any():
        return False
    digit0 = starts + (cls[starts] == _MINUS)  # where the integer part starts
    if (digit0 > ends).any() or (cls[digit0] != _DIGIT).any() or (cls[ends] != _DIGIT).any():
        return False  # "+1", ".5", "-.5", "1."
    zero = (data[digit0 + base] == ord("0")) & (digit0 < ends)
    if (cls[digit0[zero] + 1] == _DIGIT).any():
        return False  # a leading zero: "01"
    # a dot is neither first nor last (above), so its neighbours are in its text
    dots = np.flatnonzero(cls == _DOT)
    return not ((cls[dots - 1] != _DIGIT) | (cls[dots + 1] != _DIGIT)).any()  # "1.e5"


def pa_array(texts: list[bytes]):
    """Byte strings as an Arrow string Array (the block is UTF-8, checked)."""
    import pyarrow as pa

    return pa.array(texts, pa.string())


def _max_length(arr) -> int:
    """The greatest length in bytes of a string Array's values (0 if empty)."""
    offsets = _offsets(arr)
    return int(np.diff(offsets).max()) if len(offsets) > 1 else 0


def _offsets(arr) -> np.ndarray:
    """The value offsets of a string or binary Array (int32)."""
    return np.frombuffer(arr.buffers()[1], dtype=np.int32)[arr.offset:arr.offset + len(arr) + 1]


def _template_numbers(cells, start: str, end: str):
    """The numbers of a column of cells ``start + number + end`` as float64 (and
    the numbers' texts, binary), None when a cell is not of that form with a JSON
    number. Arrow's text-to-float conversion is correctly rounded, as Python's
    float() is."""
    import pyarrow as pa

    if not _all(_arrow("and", _arrow("starts_with", cells, options=_substring(start)),
                       _arrow("ends_with", cells, options=_substring(end)))):
        return None
    a, b = len(start.encode()), len(end.encode())
    cells = _cast(cells, pa.binary()).combine_chunks()
    texts = _arrow("binary_slice", cells, options=_compute().SliceOptions(a, -b))
    offsets = _offsets(texts)
    # a cell shorter than start + end slices to an overlap, which is never a number:
    # lengths are checked against the cells'
    if (np.diff(offsets) != np.diff(_offsets(cells)) - a - b).any():
        return None
    buffer = texts.buffers()[2]
    data = np.zeros(0, dtype=np.uint8) if buffer is None else np.frombuffer(buffer, np.uint8)
    # Integers become floats too, as pyarrow's JSON reader's columns do in
    # _json_numbers, which refuses the integral values too big to mean the same
    # as a float; reports take the time from the text (_JsonTexts).
    try:
        numbers = _cast(texts, pa.float64())
    except pa.ArrowInvalid:
        return None
    return (numbers, texts) if floats_are_json(data, offsets) else None


def _json_numbers(col, int_limit: float) -> np.ndarray:
    """A JSON column of numbers as floats; _Exact for anything else, and for
    integral values too big to mean the same as a float (a JSON integer is a
    Python int in the exact path; pyarrow turns integers beyond int64 into
    floats silently)."""
    import pyarrow as pa

    if col.null_count or not (pa.types.is_integer(col.type) or pa.types.is_floating(col.type)):
        raise _Exact('a number not a number')
    x = col.to_numpy().astype(float, copy=False)
    if np.isnan(x).any():
        raise _Exact('NaN')
    big = np.abs(x) > int_limit
    if big.any() and (np.floor(x[big]) == x[big]).any():
        raise _Exact('an integer too big for a float')
    return x
