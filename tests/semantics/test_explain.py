"""Every explanation the producer (rvspec/codegen/explain.py) makes passes the
independent checker (rvspec/semantics/explain.py), on random formulas and
traces; a producer with a wrong rule is caught."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rvspec.codegen import explain as producer
from rvspec.codegen import runtime
from rvspec.lang.build import build
from rvspec.lang.passes.resolve import resolve
from rvspec.semantics import reference
from rvspec.semantics.explain import ProofError, check, check_mission
from tests.strategies import (
    DEFAULT_SIGNATURE,
    Signature,
    default_specs,
    fo_nested,
    fo_traces,
    traces,
)


def formulas(text: str):
    spec = resolve(build(text, "s.rv"), text)
    return [p.formula for p in spec.properties]


def prove_all(formula, trace, text=None):
    """A proof at every step (of the prefix up to it), each checked."""
    for i in range(len(trace)):
        ex = producer.Explainer(formula, trace[:i + 1], range(1, i + 2), spec_text=text)
        proof = ex.prove(i)
        check(proof, formula, trace)
        yield proof


@settings(max_examples=150)
@given(default_specs(max_leaves=6), traces(DEFAULT_SIGNATURE, max_size=9))
def test_propositional_and_metric_explanations_check(text, trace):
    for f in formulas(text):
        for _ in prove_all(f, trace, text):
            pass


@settings(max_examples=100)
@given(fo_nested(min_quantifiers=1, max_quantifiers=3), fo_traces(max_size=6))
def test_first_order_explanations_check(body, trace):
    text = f"property P = {body}"
    for f in formulas(text):
        for _ in prove_all(f, trace, text):
            pass


def walk(proof):
    yield proof
    for c in proof.get("children", ()):
        yield from walk(c)


def test_since_false_cites_only_the_step_when_its_left_side_fails():
    text = "property P = a since b"
    (f,) = formulas(text)
    trace = [{"a": True, "b": True}] + [{"a": True, "b": False}] * 50 + [{"a": False,
                                                                         "b": False}]
    proof = list(prove_all(f, trace, text))[-1]
    assert not proof["value"]
    assert {n["step"] for n in walk(proof)} == {51}
    assert [c["formula"] for c in proof["children"]] == ["a", "b"]


def test_bounded_once_false_cites_exactly_its_window():
    text = "property P = once[0:3] q"
    (f,) = formulas(text)
    trace = [{"q": True}] + [{"q": False}] * 10
    proof = list(prove_all(f, trace, text))[-1]
    assert [c["step"] for c in proof["children"]] == [7, 8, 9, 10]
    assert all(c["atom"] and c["values"] == {"q": False} for c in proof["children"])


def test_forall_cites_its_witness_and_exists_says_every_value():
    text = "property P = forall X. at(X) implies once seen(X)"
    (f,) = formulas(text)
    trace = [{"at": frozenset(), "seen": frozenset({"a"})},
             {"at": frozenset({"a", "b"}), "seen": frozenset()}]
    proof = list(prove_all(f, trace, text))[-1]
    assert not proof["value"] and proof["children"][0]["binding"] == {"X": "b"}
    text = "property E = exists X. at(X)"
    (g,) = formulas(text)
    proof = list(prove_all(g, [{"at": frozenset()}, {"at": frozenset()}], text))[-1]
    assert "every value seen so far" in proof["note"]
    assert proof["children"][-1]["binding"] == {"X": {"fresh": 0}}


MUTANTS = {
    "since cites the step before": ("since", lambda ex, f, k, env, value, out: (
        runtime._xp_since(ex, f, max(k - 1, 0), env, value, out))),
    "once cites one step too few": ("once", lambda ex, f, k, env, value, out: (
        runtime._xp_once(ex, f, k, env, value, out),
        out.__setitem__("children", out["children"][1:]) if not value else None)),
    "and cites the wrong operand": ("and", lambda ex, f, k, env, value, out: (
        out.__setitem__("children", [ex.proof(f[4][-1], k, env)]))),
}


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_a_wrong_rule_in_the_producer_fails_the_checker(mutant, monkeypatch):
    kind, rule = MUTANTS[mutant]
    monkeypatch.setitem(producer.RULES, kind, rule)
    text = {"since": "property P = a since b", "once": "property P = once[0:2] b",
            "and": "property P = a and b"}[kind]
    (f,) = formulas(text)
    trace = [{"a": True, "b": True}, {"a": False, "b": False}, {"a": True, "b": False},
             {"a": False, "b": True}, {"a": True, "b": False}, {"a": True, "b": False},
             {"a": True, "b": False}]
    with pytest.raises(ProofError):
        list(prove_all(f, trace, text))


def test_the_root_must_be_the_verdict():
    text = "property P = a"
    (f,) = formulas(text)
    proof = producer.Explainer(f, [{"a": False}]).prove(0)
    proof["value"] = True
    with pytest.raises(ProofError):
        check(proof, f, [{"a": False}])
    assert reference.evaluate(f, [{"a": False}]) == [False]


@pytest.mark.deep
@settings(max_examples=3000)
@given(st.one_of(default_specs(max_leaves=8)), traces(DEFAULT_SIGNATURE, max_size=14))
def test_many_explanations_check(text, trace):
    for f in formulas(text):
        for _ in prove_all(f, trace, text):
            pass


def missions(text: str):
    spec = resolve(build(text, "m.rv"), text)
    return [m.regex for m in spec.missions]


@settings(max_examples=60)
@given(st.sampled_from(["a; b", "(a; b)*", "a*; b", "(a | b); (c | a)*", "(a+; c)?; b",
                        "(once[0:1] a; (b | previously c))*"]),
       traces(Signature(booleans=("a", "b", "c"), time=False), max_size=8))
def test_mission_death_proofs_check(regex_text, trace):
    from rvspec.semantics import regex_reference as rr

    (regex,) = missions(f"mission M = {regex_text}\n")
    _, after = rr.statuses(regex, trace)
    dead = next((i for i, s in enumerate(after) if not s.alive), None)
    if dead is None:
        return
    proof = producer.prove_mission_death(regex, trace[:dead + 1], None, dead)
    check_mission(proof, regex, trace)
    if proof["children"]:  # one atom left out: not a proof any more
        del proof["children"][0]
        with pytest.raises(ProofError):
            check_mission(proof, regex, trace)
