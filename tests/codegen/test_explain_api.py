"""Monitor.explain of the generated module: standalone, the same proofs as the producer
(rvspec/codegen/explain.py) whose proofs the checker verifies, the root its verdict."""

from __future__ import annotations

import re

from hypothesis import given, settings

from rvspec.codegen import explain as producer
from rvspec.codegen.compile import compile_source, load_source
from rvspec.lang.build import build
from rvspec.lang.passes.resolve import resolve
from rvspec.semantics.explain import check
from tests.strategies import DEFAULT_SIGNATURE, default_specs, fo_nested, fo_traces, traces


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
