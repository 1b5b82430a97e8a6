"""Quantifiers over a finite domain too large to expand.

A domain of at most ``desugar.DOMAIN_EXPANSION_LIMIT`` values is expanded to
and/or at compile time; a larger one is compiled as a quantifier with a state
per value seen, like one over every value, whose unseen values' state stands
for the domain's values not seen yet. These tests move the limit to 0, so that
every domain of the random formulas takes that path, and compare it with the
reference semantics, with the expansion and with the exhaustive path (no
skipping, nothing forgotten) at every step, on copies too.
"""

from __future__ import annotations

import tracemalloc

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import fo_formula, fo_guarded, fo_nested, fo_plain, fo_traces

from rvspec.codegen.compile import analyse, compile_source, load_source
from rvspec.errors import SpecError
from rvspec.lang.passes import desugar
from rvspec.semantics.reference import evaluate


def _module(text: str, limit: float, exhaustive: bool = False):
    old = desugar.DOMAIN_EXPANSION_LIMIT
    desugar.DOMAIN_EXPANSION_LIMIT = limit
    try:
        module = load_source(compile_source(text, "dom.rv"))
    finally:
        desugar.DOMAIN_EXPANSION_LIMIT = old
    if exhaustive and hasattr(module, "_Quant"):
        module._Quant.exhaustive = True
    return module


def _verdicts(module, trace, copy_at=None):
    mon = module.Monitor()
    out, other = [], None
    for i, step in enumerate(trace):
        if i == copy_at:
            other = mon.copy()
        out.append(mon.step(step)["P"])
    return out, other


def _compare(formula: str, trace, copy_at: int):
    text = f"property P = {formula}\n"
    (prop,) = analyse(text, "dom.rv").properties  # domains as written: the reference's own
    want = evaluate(prop.formula, trace)
    native = _module(text, 0)
    got, copy = _verdicts(native, trace, copy_at)
    assert got == want, (text, trace)
    assert _verdicts(_module(text, 0, exhaustive=True), trace)[0] == want, (text, trace)
    assert _verdicts(_module(text, float("inf")), trace)[0] == want, (text, trace)
    if copy is not None:  # a copy goes on from the same state; the original is unchanged
        assert [copy.step(s)["P"] for s in trace[copy_at:]] == want[copy_at:], (text, trace)


HALF = settings(max_examples=max(10, settings.default.max_examples // 2))


@st.composite
def domain_formula(draw):
    """``forall``/``exists`` over a random subset of {a, b, c, d} (d occurs in no trace),
    possibly nested in another over every value: a domain all of whose values the trace
    may see, or not."""
    # small domains often: all of whose values one step's events can name
    domain = draw(st.lists(st.sampled_from("abcd"), min_size=1, max_size=draw(st.sampled_from(
        [1, 1, 2, 4])), unique=True))
    kind = draw(st.sampled_from(["forall", "exists"]))
    if draw(st.booleans()):
        body = draw(fo_plain(("X",)))
        return f"{kind} X in {{{', '.join(domain)}}}. ({body})"
    body = draw(fo_plain(("X", "Y")))
    outer = draw(st.sampled_from(["forall", "exists"]))
    return f"{outer} X. {kind} Y in {{{', '.join(domain)}}}. ({body})"


@settings(max_examples=max(200, settings.default.max_examples))
@given(domain_formula(), fo_traces(max_size=12), st.integers(0, 8))
def test_domain_quantifiers_match_reference(formula, trace, copy_at):
    _compare(formula, trace, copy_at)


@given(fo_nested(), fo_traces(), st.integers(0, 8))
def test_nested_domain_quantifiers_match_reference(formula, trace, copy_at):
    _compare(formula, trace, copy_at)


@st.composite
def unary_traces(draw):
    """Traces for ``fo_formula``'s signature: p/1, q/1, r/2 and the signal s."""
    one, two = st.sampled_from("abc"), st.tuples(st.sampled_from("abc"), st.sampled_from("abc"))
    return [{"s": draw(st.booleans()), "p": set(draw(st.lists(one, max_size=2))),
             "q": set(draw(st.lists(one, max_size=2))), "r": set(draw(st.lists(two, max_size=2)))}
            for _ in range(draw(st.integers(1, 8)))]


@HALF
@given(fo_formula(), unary_traces(), st.integers(0, 8))
def test_domain_quantifiers_anywhere_match_reference(formula, trace, copy_at):
    _compare(formula, trace, copy_at)


@HALF
@given(fo_guarded(), fo_traces(max_size=12), st.integers(0, 8))
def test_guarded_shapes_with_domains_match_reference(formula, trace, copy_at):
    _compare(formula.replace("forall X.", "forall X in {a, b, d}."), trace, copy_at)


@pytest.mark.parametrize("kind, body, trace, want", [
    # every value of the domain seen: the unseen values' state no longer counts
    ("forall", "p(X)", [{"p": {"a", "b"}}], [True]),
    ("forall", "p(X)", [{"p": {"a"}}], [False]),  # b never seen, and not p(b)
    ("exists", "not p(X)", [{"p": {"a", "b"}}, {"p": {"a"}}], [False, True]),
    # values outside the domain are not bound
    ("forall", "not p(X)", [{"p": {"z"}}], [True]),
    ("exists", "p(X)", [{"p": {"z"}}], [False]),
])
def test_unseen_values_count_only_while_some_are_left(kind, body, trace, want):
    formula = f"{kind} X in {{a, b}}. {body}"
    text = f"property P = {formula}\n"
    (prop,) = analyse(text, "dom.rv").properties
    assert evaluate(prop.formula, trace) == want
    for module in (_module(text, 0), _module(text, 0, exhaustive=True)):
        assert _verdicts(module, trace)[0] == want


def _big_spec(n: int) -> str:
    values = ", ".join(f"v{i}" for i in range(n))
    return (f"domain D = {{{values}}}\ninput p(D), q(D)\n"
            "property P = forall X in D. p(X) implies previously once q(X)\n")


def test_a_10000_value_domain_compiles_small_and_checks_right():
    """The module stays the size of the formula, not of the domain times the formula,
    and its compilation stays in tens of megabytes (an expansion took gigabytes)."""
    tracemalloc.start()
    try:
        source = compile_source(_big_spec(10_000), "big.rv")
        module = load_source(source)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(source) < 400_000  # the domain's values once, as one frozenset
    assert peak < 150 * 2**20, peak
    trace = [{"q": {"v3"}, "p": set()}, {"p": {"v3"}, "q": set()},
             {"p": {"v9999"}, "q": set()}, {"p": set(), "q": set()}]
    mon = module.Monitor()
    assert [mon.step(s)["P"] for s in trace] == [True, True, False, True]


def test_robustness_of_a_large_domain_is_refused_with_its_location():
    with pytest.raises(SpecError, match=r"more than 64 values \(this one has 100\)") as e:
        compile_source(_big_spec(100), "big.rv", robustness=True)
    assert "big.rv:3:14" in str(e.value)
