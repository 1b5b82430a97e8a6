"""The docs stay true: README.md and docs/*.md are run.

Conventions for fenced blocks (docs/architecture.md, "Docs that run", says the same for
writers):

* ```` ```console ````: lines starting with ``$ `` are commands (a trailing ``\\`` continues
  one on the next line), run in order with bash in one scratch directory per document, which
  holds links to the checkout's ``specs/``, ``scenarios/``, ``tests/``, ``bench/``, ``docs/``
  and ``grammar/``. Every other line is expected output: each must appear, in order, in the
  command's stdout or in its stderr (each stream in order on its own), ``...`` inside a line
  matching anything. A command
  must exit with status 0, or with N when its output lines include ``[exit status N]``.
* ```` ```rv ````: a spec; it must compile. ```` ```json ```` (one JSON value, or JSON Lines)
  and ```` ```yaml ```` must parse; ```` ```python ```` must be valid Python.
* HTML comments on the lines just before a fence change it:
  ``<!-- file: NAME -->`` also writes the block to NAME in the scratch directory (so a later
  command can use it); ``<!-- error -->`` on an ``rv`` block: it must fail to compile with a
  located error; ``<!-- deep -->`` on a console block: its commands take minutes and run only
  with ``python -m pytest -m deep tests/docs``; ``<!-- not run -->``: the block is only read.
* Every block and every inline code span is read for commands too, run or not: each
  ``rvspec SUB ...`` must name a subcommand and only options it has; each ``python -m
  bench.NAME`` or ``python bench/NAME.py`` a benchmark that has the options given; each
  path into the checkout (``rvspec/...``, ``specs/...``, ``tests/...``, ...) must exist, and
  each dotted name such as ``rvspec.nav.sim.audit`` must import.

**Shortened in CI.** ``rvspec simulate`` and ``rvspec sweep`` commands run with at most
``--duration 20`` (appended, or lowered), and a sweep with at most its first two seeds, so
that the whole file costs about a minute of CPU; the deep test runs them as written.

Relative links in the documents must point at files that exist.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINKED_DIRS = ("specs", "scenarios", "tests", "bench", "docs", "grammar")

# Written on other branches at the same time as these docs; the README's map links them.
# Once they have landed, they are ordinary files and this list can go.

CI_DURATION = 20.0
CI_SEEDS = 2
COMMAND_TIMEOUT = 600


@dataclass
class Block:
    doc: Path
    line: int  # of the opening fence, 1-based
    lang: str
    text: str
    marks: dict = field(default_factory=dict)

    @property
    def where(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


_FENCE = re.compile(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)")
_MARK = re.compile(r"^\s*<!--\s*(file:\s*(?P<file>\S+)|(?P<flag>error|deep|not run))\s*-->\s*$")


def blocks(doc: Path) -> list[Block]:
    """The fenced blocks of a Markdown file, each with the marks of the comment before it."""
    lines = doc.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence, lang = m.group(1), m.group(2), m.group(3)
        marks = {}
        k = i - 1
        while k >= 0 and (mk := _MARK.match(lines[k])):
            if mk.group("file"):
                marks["file"] = mk.group("file")
            else:
                marks[mk.group("flag")] = True
            k -= 1
        j = i + 1
        body = []
        while j < len(lines) and not lines[j].strip().startswith(fence):
            body.append(lines[j][len(indent):] if lines[j].startswith(indent) else lines[j])
            j += 1
        if j == len(lines):
            raise AssertionError(f"{doc.relative_to(ROOT)}:{i + 1}: a fence that is never closed")
        out.append(Block(doc, i + 1, lang.lower(), "\n".join(body) + "\n", marks))
        i = j + 1
    return out


def prose(doc: Path) -> str:
    """The text of a Markdown file outside its fenced blocks."""
    keep, inside, fence = [], False, ""
    for line in doc.read_text(encoding="utf-8").splitlines():
        m = _FENCE.match(line)
        if m and not inside:
            inside, fence = True, m.group(2)
            continue
        if inside and line.strip().startswith(fence):
            inside = False
            continue
        if not inside:
            keep.append(line)
    return "\n".join(keep)


def inline_code(doc: Path) -> list[str]:
    return re.findall(r"`([^`\n]+)`", prose(doc))


# --------------------------------------------------------------------------- commands


@dataclass
class Command:
    text: str
    expected: list[str]
    status: int
    line: int


def console_commands(block: Block) -> list[Command]:
    cmds: list[Command] = []
    lines = block.text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("$ "):
            text = line[2:]
            while text.endswith("\\") and i + 1 < len(lines):
                i += 1
                text = text[:-1] + " " + lines[i].strip()
            cmds.append(Command(text, [], 0, block.line + 1 + i))
        elif line.strip() and cmds:
            m = re.fullmatch(r"\[exit status (\d+)\]", line.strip())
            if m:
                cmds[-1].status = int(m.group(1))
            else:
                cmds[-1].expected.append(line.rstrip())
        i += 1
    return cmds


def shorten(command: str) -> str:
    """The CI form of a command: simulations and sweeps cut to CI_DURATION s, CI_SEEDS seeds."""
    if not re.search(r"\brvspec\s+(simulate|sweep)\b", command):
        return command
    m = re.search(r"--duration[ =](\S+)", command)
    if m:
        short = min(float(m.group(1)), CI_DURATION)
        command = command[:m.start()] + f"--duration {short:g}" + command[m.end():]
    else:
        command += f" --duration {CI_DURATION:g}"
    m = re.search(r"--seeds[ =](\S+)", command)
    if m:
        seeds: list[int] = []
        for part in m.group(1).split(","):
            a, _, b = part.partition("-")
            seeds.extend(range(int(a), int(b or a) + 1))
        command = (command[:m.start()] + "--seeds " + ",".join(map(str, seeds[:CI_SEEDS]))
                   + command[m.end():])
    return command


def matches(expected: list[str], *outputs: str) -> str | None:
    """None when every expected line appears in order in the outputs, else the first missing.

    Each output (stdout, stderr) is searched in order on its own, since how the two interleave
    in a terminal depends on buffering: an expected line is looked for after the last line
    matched in stdout, else after the last one matched in stderr."""
    streams = [[ln.rstrip() for ln in out.splitlines()] for out in outputs]
    cursors = [0] * len(streams)
    for want in expected:
        pattern = re.compile(".*".join(re.escape(p) for p in want.strip().split("...")))
        for n, lines in enumerate(streams):
            k = next((k for k in range(cursors[n], len(lines)) if pattern.search(lines[k])), None)
            if k is not None:
                cursors[n] = k + 1
                break
        else:
            return want
    return None


@pytest.fixture(scope="module")
def tool_path(tmp_path_factory) -> str:
    """PATH with this interpreter's `python` and an `rvspec` first."""
    bindir = Path(sys.executable).parent
    if (bindir / "rvspec").exists() and (bindir / "python").exists():
        return f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"
    shim = tmp_path_factory.mktemp("bin")
    (shim / "rvspec").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m rvspec.cli "$@"\n')
    (shim / "python").write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
    for f in ("rvspec", "python"):
        (shim / f).chmod(0o755)
    return f"{shim}{os.pathsep}{os.environ.get('PATH', '')}"


