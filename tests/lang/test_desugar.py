"""The rewriting passes: each preserves the reference semantics on random
formulas and traces, and each does the rewrite it promises on examples."""

from __future__ import annotations

import pytest
from hypothesis import given, note
from hypothesis import strategies as st
from strategies import (
    DEFAULT_SIGNATURE,
    default_leaves,
    formula_text,
    pred_atoms,
    spec_text,
    traces,
)

from rvspec.errors import SpecError
from rvspec.lang import ir
from rvspec.lang.build import build
from rvspec.lang.passes import desugar
from rvspec.lang.passes.resolve import resolve
from rvspec.semantics import reference

SIG = DEFAULT_SIGNATURE


def resolved_formulas(text):
    return [p.formula for p in resolve(build(text), text).properties]


def quantified(inner):
    """Finite-domain quantifiers over a predicate atom, for expand_domains."""
    body = st.one_of(inner, pred_atoms({"at": 1}, ["X"]).map(lambda a: f"({a})"))
    return [st.tuples(st.sampled_from(["forall", "exists"]),
                      st.sampled_from(["{a, b}", "{3}", "{}", "D"]), body)
            .map(lambda t: f"({t[0]} X in {t[1]}. ({t[2]} or at(X)))")]


@given(spec_text(formula_text(default_leaves(), max_leaves=7, extra=quantified),
                 prelude="domain D = {a, \"two words\", 3}"),
       traces(SIG, max_size=8))
def test_each_pass_preserves_semantics(text, trace):
    note(text)
    for f in resolved_formulas(text):
        want = reference.evaluate(f, trace)
        for p in desugar.FORMULA_PASSES:
            f = p(f)
            assert reference.evaluate(f, trace) == want, p.__name__


def F(text, prelude=""):
    (f,) = resolved_formulas(prelude + f"property P = {text}\n")
    return f


p, q = ir.BoolSignal("p"), ir.BoolSignal("q")
T, Fa = ir.BoolConst(True), ir.BoolConst(False)


def test_lower_implies():
    assert desugar.lower_implies(F("p -> q")) == ir.Or((ir.Not(p), q))
    assert desugar.lower_implies(F("once (p -> q)")) == ir.Once(ir.Or((ir.Not(p), q)))


def test_expand_domains():
    f = desugar.expand_domains(F("forall X in D. at(X)", "domain D = {a, 2}\n"))
    assert f == ir.And((ir.Pred("at", (ir.Value("a"),)), ir.Pred("at", (ir.Value(2),))))
    f = desugar.expand_domains(F("exists X in {a}. exists Y in {b, c}. link(X, Y)"))
    link = [ir.Pred("link", (ir.Value("a"), ir.Value(v))) for v in "bc"]
    assert f == ir.Or((ir.Or(tuple(link)),))
    assert desugar.expand_domains(F("forall X in {}. at(X)")) == T
    assert desugar.expand_domains(F("exists X in {}. at(X)")) == Fa


def test_expand_domains_respects_shadowing():
    f = desugar.expand_domains(F("forall X in {a}. (at(X) and (exists X in {b}. at(X)))"))
    a, b = (ir.Pred("at", (ir.Value(v),)) for v in "ab")
    assert f == ir.And((ir.And((a, ir.Or((b,)))),))


@pytest.mark.parametrize("text, folded", [
    ("1 + 2 > 2", T),
    ("2 * 3 == 6 and p", p),
    ("-(1) < 0 or p", T),
    ("abs(-2) != 2 or p", p),
    ("p and true", p),
    ("p or false", p),
    ("p and false", Fa),
    ("not not p", p),
    ("not true or p", p),
    ("p and p and q", ir.And((p, q))),
    ("(p and q) and (q and p)", ir.And((p, q))),
    ("previously false", Fa),
    ("once false", Fa),
    ("once[1:2] false", Fa),
    ("historically true", T),
    ("historically[2s:3s] true", T),
    ("once true", T),
    ("p since false", Fa),
    ("p since true", T),
    ("true since q", ir.Once(q)),
    ("true since[1:3] q", ir.Once(q, ir.Interval(1, 3, "steps"))),
    ("true iff false", Fa),
])
def test_fold_constants(text, folded):
    assert desugar.optimize_formula(F(text)) == folded


def test_fold_keeps_what_depends_on_the_trace():
    # once[1:2] true is false at the first step: it must not fold to true
    assert desugar.optimize_formula(F("once[1:2] true")) == ir.Once(T, ir.Interval(1, 2, "steps"))
    # p since[1:] true needs a past step: not foldable either
    f = desugar.optimize_formula(F("p since[1:] true"))
    assert isinstance(f, ir.Since)
    # a division by a constant other than zero is kept when the numerator reads the trace
    f = desugar.optimize_formula(F("1 / x > 1 / 2"))
    assert isinstance(f.left, ir.Arith) and f.right == ir.Number(0.5)


@pytest.mark.parametrize("text", ["x > 1 / 0", "x / (2 - 2) > 1", "x > 1 / -0.0"])
def test_division_by_a_constant_zero_is_a_compile_time_error(text):
    with pytest.raises(SpecError, match="division by zero"):
        desugar.optimize_formula(F(text))


def test_optimize_keeps_spans():
    f = desugar.optimize_formula(F("p -> q"))
    assert f.span is not None and f.args[0].span is not None
