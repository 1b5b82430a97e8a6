"""Monitor.explain of the generated module: standalone, the same proofs as the producer
(rvspec/codegen/explain.py) whose proofs the checker verifies, the root its verdict."""

from __future__ import annotations

import re

import pytest
from hypothesis import given, settings
from regex_cases import regex_trees, spec_text

from rvspec.codegen import explain as producer
from rvspec.codegen.compile import compile_source, load_source
from rvspec.lang.build import build
from rvspec.lang.passes.resolve import resolve
from rvspec.semantics import regex_reference as rr
from rvspec.semantics.explain import check, check_mission
from tests.strategies import (
    DEFAULT_SIGNATURE,
    Signature,
    default_specs,
    fo_nested,
    fo_traces,
    traces,
)


def explained_run(text, trace):
    module = load_source(compile_source(text, "s.rv", explain=True))
    formulas = {p.name: p.formula for p in resolve(build(text, "s.rv"), text).properties}
    mon = module.Monitor()
    for i, state in enumerate(trace):
        verdicts = mon.step(state)
        for name in module.PROPERTIES:
            proof = mon.explain(name)
            assert proof["value"] == verdicts[name] and proof["step"] == i
            mine = producer.Explainer(formulas[name], trace[:i + 1], spec_text=text).prove(i)
            check(mine, formulas[name], trace)
            assert proof == producer.public(mine)
    return module, mon


@settings(max_examples=60)
@given(default_specs(max_leaves=6), traces(DEFAULT_SIGNATURE, max_size=8))
def test_monitor_explain_is_the_checked_proof(text, trace):
    explained_run(text, trace)


@settings(max_examples=40)
@given(fo_nested(min_quantifiers=1, max_quantifiers=2), fo_traces(max_size=6))
def test_monitor_explain_first_order(body, trace):
    explained_run(f"property P = {body}", trace)


def test_explain_keeps_a_bounded_history_and_run_keeps_none():
    text = "property P = once q\nproperty W = once[0:2] q\n"
    module = load_source(compile_source(text, "s.rv", explain=True))
    mon = module.Monitor()
    n = module.EXPLAIN_HISTORY + 5
    for _ in range(n):
        mon.step({"q": False})
    assert "unavailable" in mon.explain("P")  # once q's value depends on every step
    w = mon.explain("W")
    assert [c["step"] for c in w["children"]] == [n - 3, n - 2, n - 1]
    mon.run([{"q": False}] * 3)
    assert "unavailable" in mon.explain("W")
    mon.step({"q": True})
    assert "unavailable" in mon.explain("W")  # it needs the 2 steps before
    mon.step({"q": False})
    mon.step({"q": False})
    assert mon.explain("W")["value"] is True


def test_a_module_carries_only_the_rules_its_properties_use():
    src = compile_source("property P = a and previously b\n", "s.rv", explain=True)
    assert "_Explainer" not in compile_source("property P = a\n", "s.rv")
    assert "def _xp_and(" in src and "def _xp_prev(" in src
    assert "def _xp_since(" not in src and "def _xp_quantifier(" not in src
    assert not re.search(r"^\s*(import|from) rvspec", src, re.M)


# Atoms with memory and without: a mission's atoms are formulas, proven as properties are.
MISSION_ATOMS = ["a", "b", "c and not a", "once[0:1] b", "previously c", "a since b"]


@settings(max_examples=60)
@given(regex_trees(len(MISSION_ATOMS), max_leaves=5),
       traces(Signature(booleans=("a", "b", "c"), time=False), max_size=8))
def test_monitor_explain_of_a_mission_is_the_checked_death_proof(tree, trace):
    """Monitor.explain(mission): while the mission lives, nothing to prove; from the step it
    dies on, the producer's proof of that death, which the checker verifies."""
    text = f"mission M = {spec_text(tree, MISSION_ATOMS)}\n"
    module = load_source(compile_source(text, "m.rv", explain=True))
    (regex,) = [m.regex for m in resolve(build(text, "m.rv"), text).missions]
    _, after = rr.statuses(regex, trace)
    died = next((i for i, s in enumerate(after) if not s.alive), None)
    mon = module.Monitor()
    for i, state in enumerate(trace):
        status = mon.step(state)["M"]
        proof = mon.explain("M")
        assert status.alive == (died is None or i < died)
        if died is None or i < died:
            assert "alive" in proof["unavailable"]
            continue
        mine = producer.prove_mission_death(regex, trace[:died + 1], None, died, text, "M")
        check_mission(mine, regex, trace)
        assert proof == producer.public(mine)


def test_a_mission_past_the_history_kept_is_unavailable():
    module = load_source(compile_source("mission M = a*; b\n", "m.rv", explain=True))
    mon = module.Monitor()
    for _ in range(module.EXPLAIN_HISTORY):
        mon.step({"a": True, "b": False})
    mon.step({"a": False, "b": False})  # dies here, after more steps than are kept
    assert not mon.step({"a": False, "b": False})["M"].alive
    assert "every step since the start" in mon.explain("M")["unavailable"]
    with pytest.raises(KeyError, match="no property or mission named 'N'"):
        mon.explain("N")
