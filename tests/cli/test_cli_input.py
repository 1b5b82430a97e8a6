"""The command line on bad input (issue 13): every command's bad arguments end in a message
and exit 2, never a traceback; a closed output pipe ends quietly; typos in trace keys are
warnings on stderr that leave the exit status alone; an empty trace is an error."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from rvspec.cli import EXIT_BROKEN_PIPE, main

ROOT = Path(__file__).resolve().parents[2]
SAFETY = ROOT / "specs" / "safety.rv"
ROUTES = ROOT / "specs" / "routes.rv"
OFFICE = ROOT / "scenarios" / "office.yaml"
OK_STEP = '{"orientation": 90, "inside": [], "dangerously_close": []}\n'


def cli(*args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input)


@pytest.fixture
def files(tmp_path):
    (tmp_path / "ok.jsonl").write_text(OK_STEP)
    (tmp_path / "empty.jsonl").write_text("")
    (tmp_path / "blank.jsonl").write_text("\n\n")
    (tmp_path / "header.csv").write_text("orientation,inside,dangerously_close\n")
    (tmp_path / "comments.log").write_text("# nothing but a comment\n")
    (tmp_path / "dir").mkdir()
    (tmp_path / "file").write_text("")
    return tmp_path


BAD_ARGUMENTS = [
    ("check", SAFETY),
    ("check", SAFETY, "--trace", "{t}/dir"),
    ("check", "{t}/dir", "--trace", "{t}/ok.jsonl"),
    ("check", SAFETY, "--trace", "{t}/ok.jsonl", "--input-format", "xml"),
    ("check", SAFETY, "--trace", "{t}/ok.jsonl", "--format", "yaml"),
    ("check", SAFETY, "--trace", "{t}/ok.jsonl", "-p", ""),
    ("check", SAFETY, "--trace", "{t}/ok.jsonl", "--bogus"),
    ("check", SAFETY, "--trace", "{t}/empty.jsonl"),
    ("check", SAFETY, "--trace", "{t}/blank.jsonl"),
    ("check", SAFETY, "--trace", "{t}/header.csv"),
    ("check", SAFETY, "--trace", "{t}/comments.log"),
    ("check", SAFETY, "--trace", "{t}/ok.jsonl", "--input-format", "csv"),
    ("check", SAFETY, "--trace", "{t}/ok.jsonl", "--input-format", "monpoly"),
    ("check", SAFETY, "--trace", "{t}/ok.jsonl", "--input-format", "dejavu"),
    ("check", ROUTES, "--route", ""),
    ("check", ROUTES, "--route", " , "),
    ("check", ROUTES, "--route", "D;D6A;A"),
    ("check", ROUTES, "--route", "D D6A A"),
    ("check", ROUTES, "--route", "D,\u0410"),
    ("check", ROUTES, "--route", "D,A\x00"),
    ("compile",),
    ("compile", "{t}/nothing.rv"),
    ("compile", "{t}/dir"),
    ("compile", SAFETY, "-o", "{t}/file"),
    ("simulate", "{t}/nothing.yaml"),
    ("simulate", "{t}/dir"),
    ("simulate", "{t}/ok.jsonl"),
    ("simulate", OFFICE, "--duration", "inf"),
    ("simulate", OFFICE, "--duration", "nan"),
    ("simulate", OFFICE, "--duration", "-1"),
    ("simulate", OFFICE, "--duration", "1e400"),
    ("simulate", OFFICE, "--duration", "ten"),
    ("simulate", OFFICE, "--out", "{t}/file"),
    ("nosuchcommand",),
]


@pytest.mark.parametrize("args", BAD_ARGUMENTS, ids=lambda a: " ".join(map(str, a))[-40:])
def test_bad_arguments_exit_2_with_a_message(args, files):
    r = cli(*[str(a).format(t=files) for a in args])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and "internal error" not in r.output
    assert r.output.strip()


def test_empty_trace_is_reported_clearly(files):
    r = cli("check", SAFETY, "--trace", files / "empty.jsonl")
    assert r.exit_code == 2
    assert r.stderr == (f"{files / 'empty.jsonl'}: error: the trace has no steps (the file "
                        "is empty, or holds only blank lines, comments or a header)\n")


def test_misspelt_key_is_a_warning_and_keeps_the_verdict(tmp_path):
    trace = tmp_path / "trace.jsonl"
    row = '{"orientation": 90, "inside": [], "dangerously_clsoe": ["obstacles"]}\n'
    trace.write_text(row * 3)
    # A spec without input declarations: specs/safety.rv declares its inputs, so there the
    # misspelt key is an error (tests/lang/test_declarations.py), not a warning.
    spec = tmp_path / "ca.rv"
    spec.write_text("def going_east = 75 < orientation < 105\n"
                    "property CA = never dangerously_close(obstacles)\n"
                    "property OWE = inside(eastway) implies going_east\n")
    r = cli("check", spec, "--trace", trace, "--format", "json")
    assert r.exit_code == 0, r.stderr
    assert r.stderr == (f"warning: trace key 'dangerously_clsoe' ({trace}:1:35) is read by no "
                        "property; did you mean 'dangerously_close'?\n")
    assert r.stdout.startswith("{")


def _closed_pipe(*args: str, stream: str = "stdout") -> tuple[int, bytes]:
    """Run rvspec with stdout (or stderr) a pipe whose reader has gone."""
    read, write = os.pipe()
    os.close(read)
    other = subprocess.PIPE
    kwargs = {"stdout": write, "stderr": other} if stream == "stdout" else \
        {"stdout": other, "stderr": write}
    p = subprocess.Popen([sys.executable, "-m", "rvspec.cli", *args], **kwargs)
    os.close(write)
    out, err = p.communicate(timeout=120)
    return p.returncode, (err if stream == "stdout" else out) or b""


def test_a_closed_output_pipe_ends_quietly(tmp_path):
    trace = tmp_path / "t.jsonl"
    trace.write_text(OK_STEP * 3)
    rc, other = _closed_pipe("check", str(SAFETY), "--trace", str(trace))
    assert rc == EXIT_BROKEN_PIPE and other == b"", other
    # an error message to a closed stderr, too
    rc, other = _closed_pipe("check", str(SAFETY), "--trace", str(tmp_path / "none.jsonl"),
                             stream="stderr")
    assert rc == EXIT_BROKEN_PIPE and other == b""
