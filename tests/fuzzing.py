"""Seeded mutations of input files and a sandbox that runs ``rvspec`` on them with limits.

Used by tests/check/test_fuzz_formats.py and bench/damaged_bags.py.

Mutations (each ``Mutation``: the new bytes, the family, and the byte ranges of the
original it touched, so a test can tell e.g. a change inside an MCAP chunk's data):
- binary: bit flips, 1-50 bytes changed, truncation, a block of noise or zeros, bytes
  inserted or deleted, a huge length or count written over a length field;
- text: the line edits and interesting tokens of test_fuzz_inputs, deep nesting, huge
  numbers and counts (a line repeated thousands of times), wrong encodings (UTF-16/32, a
  BOM, Latin-1, invalid UTF-8), bit flips and truncation.

The sandbox runs each case as ``rvspec ARGS`` through click's CliRunner in a worker
process whose address space is capped (``MEMORY_MARGIN`` above what it uses once rvspec
is imported) and whose every case has a timer of ``TIME_LIMIT`` CPU seconds (CPU, as the
machine may be shared); a case that outlives it, or a worker that stops answering for ten
times as long in wall time, is a hang (the worker is killed and a new one started). The outcome of a
case: ``verdict`` (exit 0 or 1), ``error`` (exit 2 with a message that names one of the
case's files), or a failure: ``internal`` (exit 3, a traceback, any other exit),
``unlocated`` (exit 2 naming none of the files), ``hang``, ``crash`` (the worker died).
"""

from __future__ import annotations

import json
import os
import random
import re
import select
import signal
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIME_LIMIT = 10.0  # CPU seconds per case (they take milliseconds to a second)
MEMORY_MARGIN = 768 * 2**20  # bytes a case may allocate beyond the worker's start
FAILURES = ("internal", "unlocated", "hang", "crash")

HUGE = (3_000_000_000, 2**31 - 1, 2**32 - 1, 2**63 - 1, 2**64 - 1, 2**40)


@dataclass(frozen=True)
class Mutation:
    data: bytes
    family: str
    touched: tuple[tuple[int, int], ...]  # [start, end) ranges of the original changed

    def inside(self, ranges) -> bool:
        """Whether every touched byte lies in one of ``ranges`` ([start, end) pairs)."""
        return bool(self.touched) and all(
            any(a <= s and e <= b for a, b in ranges) for s, e in self.touched)


# ---------------------------------------------------------------- binary mutations


# specs the trace fuzzers check their traces with: signals and a clock, events, no clock
SIGNAL_SPEC = ("property A = never (p and x > 3)\n"
               "property B = at(a) -> once link(a, b)\n"
               "property C = once[0s:2s] q or not p\n")
EVENT_SPEC = ("property A = never (p and at(c))\n"
              "property B = at(a) -> once link(a, b)\n"
              "property C = once[0s:3s] q or not p\n")
UNTIMED_SPEC = ("property A = never (p and at(c))\n"
                "property B = at(a) -> once link(a, b)\n")


def _flip(data: bytes, rng: random.Random):
    out = bytearray(data)
    touched = []
    for _ in range(rng.randint(1, 8)):
        i = rng.randrange(len(out))
        out[i] ^= 1 << rng.randrange(8)
        touched.append((i, i + 1))
    return bytes(out), touched


def _bytes(data: bytes, rng: random.Random):
    out = bytearray(data)
    touched = []
    for _ in range(rng.randint(1, 50)):
        i = rng.randrange(len(out))
        new = rng.randrange(256)
        if new == out[i]:
            new ^= 0xFF
        out[i] = new
        touched.append((i, i + 1))
    return bytes(out), touched


def _truncate(data: bytes, rng: random.Random):
    i = rng.randrange(len(data))
    return data[:i], [(i, len(data))]


def _block(data: bytes, rng: random.Random, noise: bool):
    n = min(len(data), rng.choice([16, 64, 256, 4096]))
    i = rng.randrange(len(data) - n + 1)
    block = bytes(rng.randrange(256) for _ in range(n)) if noise else bytes(n)
    if block == data[i:i + n]:
        block = bytes(b ^ 0xFF for b in block)
    return data[:i] + block + data[i + n:], [(i, i + n)]