def run_document(doc: Path, workdir: Path, path_env: str, deep: bool) -> int:
    """Write the document's files and run its console blocks in order; how many commands ran."""
    for name in LINKED_DIRS:
        (workdir / name).symlink_to(ROOT / name, target_is_directory=True)
    env = dict(os.environ, PATH=path_env, MPLBACKEND="Agg",
               RVSPEC_CACHE_DIR=str(workdir / ".cache"), PYTHONPATH="")
    ran = 0
    for block in blocks(doc):
        if "not run" in block.marks:
            continue
        if "file" in block.marks:
            target = workdir / block.marks["file"]
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(block.text, encoding="utf-8")
        if block.lang != "console" or ("deep" in block.marks and not deep):
            continue
        for cmd in console_commands(block):
            text = cmd.text if deep else shorten(cmd.text)
            proc = subprocess.run(["bash", "-c", text], cwd=workdir, env=env,
                                  capture_output=True, text=True, timeout=COMMAND_TIMEOUT)
            output = proc.stdout + proc.stderr
            where = f"{doc.relative_to(ROOT)}:{cmd.line}: $ {text}"
            assert proc.returncode == cmd.status, (
                f"{where}\nexit status {proc.returncode}, the doc says {cmd.status}\n{output}")
            missing = matches(cmd.expected, proc.stdout, proc.stderr)
            assert missing is None, f"{where}\nexpected output line not found: {missing!r}\n{output}"
            ran += 1
    return ran


