"""Differential tests against reelay and rtamt (bench/peers.py translates rvspec
IR to their syntax), step by step on hypothesis-generated formulas and traces.

The common fragment: Boolean signals, comparisons of a numeric signal with a
constant, not/and/or/implies/iff, previously/once/historically/since with
intervals counting steps. Times are step indices for both peers. Within it,
the semantic differences found, each pinned by a test below and excluded
from the differential fragment (bench/peers.py raises Unsupported):

reelay 25.0 (discrete-timed monitor, condense=False)
  * An upper bound 0 means *no* upper bound: reelay's ``once[0:0] p`` is
    ``once p``, ``historically[0:0] p`` is ``historically p`` and
    ``p since[0:0] q`` is ``p since q``; in rvspec (and in the usual MTL
    reading) ``[0:0]`` is the current step only. Excluded: intervals [a:0].
  * Otherwise identical: ``pre`` is false at the first step as in rvspec,
    both interval bounds are inclusive, ``[a:]`` is open above, and
    ``historically[a:b]`` over an empty window (early steps) is true.
  * Rye has no ``iff``; it is translated as ``(a and b) or (not a and not b)``.

rtamt 0.4.10 (StlDiscreteTimeOnlineSpecification, robustness; holds iff > 0)
  * ``prev`` is *true* at the first step (robustness +inf); rvspec's
    ``previously`` is false there. Excluded: previously.
  * ``a <-> b`` has robustness ``-|rob(a) - rob(b)|``, never positive, so it
    is not Boolean iff; translated as ``(a -> b) and (b -> a)``.
  * ``x == c`` has robustness ``-|x - c|``, 0 when it holds, so the sign
    cannot tell holds from fails; == and != are excluded, and constants in
    comparisons are quarter-offset (x is drawn in halves) so that no
    robustness is ever 0. Boolean signals are floats 0/1 compared with 0.5.
  * Bounded operators need a finite upper bound. Excluded: [a:].
  * A bug: a temporal subformula that occurs twice is evaluated wrongly
    (``historically[1,1] p and historically[1,1] p`` differs from
    ``historically[1,1] p``: each occurrence advances one shared state).
    Excluded: formulas whose translation repeats a temporal subformula (which
    the iff translation does whenever a side is temporal).
  * Otherwise identical: inclusive bounds, vacuous truth of historically over
    an empty window, once/since false over an empty window.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st
from strategies import Signature, comparisons, formula_text, traces

from bench.peers import (
    ReelayMonitor,
    RtamtMonitor,
    RtamtRobustness,
    Unsupported,
    to_reelay,
    to_rtamt,
    to_rtamt_robustness,
)
from rvspec.codegen.compile import analyse, load_spec_text
from rvspec.semantics import reference

pytestmark = pytest.mark.filterwarnings("ignore:Generating overly large repr")

reelay = pytest.importorskip("reelay")
rtamt = pytest.importorskip("rtamt")

SIG = Signature(booleans=("p", "q", "r"), numbers=("x",), time=False)

# x is drawn in halves; constants end in .25/.75, so no comparison is ever tight.
LEAVES = st.one_of(
    st.sampled_from(SIG.booleans),
    st.tuples(st.sampled_from(["<", "<=", ">", ">="]),
              st.sampled_from(["-1.25", "0.25", "1.75"]), st.booleans()).map(
        lambda t: f"x {t[0]} {t[1]}" if t[2] else f"{t[1]} {t[0]} x"),
)


def formula(text: str):
    (prop,) = analyse(f"property P = {text}\n").properties
    return prop.formula


def nonzero_upper(text: str) -> bool:
    return ":0]" not in text


@given(formula_text(LEAVES, seconds=False, max_leaves=7).filter(nonzero_upper),
       traces(SIG, max_size=12))
def test_reelay_agrees_step_by_step(text, trace):
    f = formula(text)
    mon = ReelayMonitor(f)
    note(mon.pattern)
    assert [mon.step(s) for s in trace] == reference.evaluate(f, trace)


@given(formula_text(LEAVES, seconds=False, max_leaves=7, previously=False,
                    open_intervals=False, unbounded=True),
       traces(SIG, max_size=12))
def test_rtamt_agrees_step_by_step(text, trace):
    f = formula(text)
    try:
        mon = RtamtMonitor(f)
    except Unsupported:
        assume(False)
    note(mon.text)
    assert [mon.step(s) for s in trace] == reference.evaluate(f, trace)


# ---------------------------------------------------------------- the differences


def trace_of(p: str, q: str = ""):
    q = q or "0" * len(p)
    return [{"p": a == "1", "q": b == "1"} for a, b in zip(p, q, strict=True)]


def reelay_run(pattern: str, trace):
    m = reelay.discrete_timed_monitor(pattern=pattern, condense=False)
    return [bool(m.update({**s, "time": t})["value"]) for t, s in enumerate(trace)]


def test_reelay_upper_bound_zero_means_unbounded():
    tr = trace_of("1011001", "0100100")
    assert reelay_run("once[0:0] {p: true}", tr) == reference.evaluate(formula("once p"), tr)
    assert reference.evaluate(formula("once[0:0] p"), tr) == [s["p"] for s in tr]
    assert reelay_run("once[0:0] {p: true}", tr) != reference.evaluate(formula("once[0:0] p"), tr)
    assert reelay_run("historically[0:0] {p: true}", tr) == reference.evaluate(
        formula("historically p"), tr)
    assert reelay_run("{p: true} since[0:0] {q: true}", tr) == reference.evaluate(
        formula("p since q"), tr)
    with pytest.raises(Unsupported):
        to_reelay(formula("once[0:0] p"))


def test_reelay_agrees_on_first_step_of_pre_and_inclusive_bounds():
    tr = trace_of("1011001", "0100100")
    for text in ["pre p", "once[1:2] p", "historically[1:2] p", "p since[1:2] q",
                 "once[2:] p", "historically[2:] p"]:
        f = formula(text)
        assert reelay_run(to_reelay(f), tr) == reference.evaluate(f, tr), text


def rtamt_rob(text: str, values: list[dict]):
    spec = rtamt.StlDiscreteTimeOnlineSpecification()
    for n in sorted(values[0]):
        spec.declare_var(n, "float")
    spec.declare_var("out", "float")
    spec.spec = f"out = {text}"
    spec.parse()
    return [spec.update(t, list(v.items())) for t, v in enumerate(values)]


def test_rtamt_prev_is_true_at_the_first_step():
    rob = rtamt_rob("prev (p >= 0.5)", [{"p": 0.0}, {"p": 1.0}])
    assert rob[0] > 0  # rtamt: true at step 0
    assert reference.evaluate(formula("previously p"), trace_of("01"))[0] is False
    with pytest.raises(Unsupported):
        to_rtamt(formula("previously p"))


def test_rtamt_iff_is_not_boolean():
    rob = rtamt_rob("(p >= 0.5) <-> (p >= 0.5)", [{"p": 1.0}, {"p": 0.0}])
    assert all(r <= 0 for r in rob)  # never "holds", though p iff p always does
    assert "<->" not in to_rtamt(formula("p iff q"))


def test_rtamt_repeated_temporal_subformula_bug():
    tr = [{"p": 0.0}, {"p": 1.0}, {"p": 1.0}, {"p": 0.0}]
    once = rtamt_rob("historically[1,1] (p >= 0.5)", tr)
    twice = rtamt_rob("(historically[1,1] (p >= 0.5)) and (historically[1,1] (p >= 0.5))", tr)
    assert once == [float("inf"), -0.5, 0.5, 0.5]
    assert twice != once  # a and a is not a in rtamt 0.4.10
    with pytest.raises(Unsupported):
        to_rtamt(formula("historically[1:1] p iff q"))
    to_rtamt(formula("p iff q"))  # repeated atoms are fine


def test_rtamt_equality_has_zero_robustness():
    assert rtamt_rob("(x == 1.0)", [{"x": 1.0}]) == [0]
    with pytest.raises(Unsupported):
        to_rtamt(formula("x == 1"))


def test_outside_the_fragment():
    for text in ["at(a)", "once[1s:2s] p", "x + 1 > 2", "x > y"]:
        with pytest.raises(Unsupported):
            to_reelay(formula(text))
        with pytest.raises(Unsupported):
            to_rtamt(formula(text))
    with pytest.raises(Unsupported):
        to_rtamt(formula("once[2:] p"))


# ---------------------------------------------------------------- robustness against rtamt

# Numeric leaves for robustness: arithmetic on both sides, every comparison (== and !=
# too: robustness compares numbers, not signs).
ROBUST_SIG = Signature(booleans=("p", "q"), numbers=("x", "y"), time=False)
ROBUST_LEAVES = st.one_of(st.sampled_from(ROBUST_SIG.booleans),
                          comparisons(ROBUST_SIG.numbers, max_leaves=3))


def nonconstant(text: str) -> bool:
    try:
        to_rtamt_robustness(formula(text))
    except Unsupported:
        return False
    return True


def agrees_with_rtamt(text: str, trace) -> None:
    f = formula(text)
    peer = RtamtRobustness(f)
    note(peer.text)
    module = load_spec_text(f"property P = {text}\n", robustness=True)
    mon = module.Monitor()
    for state in trace:
        mon.step(dict(state))
        want = peer.step(state)
        got = mon.robustness("P")
        assert got == want or math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-9), (got, want)


ROBUST_FORMULAS = formula_text(ROBUST_LEAVES, seconds=False, max_leaves=6).filter(nonconstant)
# the operators random formulas seldom reach, at the top
SHAPES = ("previously ({a})", "({a}) since ({b})", "({a}) since[{lo}:{hi}] ({b})",
          "once[{lo}:] previously ({a})", "historically[{lo}:] ({a})",
          "historically[{lo}:{hi}] (({a}) since previously ({b}))",
          "previously (once[{lo}:{hi}] ({a})) or previously ({b})")


@st.composite
def shaped(draw):
    a, b = draw(ROBUST_FORMULAS), draw(ROBUST_FORMULAS)
    lo = draw(st.integers(0, 3))
    text = draw(st.sampled_from(SHAPES)).format(a=a, b=b, lo=lo, hi=lo + draw(st.integers(0, 3)))
    assume(nonconstant(text))
    return text


@settings(max_examples=150)
@given(ROBUST_FORMULAS, traces(ROBUST_SIG, max_size=10))
def test_robustness_agrees_with_rtamt_step_by_step(text, trace):
    """rvspec's generated robustness equals rtamt's to 1e-9 at every step: random formulas
    with bounded and unbounded once/historically/since, previously, [a:] intervals."""
    agrees_with_rtamt(text, trace)


@settings(max_examples=150)
@given(shaped(), traces(ROBUST_SIG, max_size=10))
def test_robustness_agrees_with_rtamt_on_since_and_previously(text, trace):
    agrees_with_rtamt(text, trace)


@pytest.mark.deep
@settings(max_examples=1000)
@given(st.one_of(ROBUST_FORMULAS, shaped()), traces(ROBUST_SIG, max_size=14))
def test_robustness_agrees_with_rtamt_deep(text, trace):
    agrees_with_rtamt(text, trace)


def test_rtamt_robustness_examples():
    f = formula("previously (x > 1) and once[2:] (x - y >= 0.5)")
    peer = RtamtRobustness(f)
    assert "rvspec_first" in peer.text and "once[2,2]" in peer.text
    trace = [{"x": 2.0, "y": 0.0}, {"x": 0.5, "y": 1.0}, {"x": 3.0, "y": 1.0}]
    assert [peer.step(s) for s in trace] == [-math.inf, -math.inf, -0.5]