def _insert(data: bytes, rng: random.Random):
    i = rng.randrange(len(data) + 1)
    block = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
    return data[:i] + block + data[i:], [(i, len(data))]  # shifts everything after i


def _delete(data: bytes, rng: random.Random):
    i = rng.randrange(len(data))
    j = min(len(data), i + rng.randint(1, 64))
    return data[:i] + data[j:], [(i, len(data))]


def _huge(data: bytes, rng: random.Random, fields=()):
    """A huge value written over a length field (one of ``fields``: (offset, width)) or
    over 4 or 8 bytes anywhere."""
    if fields and rng.random() < 0.8:
        offset, width = rng.choice(fields)
    else:
        width = rng.choice([4, 8])
        offset = rng.randrange(max(1, len(data) - width + 1))
    value = rng.choice(HUGE + (len(data) + rng.randint(1, 1000),)) % (1 << (8 * width))
    new = value.to_bytes(width, "little")
    if new == data[offset:offset + width]:
        new = (value ^ 1).to_bytes(width, "little")
    return data[:offset] + new + data[offset + width:], [(offset, offset + width)]


BINARY_FAMILIES = ("flip", "bytes", "truncate", "noise", "zeros", "insert", "delete", "huge")


def mutate_binary(data: bytes, rng: random.Random, fields=()) -> Mutation:
    """One seeded binary mutation of ``data``; ``fields``: (offset, width) of length
    fields to aim the huge values at."""
    family = rng.choice(BINARY_FAMILIES)
    if family == "flip":
        out, touched = _flip(data, rng)
    elif family == "bytes":
        out, touched = _bytes(data, rng)
    elif family == "truncate":
        out, touched = _truncate(data, rng)
    elif family in ("noise", "zeros"):
        out, touched = _block(data, rng, family == "noise")
    elif family == "insert":
        out, touched = _insert(data, rng)
    elif family == "delete":
        out, touched = _delete(data, rng)
    else:
        out, touched = _huge(data, rng, fields)
    return Mutation(out, family, tuple(touched))


# ---------------------------------------------------------------- text mutations

INTERESTING = [b'"', b"(", b")", b",", b";", b"@", b"[", b"]", b"{", b"}", b"\n", b"\\", b"#",
               b" ", b"\t", b"\r", b"0", b"7", b"-", b".", b"e", b"x", b"p", b"\xff", b"\xc3",
               b"\x00", "\u0410".encode(), "\u00e9".encode(), b"true", b"null", b"NaN",
               b"1e400", b"9" * 5000, b"[" * 3000, b"visit", b"lnik", b"&a", b"*a", b"!!python",
               b"<<: *a", b"~", b":", b"- ", b"'", b"%", b"\xef\xbb\xbf"]

NESTING = [b"[" * 20000, b"{" * 20000, b"(" * 5000, b"[a, " * 5000, b"{a: " * 5000,
           b"- " * 5000, b"not " * 5000, b"once " * 3000, b"(p and " * 3000,
           b"a:\n" + b"".join(b" " * k + b"a:\n" for k in range(1, 400))]


def mutate_edit(data: bytes, rng: random.Random) -> bytes:
    """One to three random edits: insert, delete, replace, duplicate or drop a line,
    truncate (test_fuzz_inputs' mutation)."""
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(6)
        i = rng.randrange(len(data) + 1)
        if op == 0:
            data = data[:i] + rng.choice(INTERESTING) + data[i:]
        elif op == 1 and data:
            data = data[:i] + data[i + rng.randint(1, 4):]
        elif op == 2 and data:
            data = data[:i] + rng.choice(INTERESTING) + data[i + 1:]
        elif op == 3:
            lines = data.split(b"\n")
            j = rng.randrange(len(lines))
            lines.insert(j, lines[j])
            data = b"\n".join(lines)
        elif op == 4:
            lines = data.split(b"\n")
            del lines[rng.randrange(len(lines))]
            data = b"\n".join(lines)
        else:
            data = data[:i]
    return data


