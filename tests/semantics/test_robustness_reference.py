"""The reference robustness (rvspec.semantics.robustness): its sign is the Boolean
reference's verdict wherever it is not 0, on random formulas over every operator and on
first-order formulas; worked examples of each operator; and it is unchanged by the
compiler's passes (so the monitors, generated from the optimised IR, compute it)."""

from __future__ import annotations

import math

from hypothesis import given, note
from strategies import DEFAULT_SIGNATURE, default_specs, fo_formula, fo_traces, traces

from rvspec.codegen.compile import analyse
from rvspec.lang.build import build
from rvspec.lang.passes.resolve import resolve
from rvspec.semantics import reference
from rvspec.semantics.robustness import robustness

SIG = DEFAULT_SIGNATURE


def rho(text: str, trace):
    (p,) = analyse(f"property P = {text}\n").properties
    return robustness(p.formula, trace)


@given(default_specs(), traces(SIG, max_size=10))
def test_sign_is_the_verdict_where_not_zero(text, trace):
    note(text)
    for p in analyse(text).properties:
        for r, holds in zip(robustness(p.formula, trace), reference.evaluate(p.formula, trace),
                            strict=True):
            if r != 0:
                assert (r > 0) == holds, p.name


@given(fo_formula(), fo_traces(max_size=6))
def test_sign_is_the_verdict_for_first_order_formulas(text, trace):
    note(text)
    (p,) = analyse(f"property P = {text}\n").properties
    for r, holds in zip(robustness(p.formula, trace), reference.evaluate(p.formula, trace),
                        strict=True):
        assert r in (math.inf, -math.inf)  # nothing numeric: only predicates decide
        assert (r > 0) == holds


@given(default_specs(max_leaves=6), traces(SIG, max_size=8))
def test_the_passes_keep_the_robustness(text, trace):
    raw = resolve(build(text, "gen.rv"), text)
    opt = analyse(text, "gen.rv")
    for p_raw, p_opt in zip(raw.properties, opt.properties, strict=True):
        assert robustness(p_raw.formula, trace) == robustness(p_opt.formula, trace)


def test_operators():
    xs = [{"x": v} for v in (1.0, 3.0, 2.0, 0.5)]
    inf = math.inf
    assert rho("x > 2", xs) == [-1.0, 1.0, 0.0, -1.5]
    assert rho("x <= 2", xs) == [1.0, -1.0, 0.0, 1.5]
    assert rho("x == 2", xs) == [-1.0, -1.0, 0.0, -1.5]
    assert rho("x != 2", xs) == [1.0, 1.0, 0.0, 1.5]
    assert rho("1 < x < 3", xs) == [0.0, 0.0, 1.0, -0.5]  # min of the links
    assert rho("2 * x - 1 > x", xs) == [0.0, 2.0, 1.0, -0.5]  # e1 - e2
    assert rho("previously x > 2", xs) == [-inf, -1.0, 1.0, 0.0]
    assert rho("once x > 2", xs) == [-1.0, 1.0, 1.0, 1.0]
    assert rho("historically x > 0.75", xs) == [0.25, 0.25, 0.25, -0.25]
    assert rho("once[1:2] x > 2", xs) == [-inf, -1.0, 1.0, 1.0]
    assert rho("historically[1:2] x > 2", xs) == [inf, -1.0, -1.0, 0.0]
    # since: max over j of min(rho_q(j), rho_p(k) for j < k <= i)
    assert rho("x > 0.75 since x > 2.5", xs) == [-1.5, 0.5, 0.5, -0.25]
    assert rho("not x > 2", xs) == [1.0, -1.0, 0.0, 1.5]
    assert rho("x > 2 implies x > 2.5", xs) == [1.0, 0.5, 0.0, 1.5]
    bs = [{"p": True, "x": 1.0}, {"p": False, "x": 1.0}]
    assert rho("p", bs) == [inf, -inf]
    assert rho("p or x > 2", bs) == [inf, -1.0]
    assert rho("p iff x > 2", bs) == [-1.0, 1.0]
    assert rho("true", bs) == [inf, inf]
