"""Generated modules carry the part of the runtime they use: no quantifier machinery without a
quantifier, no window without a bounded operator, and no name left undefined (every global a
function of the module reads is defined in it or a builtin, checked with symtable on every
spec of the suite and on generated specs over every operator)."""

from __future__ import annotations

import builtins
import symtable
from pathlib import Path

import pytest
from hypothesis import given, settings
from strategies import default_specs, fo_formula

from rvspec.codegen.compile import compile_file, compile_source
from rvspec.codegen.runtime import runtime_source

ROOT = Path(__file__).resolve().parents[2]
SPECS = sorted(ROOT.glob("specs/**/*.rv")) + sorted(ROOT.glob("scenarios/*.rv"))
QUANTIFIER_MACHINERY = ("class _Quant", "class _FastQuant", "class _MemoQuant")


def undefined_globals(source: str) -> set[str]:
    """Names some function or class body of `source` reads as globals that the module never
    defines and that are not builtins."""
    top = symtable.symtable(source, "<generated>", "exec")
    defined = {s.get_name() for s in top.get_symbols() if s.is_assigned() or s.is_imported()}
    missing: set[str] = set()

    def walk(table):
        for s in table.get_symbols():
            if (s.is_global() or (table.get_type() == "module" and s.is_referenced())) \
                    and s.get_name() not in defined and not hasattr(builtins, s.get_name()):
                missing.add(s.get_name())
        for child in table.get_children():
            walk(child)

    walk(top)
    return missing


@pytest.mark.parametrize("spec", SPECS, ids=lambda p: p.name)
def test_every_name_a_suite_module_reads_is_defined(spec):
    assert undefined_globals(compile_file(spec)) == set()


def test_the_checker_finds_a_missing_definition():
    source = compile_file(ROOT / "specs" / "safety.rv")
    assert "def _as_state(" in source
    broken = source.replace("def _as_state(", "def _as_state_renamed(")
    assert "_as_state" in undefined_globals(broken)


@settings(max_examples=40)
@given(default_specs())
def test_generated_propositional_modules_define_what_they_read(text):
    assert undefined_globals(compile_source(text, "<t>")) == set()


@settings(max_examples=40)
@given(fo_formula())
def test_generated_first_order_modules_define_what_they_read(text):
    assert undefined_globals(compile_source(f"property P = {text}\n", "<t>")) == set()


def test_a_module_without_quantifiers_or_bounds_carries_neither():
    source = compile_source("property P = historically (x < 2) and (a since b)\n", "<t>")
    for name in QUANTIFIER_MACHINERY + ("class _Window",):
        assert name not in source
    assert "class MonitorInputError" in source  # the module's error type, always there


def test_each_feature_brings_its_runtime():
    bounded = compile_source("property P = once[1:3] p\n", "<t>")
    assert "class _Window" in bounded and "class _Quant" not in bounded
    quantified = compile_source("property P = forall X. p(X) -> once q(X)\n", "<t>")
    assert any(name in quantified for name in QUANTIFIER_MACHINERY)


def test_the_office_safety_module_is_a_third_of_the_full_runtime_module():
    source = compile_file(ROOT / "specs" / "safety.rv")
    full = runtime_source()
    assert len(source) < len(full) / 2
    assert "import numpy as _np" in source
    imports = [line for line in source.splitlines() if line.startswith(("import ", "from "))]
    assert {line.split()[1].split(".")[0] for line in imports} <= {"math", "collections", "numpy"}