def garbage(rng: random.Random) -> bytes:
    return b"".join(rng.choice(INTERESTING) if rng.random() < 0.5 else
                    bytes([rng.randrange(256)]) for _ in range(rng.randint(0, 80)))


def _encoding(data: bytes, rng: random.Random) -> bytes:
    text = data.decode("utf-8", errors="replace")
    how = rng.randrange(6)
    if how == 0:
        return text.encode("utf-16")
    if how == 1:
        return text.encode("utf-32-le")
    if how == 2:
        return b"\xef\xbb\xbf" + data
    if how == 3:
        return (text + "\u00e9t\u00e9").encode("latin-1", errors="replace")
    if how == 4:
        i = rng.randrange(len(data) + 1)
        return data[:i] + rng.choice([b"\xff\xfe", b"\xc3", b"\xed\xa0\x80", b"\x80"]) + data[i:]
    return data.replace(b"\n", b"\r")


def _huge_text(data: bytes, rng: random.Random) -> bytes:
    lines = data.split(b"\n")
    j = rng.randrange(len(lines))
    if rng.random() < 0.5:  # a huge count: one line many times
        lines[j:j + 1] = [lines[j]] * rng.choice([200, 2000])
        return b"\n".join(lines)
    numbers = list(re.finditer(rb"\d+(\.\d+)?", data))
    big = rng.choice([b"9" * 5000, b"1e400", b"-1e400", b"1" + b"0" * 400, b"nan", b"inf",
                      str(2**64).encode(), b"0x" + b"f" * 40])
    if not numbers:
        return data + big
    m = rng.choice(numbers)
    return data[:m.start()] + big + data[m.end():]


TEXT_FAMILIES = ("edit", "edit", "edit", "nesting", "huge", "encoding", "flip", "truncate",
                 "garbage")


def mutate_text(data: bytes, rng: random.Random) -> Mutation:
    """One seeded text mutation of ``data``."""
    family = rng.choice(TEXT_FAMILIES)
    if family == "edit" or not data:
        return Mutation(mutate_edit(data, rng), "edit", ())
    if family == "nesting":
        i = rng.randrange(len(data) + 1)
        return Mutation(data[:i] + rng.choice(NESTING) + data[i:], family, ())
    if family == "huge":
        return Mutation(_huge_text(data, rng), family, ())
    if family == "encoding":
        return Mutation(_encoding(data, rng), family, ())
    if family == "flip":
        out, touched = _flip(data, rng)
        return Mutation(out, family, tuple(touched))
    if family == "truncate":
        out, touched = _truncate(data, rng)
        return Mutation(out, family, tuple(touched))
    return Mutation(garbage(rng), family, ())


# ---------------------------------------------------------------- MCAP layout


MCAP_MAGIC = b"\x89MCAP0\r\n"


def mcap_layout(data: bytes):
    """(chunk data ranges, length fields) of a well-formed MCAP file: the [start, end)
    of each chunk's (compressed) records, and (offset, width) of every record's length
    and of the chunk's size fields, read here independently of rvspec's reader."""
    chunks, fields = [], []
    pos = len(MCAP_MAGIC)
    while pos + 9 <= len(data) - len(MCAP_MAGIC):
        op = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        fields.append((pos + 1, 8))
        body = pos + 9
        if op == 0x06:
            fields.append((body + 16, 8))  # uncompressed size
            (n,) = struct.unpack_from("<I", data, body + 28)
            fields.append((body + 28, 4))  # compression string's length
            records = body + 32 + n + 8
            fields.append((records - 8, 8))  # records' (compressed) length
            chunks.append((records, body + length))
        pos = body + length
        if op == 0x02:
            break
    return chunks, fields


# ---------------------------------------------------------------- the sandbox


@dataclass
class Outcome:
    kind: str  # verdict, error, or one of FAILURES
    code: int | None
    message: str  # the first lines of stderr (or the reason of a failure)
    seconds: float

    @property
    def failed(self) -> bool:
        return self.kind in FAILURES


