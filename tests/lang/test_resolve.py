"""Name resolution and type checking: what each name becomes, inlining of
definitions with parameters, and every kind of rejection with its message
(golden files tests/golden/resolve_*.txt; regenerate with
RVSPEC_REGEN_GOLDEN=1, see tests/conftest.py)."""

from __future__ import annotations

import pytest

from rvspec.codegen.compile import compile_source
from rvspec.errors import SpecError
from rvspec.lang import ir
from rvspec.lang.build import build
from rvspec.lang.passes.resolve import resolve


def resolved(text: str) -> ir.Spec:
    return resolve(build(text, "t.rv"), text)


def formula(text: str, prelude: str = ""):
    return resolved(prelude + f"property P = {text}\n").properties[0].formula


def test_names_become_signals_predicates_and_numbers():
    f = formula("p and at(a, 2) and x + 1 > y")
    assert f == ir.And((
        ir.BoolSignal("p"),
        ir.Pred("at", (ir.Value("a"), ir.Value(2))),
        ir.Compare(">", ir.Arith("+", ir.NumSignal("x"), ir.Number(1.0)), ir.NumSignal("y")),
    ))


def test_definitions_are_inlined_with_arguments():
    prelude = ("def going_east = 75 < orientation < 105\n"
               "def entered(X) = inside(X) and not previously inside(X)\n")
    f = formula("inside(eastway) implies (going_east since entered(eastway))", prelude)
    inside = ir.Pred("inside", (ir.Value("eastway"),))
    o = ir.NumSignal("orientation")
    assert f == ir.Implies(inside, ir.Since(
        ir.And((ir.Compare("<", ir.Number(75.0), o), ir.Compare("<", o, ir.Number(105.0)))),
        ir.And((inside, ir.Not(ir.Previously(inside))))))


def test_numeric_definitions_and_nested_calls():
    # parameters stand for constants (predicate arguments), not numbers
    prelude = "def speed = abs(v)\ndef fast = speed > 3\ndef both(A, B) = fast and at(A, B)\n"
    f = formula("both(k, 1)", prelude)
    assert f == ir.And((ir.Compare(">", ir.Abs(ir.NumSignal("v")), ir.Number(3.0)),
                        ir.Pred("at", (ir.Value("k"), ir.Value(1)))))


def test_definition_parameter_passed_on():
    prelude = "def a(X) = at(X)\ndef b(Y) = a(Y) or a(c)\n"
    assert formula("b(z)", prelude) == ir.Or((ir.Pred("at", (ir.Value("z"),)),
                                               ir.Pred("at", (ir.Value("c"),))))


def test_finite_domain_quantifier_resolves():
    f = formula("forall X in Z. at(X)", "domain Z = {a, 2}\n")
    assert f == ir.Quantifier("forall", "X", (ir.Value("a"), ir.Value(2)),
                              ir.Pred("at", (ir.Var("X"),)))


def test_unused_definition_is_still_checked():
    with pytest.raises(SpecError, match="a number is used here as a Boolean"):
        resolved("def bad = x + 1 and p\nproperty P = q\n")


def test_spec_keeps_property_order_and_spans():
    spec = resolved("property B = p\nproperty A = q\n")
    assert [p.name for p in spec.properties] == ["B", "A"]
    assert (spec.properties[1].span.line, spec.properties[1].span.column) == (2, 10)


RESOLVE_ERRORS = {
    "unknown_domain": "property P = forall X in zones. at(X)\n",
    "unknown_domain_with_known": "domain rooms = {a}\nproperty P = exists X in zones. at(X)\n",
    "wrong_arity": "def entered(X) = inside(X) and not previously inside(X)\n"
                   "property P = entered(a, b)\n",
    "wrong_arity_none": "def d = p\nproperty P = d(a)\n",
    "bool_definition_as_number": "def flag = p and q\nproperty P = flag + 1 > 0\n",
    "comparison_as_number": "property P = (x > 1) + 1 > 0\n",
    "true_as_number": "property P = true + 1 > 2\n",
    "predicate_as_number": "property P = at(a) > 1\n",
    "number_as_boolean": "property P = x + 1\n",
    "number_definition_as_boolean": "def speed = abs(v)\nproperty P = speed and p\n",
    "signal_as_both": "property P = p and p > 1\n",
    "recursion": "def a = b or p\ndef b = a\nproperty P = a\n",
    "self_recursion": "def a(X) = at(X) and a(X)\nproperty P = a(k)\n",
    "regex_in_formula": "property P = p ; q\n",
    "regex_star_in_formula": "property P = (p | q) and r\n",
    "regex_definition_as_formula": "def r = p ; q\nproperty P = r and p\n",
    "duplicate_property": "property P = p\nproperty P = q\n",
    "duplicate_definition_and_property": "def d = p\nproperty d = q\n",
    "value_as_formula": "def d(X) = X\nproperty P = d(a)\n",
    "value_ordered": "property P = forall X in {a, b}. X < 3\n",
    "domain_as_formula": "domain Z = {a}\nproperty P = Z\n",
    "predicate_two_arities": "property P = at(a) and at(a, b)\n",
}


@pytest.mark.parametrize("name", list(RESOLVE_ERRORS))
def test_resolve_error_golden(name, golden):
    text = RESOLVE_ERRORS[name]
    with pytest.raises(SpecError) as e:
        resolve(build(text, f"{name}.rv"), text)
    golden(f"resolve_{name}", e.value.format())


COMPILE_ERRORS = {
    "time_as_boolean": "property P = time\n",
}


@pytest.mark.parametrize("name", list(COMPILE_ERRORS))
def test_compile_error_golden(name, golden):
    """Errors raised after resolution, on the way to generated code."""
    with pytest.raises(SpecError) as e:
        compile_source(COMPILE_ERRORS[name], f"{name}.rv")
    golden(f"compile_{name}", e.value.format())