def _doc_id(doc: Path) -> str:
    return str(doc.relative_to(ROOT))


@pytest.mark.parametrize("doc", DOCS, ids=_doc_id)
def test_commands_run(doc, tmp_path, tool_path):
    """Every console block of the document runs and prints what the document says."""
    run_document(doc, tmp_path, tool_path, deep=False)


@pytest.mark.deep
@pytest.mark.parametrize("doc", DOCS, ids=_doc_id)
def test_commands_run_in_full(doc, tmp_path, tool_path):
    """The same, unshortened, with the blocks marked deep (benchmarks, long sweeps)."""
    run_document(doc, tmp_path, tool_path, deep=True)


def test_the_readme_keeps_the_two_setup_commands():
    """The README's two set-up commands: the main job and the tests, which .ci/run runs."""
    sh = [b for b in blocks(ROOT / "README.md") if b.lang == "sh"][0].text
    main_job = ("python3 -m venv .venv && .venv/bin/pip install -q -e . && "
                ".venv/bin/rvspec simulate scenarios/office.yaml --out out")
    tests = ("python3 -m venv .venv && .venv/bin/pip install -q -e '.[test]' && "
             ".venv/bin/python -m pytest")
    assert main_job in sh and tests in sh
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pip install -q -e '.[test]'" in ci and ".venv/bin/python -m pytest" in ci


def test_convention_parsing():
    """The parts of the harness that decide what runs (so a doc cannot pass by not running)."""
    b = Block(ROOT / "README.md", 1, "console",
              "$ rvspec check a.rv \\\n    --trace t.jsonl\nOWE: VIOLATED at step 3\n"
              "[exit status 1]\n$ ls\n")
    cmds = console_commands(b)
    assert [c.text for c in cmds] == ["rvspec check a.rv  --trace t.jsonl", "ls"]
    assert cmds[0].expected == ["OWE: VIOLATED at step 3"] and cmds[0].status == 1
    assert cmds[1].status == 0
    assert shorten("rvspec simulate s.yaml --out o") == "rvspec simulate s.yaml --out o --duration 20"
    assert shorten("rvspec sweep s.yaml --seeds 0-19 --duration 120 --out o") == \
        "rvspec sweep s.yaml --seeds 0,1 --duration 20 --out o"
    assert shorten("rvspec check a.rv --trace t") == "rvspec check a.rv --trace t"
    assert matches(["a ... c", "d"], "x a b c\nd\n") is None
    assert matches(["d", "a"], "a\nd\n") == "a"
    assert matches(["out", "warning"], "out\n", "warning\n") is None
    assert matches(["warning", "out"], "out\n", "warning\n") is None
    assert matches(["b", "a"], "a\nb\n", "") == "a"


# --------------------------------------------------------------------------- blocks


def _all_blocks() -> list[Block]:
    return [b for doc in DOCS for b in blocks(doc)]


def _rv_blocks() -> list[Block]:
    return [b for b in _all_blocks() if b.lang == "rv" and "not run" not in b.marks]


@pytest.mark.parametrize("block", _rv_blocks(), ids=lambda b: b.where)
def test_spec_examples_compile(block):
    from rvspec.codegen.compile import compile_source
    from rvspec.errors import RvspecError

    if "error" in block.marks:
        with pytest.raises(RvspecError) as info:
            compile_source(block.text, block.where)
        assert info.value.location(), f"{block.where}: the error has no location"
    else:
        compile_source(block.text, block.where)


def test_data_examples_parse():
    """JSON (one value or JSON Lines), YAML and Python blocks are well formed."""
    for b in _all_blocks():
        if "not run" in b.marks:
            continue
        if b.lang in ("json", "jsonl"):
            try:
                json.loads(b.text)
            except json.JSONDecodeError:
                for line in b.text.splitlines():
                    if line.strip():
                        json.loads(line)
        elif b.lang == "yaml":
            yaml.safe_load(b.text)
        elif b.lang == "python":
            compile(b.text, b.where, "exec")


# --------------------------------------------------------------------------- names


def _command_lines(paths_only: bool = False) -> list[tuple[str, str]]:
    """(where, text) of every line of every block and every inline code span; with
    `paths_only`, not of the blocks marked not run (quoted output, error messages)."""
    out = []
    for doc in DOCS:
        for b in blocks(doc):
            if "not run" in b.marks and paths_only:
                continue
            for k, line in enumerate(b.text.splitlines()):
                out.append((f"{b.doc.relative_to(ROOT)}:{b.line + 1 + k}",
                            line[2:] if line.startswith("$ ") else line))
        for span in inline_code(doc):
            out.append((f"{doc.relative_to(ROOT)} (`{span}`)", span))
    return out