@dataclass
class Case:
    """``rvspec ARGV``, or with ``call`` ("module:function") that reader called on ARGV
    (for readers no command reaches on its own); ``errors``: the names of the exception
    classes ``call`` reports bad input with."""

    argv: list[str]
    files: tuple[str, ...]  # the files an error may name (as given in argv)
    cwd: str | None = None
    call: str | None = None
    errors: tuple[str, ...] = ()
    dirs: tuple[str, ...] = ()  # an error may also name any file in these (one the input names)


_PRELOAD = ("rvspec.cli", "rvspec.check.bags", "rvspec.check.run", "rvspec.check.traces",
            "rvspec.check.columnar", "rvspec.check.cache", "rvspec.codegen.compile",
            "rvspec.nav.model.scenario", "rvspec.nav.model.world",
            "rvspec.nav.trajectory.labelling", "rosbags.highlevel", "rosbags.typesys",
            "rosbags.rosbag1", "rosbags.rosbag2", "sqlite3", "yaml", "lark")


class _CaseTimeout(BaseException):
    """Raised by the case timer; a BaseException so that no ``except Exception`` in the
    code under test can swallow it."""


def _vm_size() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


def _call(request) -> dict:
    """A reader called directly: its result a verdict (code 0), a reported error code 2
    with the message on stderr, anything else an internal error."""
    import importlib

    module, name = request["call"].split(":")
    fn = getattr(importlib.import_module(module), name)
    try:
        fn(*request["argv"])
    except Exception as e:  # noqa: BLE001 - sorted below
        from rvspec.errors import RvspecError

        known = isinstance(e, RvspecError) or any(
            c.__name__ in request.get("errors", ()) for c in type(e).__mro__)
        if not known:
            return {"code": 3, "exception": f"{type(e).__name__}: {e}"[:2000]}
        text = e.format() if isinstance(e, RvspecError) else str(e)
        return {"code": 2, "stderr": text[:65536], "stdout": ""}
    return {"code": 0, "stderr": "", "stdout": ""}


def _warm_up(main) -> None:
    """Check a small JSON Lines and CSV trace by the columnar fast path once, so that the
    address space pyarrow's memory pool reserves is part of the worker's start, not of
    the first case's growth."""
    import tempfile

    from click.testing import CliRunner

    with tempfile.TemporaryDirectory() as d:
        spec, jsonl, csv = (os.path.join(d, n) for n in ("s.rv", "t.jsonl", "t.csv"))
        with open(spec, "w") as f:
            f.write("property A = historically (x < 2)\n")
        with open(jsonl, "w") as f:
            f.write('{"x": 1}\n' * 100)
        with open(csv, "w") as f:
            f.write("x\n" + "1\n" * 100)
        for trace in (jsonl, csv):
            CliRunner().invoke(main, ["check", spec, "--trace", trace])


def _worker(time_limit: float, margin: int) -> None:  # pragma: no cover - a subprocess
    import importlib
    import resource

    from click.testing import CliRunner

    for name in _PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    from rvspec.cli import main

    _warm_up(main)
    base = _vm_size()
    if margin:
        resource.setrlimit(resource.RLIMIT_AS, (base + margin, base + margin))

    def on_alarm(signum, frame):
        raise _CaseTimeout

    # CPU time, not wall time: the machine may be shared, a case's own work is what counts
    signal.signal(signal.SIGPROF, on_alarm)
    out = sys.stdout
    sys.stdout = sys.stderr  # nothing but replies on the pipe
    for line in sys.stdin:
        request = json.loads(line)
        start = time.perf_counter()
        os.chdir(request.get("cwd") or ROOT)
        try:
            signal.setitimer(signal.ITIMER_PROF, time_limit)
            if request.get("call"):
                reply = _call(request)
            else:
                result = CliRunner().invoke(main, request["argv"])
                exc = result.exception
                reply = {"code": result.exit_code, "stderr": result.stderr[:65536],
                         "stdout": result.stdout[-2000:],
                         "exception": None if exc is None or isinstance(exc, SystemExit)
                         else f"{type(exc).__name__}: {exc}"[:2000]}
            signal.setitimer(signal.ITIMER_PROF, 0)
        except _CaseTimeout:
            reply = {"hang": True}
        except MemoryError:
            signal.setitimer(signal.ITIMER_PROF, 0)
            reply = {"code": None, "exception": "MemoryError outside the CLI"}
        reply["seconds"] = time.perf_counter() - start
        reply["grown"] = _vm_size() - base  # what earlier cases left behind (caches, modules)
        out.write(json.dumps(reply) + "\n")
        out.flush()


