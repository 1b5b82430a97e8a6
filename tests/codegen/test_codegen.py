"""Code generation: the generated module is standalone (runs in a fresh
interpreter where rvspec cannot be imported, with the same verdicts), and
hostile identifiers, constants and file paths cannot change its behaviour or
run code. Checked by behaviour (verdicts against the reference, no side
effects), not only by looking at the text."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, note, settings
from hypothesis import strategies as st
from strategies import (
    DEFAULT_SIGNATURE,
    Signature,
    comparisons,
    constant_text,
    default_specs,
    formula_text,
    pred_atoms,
    traces,
)

from rvspec.codegen.compile import analyse, compile_source, load_source, load_spec_text
from rvspec.semantics import reference

# Names that collide with what the generated code uses (locals, slots, module
# globals, builtins) or are Python keywords; the spec grammar admits them all.
HOSTILE_NAMES = [
    "n", "state", "self", "v0", "v1", "i0", "i1", "x0", "p0", "m", "e", "k",
    "Monitor", "MonitorInputError", "_np", "_math", "_EMPTY", "_SETS", "_READERS",
    "_BATCH_NAMES", "PROPERTIES", "shape", "zeros", "inputs", "verdicts", "c_steps",
    "__import__", "__builtins__", "__class__", "__slots__", "__init__", "reset", "copy",
    "step", "batch", "class", "lambda", "import", "return", "None", "True", "False",
    "print", "exec", "eval", "os", "sys", "_s0", "_n", "_t",
]

# String constants that try to close a literal or a comment and run code.
HOSTILE_STRINGS = [
    "'); import os; os.system('touch PWNED') #",
    "\"); import os; os.system(\"touch PWNED\") #",
    "\\'; __import__('os').system('touch PWNED'); '",
    "''' + __import__('os').system('touch PWNED') + '''",
    '""" + str(__import__("os").system("touch PWNED")) + """',
    "\\n__import__('os').system('touch PWNED')",
    "{__import__('os').system('touch PWNED')}",
    "#", "\\", "\t", "a b", "",
]


@st.composite
def hostile_signature(draw):
    names = draw(st.lists(st.sampled_from(HOSTILE_NAMES), min_size=5, max_size=7,
                          unique=True))
    values = draw(st.lists(st.sampled_from(HOSTILE_STRINGS), min_size=1, max_size=3,
                           unique=True))
    return Signature(booleans=tuple(names[:2]), numbers=tuple(names[2:3]),
                     predicates={names[3]: (1, tuple(values)), names[4]: (2, (values[0], 7))},
                     time=False)


@st.composite
def hostile_case(draw):
    sig = draw(hostile_signature())
    leaves = st.one_of(
        st.sampled_from(sig.booleans),
        *[pred_atoms({n: a}, vals) for n, (a, vals) in sig.predicates.items()],
        comparisons(sig.numbers, max_leaves=2),
    )
    props = draw(st.lists(st.sampled_from(HOSTILE_NAMES), min_size=1, max_size=3, unique=True))
    body = "\n".join(f"property {p} = {draw(formula_text(leaves, seconds=False, max_leaves=5))}"
                     for p in props)
    return sig, body + "\n"


@settings(max_examples=40)
@given(hostile_case(), st.data())
def test_hostile_names_and_constants_keep_behaviour(tmp_path_factory, case, data):
    sig, text = case
    note(text)
    cwd = tmp_path_factory.mktemp("hostile")
    old = os.getcwd()
    os.chdir(cwd)
    try:
        source = compile_source(text, "hostile.rv")
        module = load_source(source)
        trace = data.draw(traces(sig, max_size=6))
        mon = module.Monitor()
        got = [mon.step(dict(s)) for s in trace]
        spec = analyse(text, "hostile.rv")
        assert module.PROPERTIES == tuple(p.name for p in spec.properties)
        for prop in spec.properties:
            assert [g[prop.name] for g in got] == reference.evaluate(prop.formula, trace)
        assert set(module.BOOLEAN_SIGNALS) <= set(sig.booleans)
        assert not any(cwd.iterdir()), "generated code had a side effect"
    finally:
        os.chdir(old)


def test_hostile_predicate_constant_is_data(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    evil = "'); import os; os.system('touch PWNED') #"
    text = f"property P = at({constant_text(evil)}) and not at(x)\n"
    m = load_spec_text(text)
    assert m.Monitor().step({"at": {evil}}) == {"P": True}
    assert m.Monitor().step({"at": {"x", evil}}) == {"P": False}
    assert m.Monitor().step({"at": {"')"}}) == {"P": False}
    v = m.Monitor().batch_verdicts({"at": {evil: np.array([[True, False]])}})
    assert v["P"].tolist() == [[True, False]]
    assert list(tmp_path.iterdir()) == []


def test_python_keywords_and_builtins_as_signal_names():
    text = ("property class = lambda and not None\n"
            "property __import__ = self > n + state\n")
    m = load_spec_text(text)
    assert m.PROPERTIES == ("class", "__import__")
    mon = m.Monitor()
    assert mon.step({"lambda": True, "None": False, "self": 3.0, "n": 1.0, "state": 1.0}) == {
        "class": True, "__import__": True}
    assert mon.step({"lambda": True, "None": True, "self": 2.0, "n": 1.0, "state": 1.0}) == {
        "class": False, "__import__": False}


@pytest.mark.parametrize("path", [
    "a\nb.rv",
    "line\r\nbreak\u2028sep\x85.rv",
    'tri"""ple.rv',
    "tri'''ple.rv",
    "back\\slash\\",
    "x.rv\n__import__('os').system('touch PWNED')\n#",
    "\"; import os; os.system('touch PWNED'); \".rv",
])
def test_hostile_spec_paths(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    source = compile_source("property P = p since q\n", path)
    ast.parse(source)  # valid Python
    m = load_source(source)
    assert m.SPEC_FILE == path
    mon = m.Monitor()
    assert [mon.step({"p": a, "q": b})["P"] for a, b in
            [(False, True), (True, False), (False, False)]] == [True, True, False]
    assert list(tmp_path.iterdir()) == []


def test_generated_module_imports_only_stdlib_and_numpy():
    source = compile_source(Path("specs/safety.rv").read_text(), "specs/safety.rv")
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module.split(".")[0])
    assert imported <= {"math", "collections", "numpy"}
    assert "rvspec" not in imported