def _words(text: str) -> list[str]:
    try:
        return shlex.split(text, comments=True)
    except ValueError:
        return text.split()


_STOP = {"|", ";", "&&", "||", ">", "2>", "<"}


def _options_after(words: list[str], start: int) -> list[str]:
    opts = []
    for w in words[start:]:
        if w in _STOP:
            break
        if re.fullmatch(r"--?[A-Za-z][\w-]*(=.*)?", w):
            opts.append(w.split("=")[0])
    return opts


def test_commands_use_real_subcommands_and_options():
    from rvspec.cli import main

    problems = []
    for where, text in _command_lines():
        words = _words(text)
        for i, w in enumerate(words):
            if Path(w).name != "rvspec" or i + 1 >= len(words):
                continue
            sub = words[i + 1]
            if sub.startswith("-"):
                known = {o for p in main.params for o in p.opts} | {"--help", "-h", "--version"}
                bad = [o for o in _options_after(words, i + 1) if o not in known]
                problems += [f"{where}: rvspec has no option {o}" for o in bad]
                continue
            if not re.fullmatch(r"[a-z]+", sub) or sub in ("...",):
                continue
            cmd = main.commands.get(sub)
            if cmd is None:
                problems.append(f"{where}: rvspec has no command {sub!r}")
                continue
            known = {o for p in cmd.params for o in (*p.opts, *getattr(p, "secondary_opts", []))}
            known |= {"--help", "-h"}
            problems += [f"{where}: rvspec {sub} has no option {o}"
                         for o in _options_after(words, i + 2) if o not in known]
    assert not problems, "\n".join(problems)


def test_benchmark_commands_name_real_scripts_and_options():
    problems = []
    for where, text in _command_lines():
        words = _words(text)
        for i, w in enumerate(words):
            name = None
            if w == "-m" and i + 1 < len(words) and words[i + 1].startswith("bench."):
                name, start = words[i + 1][len("bench."):], i + 2
            elif re.fullmatch(r"(\w+/)?bench/\w+\.py", w) and i > 0 and "python" in words[i - 1]:
                name, start = Path(w).stem, i + 1
            if name is None or name.isupper():  # None, or a placeholder such as NAME
                continue
            script = ROOT / "bench" / f"{name}.py"
            if not script.exists():
                problems.append(f"{where}: no benchmark bench/{name}.py")
                continue
            source = script.read_text()
            problems += [f"{where}: bench/{name}.py has no option {o}"
                         for o in _options_after(words, start)
                         if f'"{o}"' not in source and o not in ("-h", "--help")]
    assert not problems, "\n".join(problems)


_REPO_PATH = re.compile(r"^(rvspec|specs|scenarios|tests|bench|docs|grammar)/[\w./-]*[\w/]$")


def test_paths_and_names_exist():
    """Paths into the checkout and dotted rvspec names that the docs mention exist."""
    problems = []
    for where, text in _command_lines(paths_only=True):
        for w in re.split(r"[\s,()`'\"=:\[\]]+", text):
            w = w.rstrip(".")
            if _REPO_PATH.match(w) and not any(c.isupper() for c in w.split("/")[0]):
                if "*" in w or "<" in w or re.search(r"/[A-Z]+(\.\w+)?$", w):
                    continue  # a pattern or a placeholder (bench/NAME.py)
                if not (ROOT / w).exists():
                    problems.append(f"{where}: {w} does not exist")
            elif re.fullmatch(r"rvspec(\.[A-Za-z_]\w*)+", w):
                if not _dotted_exists(w):
                    problems.append(f"{where}: {w} does not import")
    assert not problems, "\n".join(problems)


def _dotted_exists(name: str) -> bool:
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


# --------------------------------------------------------------------------- links


def test_relative_links_point_at_files():
    problems = []
    for doc in DOCS:
        for target in re.findall(r"\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)", prose(doc)):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            path = (doc.parent / target.split("#")[0]).resolve()
            if not path.exists():
                problems.append(f"{doc.relative_to(ROOT)}: link to {target}: no such file")
    assert not problems, "\n".join(problems)
