"""run_check / format_report: first violations, their step/line/time, input
errors turned into located trace errors (golden files tests/golden/check_*.txt;
regenerate with RVSPEC_REGEN_GOLDEN=1, see tests/conftest.py)."""

from __future__ import annotations

import pytest
from hypothesis import given
from strategies import DEFAULT_SIGNATURE, default_specs, traces

from rvspec.check.run import format_report, run_check
from rvspec.codegen.compile import analyse, load_spec_text
from rvspec.errors import TraceError
from rvspec.semantics import reference

SPEC = "property A = never p\nproperty B = once[0s:1s] q\n"


def numbered(states, start=1):
    return [(start + i, s) for i, s in enumerate(states)]


def test_first_violation_is_reported_once():
    m = load_spec_text(SPEC, "s.rv")
    steps = numbered([{"p": False, "q": True, "time": 0.0},
                      {"p": True, "q": False, "time": 0.5},
                      {"p": True, "q": False, "time": 1.5},
                      {"p": False, "q": False, "time": 2.0}], start=10)
    rep = run_check(m, steps, "t.jsonl")
    assert rep.steps == 4 and not rep.ok
    a, b = rep.properties
    assert (a.name, a.holds, a.step, a.line, a.time) == ("A", False, 1, 11, 0.5)
    assert (b.name, b.holds, b.step, b.line, b.time) == ("B", False, 2, 12, 1.5)
    assert a.location == "s.rv:1:10" and b.location == "s.rv:2:10"
    assert format_report(rep) == (
        "t.jsonl: 4 steps\n"
        "  A: VIOLATED at step 1, time 0.5, t.jsonl:11  (s.rv:1:10)\n"
        "    3 violating steps\n"
        "  B: VIOLATED at step 2, time 1.5, t.jsonl:12  (s.rv:2:10)\n"
        "    2 violating steps")
    assert a.as_json() == {"property": "A", "location": "s.rv:1:10", "holds": False,
                           "step": 1, "time": 0.5, "line": 11, "violating_steps": 3}


def test_holding_report():
    m = load_spec_text("property A = never p\n", "s.rv")
    rep = run_check(m, numbered([{"p": False}]), "route")
    assert rep.ok
    assert format_report(rep) == "route: 1 step\n  A: holds  (s.rv:1:10)"
    assert rep.properties[0].as_json() == {"property": "A", "location": "s.rv:1:10",
                                           "holds": True}


def test_selected_properties_only():
    m = load_spec_text(SPEC, "s.rv")
    # (the monitor still reads every signal of the spec, B's q and time included)
    rep = run_check(m, numbered([{"p": True, "q": False, "time": 0.0}]), "t", properties=["A"])
    assert [p.name for p in rep.properties] == ["A"]


@given(default_specs(max_leaves=6), traces(DEFAULT_SIGNATURE, max_size=10))
def test_first_violation_matches_reference(text, trace):
    m = load_spec_text(text)
    rep = run_check(m, numbered(trace), "t")
    for prop, res in zip(analyse(text).properties, rep.properties, strict=True):
        verdicts = reference.evaluate(prop.formula, trace)
        first = verdicts.index(False) if False in verdicts else None
        assert res.holds == (first is None)
        assert res.step == first
        if first is not None:
            assert res.line == first + 1 and res.time == trace[first]["time"]


CHECK_ERRORS = {
    "missing_signal": ("property A = p and q\n", [{"p": True, "q": True}, {"p": True}]),
    "nan_signal": ("property A = x > 0\n", [{"x": 1.0}, {"x": float("nan")}]),
    "time_not_increasing": ("property A = once[0s:1s] p\n",
                            [{"p": True, "time": 1.0}, {"p": True, "time": 0.5}]),
    "wrong_type": ("property A = p\n", [{"p": "yes"}]),
    "unknown_property": ("property A = p\n", None),
}


@pytest.mark.parametrize("name", list(CHECK_ERRORS))
def test_check_error_golden(name, golden):
    text, states = CHECK_ERRORS[name]
    m = load_spec_text(text, "s.rv")
    with pytest.raises(TraceError) as e:
        if states is None:
            run_check(m, [], "t.jsonl", properties=["Z"])
        else:
            run_check(m, numbered(states, start=5), "t.jsonl")
    golden(f"check_{name}", e.value.format())


def test_declared_values_passed_once_are_remembered_boundedly():
    """Steps whose keys and values were validated already skip validation; the memory of
    what passed stays bounded on a stream of ever new values, and a value outside its domain
    is refused after any number of them."""
    from rvspec.check import run as check_run

    text = ("domain D = {a, b}\ninput p(D, any), q(any), s: bool\n"
            "property P = s or (exists X. p(a, X) or q(X))\n")
    module = load_spec_text(text, "v.rv")
    n = check_run._MAX_PASSED + 500
    steps = [(i + 1, {"s": True, "p": {("a", i), ("b", i)}, "q": {i}}) for i in range(n)]
    steps.append((n + 1, {"s": True, "p": {("c", 0)}, "q": set()}))
    seen = []
    with pytest.raises(TraceError, match="'c' is not in the domain of argument 1 of 'p'"):
        for line, _ in check_run.validated(module, iter(steps), "v.jsonl"):
            seen.append(line)
    assert seen == list(range(1, n + 1))