def test_generation_is_deterministic():
    text = Path("specs/safety.rv").read_text()
    assert compile_source(text, "s.rv") == compile_source(text, "s.rv")


# ---------------------------------------------------------------- fresh interpreter


RUNNER = r"""
import json, sys
sys.path.insert(0, sys.argv[1])        # the generated module's directory
sys.path.append(sys.argv[2])           # numpy's site-packages (its .pth files are not run)
try:
    import rvspec  # noqa
except ImportError:
    rvspec_importable = False
else:
    rvspec_importable = True
import numpy as np
import gen_monitor as m
trace = json.loads(sys.stdin.read())
for s in trace:
    for k, v in list(s.items()):
        if isinstance(v, list):
            s[k] = frozenset(tuple(x) if isinstance(x, list) else x for x in v)
mon = m.Monitor()
steps = [mon.step(s) for s in trace]
print(json.dumps({"rvspec": rvspec_importable, "steps": steps, "file": m.__file__}))
"""


def _site_packages() -> str:
    return str(Path(np.__file__).resolve().parents[1])


def _run_fresh(module_dir: Path, trace) -> dict:
    runner = module_dir / "runner.py"
    runner.write_text(RUNNER)
    encoded = [{k: (sorted(v, key=repr) if isinstance(v, frozenset) else v)
                for k, v in s.items()} for s in trace]
    # -I: no PYTHONPATH, no user site, no script directory; -S: no site
    # packages, hence no editable-install hook that would find rvspec.
    out = subprocess.run([sys.executable, "-I", "-S", str(runner), str(module_dir),
                          _site_packages()], input=json.dumps(encoded), capture_output=True,
                         text=True, cwd=module_dir, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@settings(max_examples=5)
@given(default_specs(max_leaves=6), traces(DEFAULT_SIGNATURE, max_size=8))
def test_generated_module_runs_in_a_fresh_interpreter(tmp_path_factory, text, trace):
    d = tmp_path_factory.mktemp("fresh")
    (d / "gen_monitor.py").write_text(compile_source(text, "gen.rv"))
    result = _run_fresh(d, trace)
    assert result["rvspec"] is False, "rvspec must not be importable there"
    assert Path(result["file"]).parent == d
    module = load_spec_text(text)
    mon = module.Monitor()
    assert result["steps"] == [mon.step(s) for s in trace]


def test_safety_spec_in_a_fresh_interpreter(tmp_path):
    (tmp_path / "gen_monitor.py").write_text(
        compile_source(Path("specs/safety.rv").read_text(), "specs/safety.rv"))
    E = ["eastway"]
    trace = [{"orientation": 90.0, "inside": E, "dangerously_close": []},
             {"orientation": 120.0, "inside": E, "dangerously_close": []},
             {"orientation": 270.0, "inside": ["westway"], "dangerously_close": ["obstacles"]}]
    trace = [{k: (frozenset(v) if isinstance(v, list) else v) for k, v in s.items()}
             for s in trace]
    result = _run_fresh(tmp_path, trace)
    assert result["rvspec"] is False
    assert [s["OWE"] for s in result["steps"]] == [True, False, True]
    assert [s["CA"] for s in result["steps"]] == [True, True, False]
    assert [s["OWW"] for s in result["steps"]] == [True, True, True]


def test_line_map_points_back_to_the_spec():
    """Every mapped line of the generated module follows a comment naming the
    same spec line (the comments and LINE_MAP agree), and spans both files."""
    import re as _re

    from rvspec.codegen.compile import compile_file

    source = compile_file("specs/safety.rv")
    lines = source.splitlines()
    namespace: dict = {}
    exec(compile(source, "<gen>", "exec"), namespace)
    line_map = namespace["LINE_MAP"]
    assert len(line_map) > 20
    for gen_line, spec_line in line_map:
        back = gen_line - 1
        while not lines[back - 1].lstrip().startswith("# specs/safety.rv:"):
            back -= 1
        m = _re.search(r"# specs/safety.rv:(\d+):", lines[back - 1])
        named = int(m.group(1))
        assert spec_line == named, (gen_line, lines[gen_line - 1])
    spec_lines = Path("specs/safety.rv").read_text(encoding="utf-8").splitlines()
    mapped = {s for _, s in line_map}
    assert mapped >= {i for i, text in enumerate(spec_lines, 1) if text.startswith("property ")}
    assert mapped & {i for i, text in enumerate(spec_lines, 1) if text.startswith("def ")}


def test_predicate_values_name_what_the_spec_reads():
    from rvspec.codegen.compile import load_spec_text

    m = load_spec_text("property P = at(a) and at(b) or near(x, 2)\n"
                       "property Q = forall X. seen(X) -> at(c)")
    assert m.PREDICATE_VALUES == {"at": ("a", "b", "c"), "near": (("x", 2),), "seen": None}