@dataclass
class Sandbox:
    """A worker process running cases one after the other (see the module docstring)."""

    time_limit: float = TIME_LIMIT
    memory_margin: int = MEMORY_MARGIN
    env: dict = field(default_factory=dict)
    _proc: subprocess.Popen | None = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _start(self):
        env = dict(os.environ, RVSPEC_CACHE_DIR="off", MPLBACKEND="Agg",
                   PYTHONPATH=os.pathsep.join([str(ROOT / "tests"), str(ROOT)]), **self.env)
        code = (f"import fuzzing; fuzzing._worker({self.time_limit!r}, "
                f"{self.memory_margin!r})")
        self._proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                      env=env, text=True, bufsize=1)

    def close(self):
        if self._proc is not None:
            self._proc.kill()
            self._proc.wait()
            self._proc = None

    def run(self, case: Case) -> Outcome:
        """The outcome of ``case``. A worker that has grown by half its margin (modules
        of compiled specs, library caches: cases run one after the other in it) is
        replaced, and a case that ran out of memory in a grown worker is run again in a
        fresh one, so that each case has the whole margin to itself."""
        fresh = self._proc is None
        outcome, grown = self._run(case)
        if grown > self.memory_margin // 2:
            self.close()
        if outcome.kind == "internal" and "MemoryError" in outcome.message and not fresh:
            self.close()
            outcome, _ = self._run(case)
        return outcome

    def _run(self, case: Case) -> tuple[Outcome, int]:
        if self._proc is None:
            self._start()
        proc = self._proc
        start = time.perf_counter()
        try:
            proc.stdin.write(json.dumps({"argv": case.argv, "cwd": case.cwd, "call": case.call,
                                         "errors": list(case.errors)}) + "\n")
            proc.stdin.flush()
        except BrokenPipeError:
            self.close()
            return Outcome("crash", None, "the worker died", 0.0), 0
        # the worker's own timer stops a case in Python code; this one a case stuck in C
        # (and the imports of a fresh worker)
        ready, _, _ = select.select([proc.stdout], [], [], self.time_limit * 10 + 60)
        line = proc.stdout.readline() if ready else None
        seconds = time.perf_counter() - start
        if not line:
            self.close()
            kind = "hang" if not ready else "crash"
            return Outcome(kind, None, f"no answer after {seconds:.1f} s", seconds), 0
        reply = json.loads(line)
        if reply.get("hang"):
            self.close()  # the case was interrupted anywhere: start afresh
            return Outcome("hang", None, f"over {self.time_limit} s", reply["seconds"]), 0
        return classify(case, reply), reply.get("grown", 0)


def classify(case: Case, reply: dict) -> Outcome:
    code, stderr = reply.get("code"), reply.get("stderr") or ""
    first = "\n".join(stderr.strip().splitlines()[:3])
    seconds = reply.get("seconds", 0.0)
    text = stderr + (reply.get("stdout") or "")
    if reply.get("exception") or code not in (0, 1, 2) or "Traceback (most recent" in text:
        return Outcome("internal", code, reply.get("exception") or first, seconds)
    if code in (0, 1):
        return Outcome("verdict", code, first, seconds)
    last = stderr.strip().splitlines()[-1:] or [""]
    error = next((ln for ln in stderr.splitlines() if ": error:" in ln or ln.startswith(
        case.files)), last[0])
    named = error.startswith(tuple(f"{f}:" for f in case.files)) or any(
        error.startswith(f"{d}/") and ": " in error[len(d):] for d in case.dirs)
    if not named:
        return Outcome("unlocated", code, first, seconds)
    return Outcome("error", code, error, seconds)
