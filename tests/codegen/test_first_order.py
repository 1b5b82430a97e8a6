"""First-order monitors: quantifiers over a domain and over every value.

The generated monitors are compared with the reference semantics on random
first-order formulas (nested quantifiers, several variables, predicates of
several arguments mixing variables and constants, X == Y and X != c,
quantifiers under temporal operators and temporal operators under
quantifiers) and random event traces.
"""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import fo_fast, fo_formula, fo_guarded, fo_nested, fo_traces

from rvspec.check.run import run_check
from rvspec.check.traces import Schema, read_trace, route_trace
from rvspec.codegen.compile import analyse, compile_source, load_source, load_spec, load_spec_text
from rvspec.lang import ir
from rvspec.semantics.reference import Evaluator, _Fresh, evaluate

VALUES = ["a", "b", "c"]  # c is also a spec constant
PREDS = {"p": 1, "q": 1, "r": 2}


@st.composite
def event_trace(draw, max_len: int = 10):
    n = draw(st.integers(1, max_len))
    trace = []
    for _ in range(n):
        step = {"s": draw(st.booleans())}
        for name, arity in PREDS.items():
            if arity == 1:
                step[name] = set(draw(st.lists(st.sampled_from(VALUES), max_size=2)))
            else:
                step[name] = set(draw(st.lists(st.tuples(st.sampled_from(VALUES),
                                                         st.sampled_from(VALUES)), max_size=2)))
        trace.append(step)
    return trace


def verdicts(module, trace, copy_at=None):
    mon = module.Monitor()
    out = {name: [] for name in module.PROPERTIES}
    for i, step in enumerate(trace):
        if i == copy_at:
            mon = mon.copy()
        for name, v in mon.step(step).items():
            out[name].append(v)
    return out


@given(fo_formula(), event_trace(), st.integers(0, 9))
def test_monitor_matches_reference(formula, trace, copy_at):
    text = f"property P = {formula}\n"
    module = load_spec_text(text, "fo.rv")
    spec = analyse(text, "fo.rv")
    got = verdicts(module, trace, copy_at)["P"]
    assert got == evaluate(spec.properties[0].formula, trace), text


@given(fo_formula(), event_trace(), event_trace(max_len=4))
def test_batch_equals_stepping(formula, prefix, future):
    text = f"property P = {formula}\n"
    module = load_spec_text(text, "fo.rv")
    mon = module.Monitor()
    for step in prefix:
        mon.step(step)
    T = len(future)
    inputs = {"s": np.array([[st_["s"] for st_ in future]])}
    for name in PREDS:
        table = {}
        for t, st_ in enumerate(future):
            for v in st_[name]:
                table.setdefault(v, np.zeros((1, T), dtype=bool))[0, t] = True
        inputs[name] = table
    batch = mon.batch_verdicts(inputs)["P"][0].tolist()
    copy = mon.copy()
    stepped = [copy.step(st_)["P"] for st_ in future]
    assert batch == stepped
    assert mon.steps == len(prefix)  # batch left the state alone


FILE = "property FILE = forall f. close(f) -> exists m. previously (not close(f) since open(f, m))"


def test_file_property_by_hand():
    module = load_spec_text(FILE, "file.rv")
    mon = module.Monitor()
    steps = [{"open": {("f1", "r")}}, {"close": {"f1"}}, {"close": {"f1"}},
             {"open": {("f2", "w")}}, {"open": {("f3", "r")}}, {"close": {"f2"}},
             {"close": {"f4"}}]
    assert [mon.step(s)["FILE"] for s in steps] == [True, True, False, True, True, True, False]


def test_memory_grows_with_values_not_with_trace_length():
    module = load_spec_text(FILE, "file.rv")
    mon = module.Monitor()
    rng = random.Random(3)
    files = [f"f{i}" for i in range(20)]
    sizes = []
    for i in range(20000):
        f = rng.choice(files)
        mon.step({"open": {(f, rng.choice("rw"))}} if rng.random() < 0.5 else {"close": {f}})
        if i % 5000 == 4999:
            sizes.append(mon._s0.seen_nested())
    # at most every file and every (file, mode) pair: bounded by the values, not the steps
    assert max(sizes) <= 20 + 20 * 2
    assert sizes[-1] <= sizes[1] + 20 * 3


def test_closed_values_are_forgotten():
    """A value back in the state of the unseen values costs no memory."""
    module = load_spec_text("property SP = forall X. visit(X) -> not previously once "
                            "visit(X)\nproperty Q = forall X. p(X) -> previously q(X)", "m.rv")
    mon = module.Monitor()
    for i in range(1000):
        mon.step({"p": {f"v{i}"}, "q": {f"v{i}"}, "visit": set()})
    qs = [getattr(mon, s) for s in mon.__slots__ if s.startswith("_s")]
    assert min(q.seen() for q in qs) <= 2  # Q keeps only the values of the last steps


def test_domain_quantifier_expands_and_shares():
    module = load_spec("specs/safety.rv")
    rng = random.Random(5)
    mon = module.Monitor()
    for _ in range(2000):
        state = {"orientation": rng.choice([90.0, 270.0, 10.0, 100.0, 260.0]),
                 "inside": set(rng.sample(["eastway", "westway", "R1"], rng.randint(0, 2))),
                 "dangerously_close": set()}
        r = mon.step(state)
        assert r["OW"] == (r["OWE"] and r["OWW"])


def test_unknown_domain_and_unbound_variable_are_errors():
    from rvspec.errors import SpecError

    with pytest.raises(SpecError, match="unknown domain 'regions'"):
        load_spec_text("property P = forall X in regions. p(X)", "d.rv")
    with pytest.raises(SpecError, match="not a formula"):
        load_spec_text("property P = forall X. X", "d.rv")


@pytest.mark.parametrize("route, nd, sp", [
    ("D,D1,N13,N15,D6A,A", False, True),
    ("D,D1,N13,N15,N09,N11,D6B,A", True, True),
    ("D,D1,D4,D1,N13", True, False),
])
def test_route_properties(route, nd, sp):
    module = load_spec("specs/routes.rv")
    report = run_check(module, route_trace(route), "route")
    holds = {p.name: p.holds for p in report.properties}
    assert holds == {"ND": nd, "SP": sp}


def test_monpoly_and_dejavu_logs(tmp_path):
    spec = tmp_path / "file.rv"
    spec.write_text(FILE + "\n")
    module = load_spec(spec)
    monpoly = tmp_path / "t.log"
    monpoly.write_text("@0 open(f1,r)\n@1 close(f1) open(f2,w)(f3,r)\n@2 close(f2)\n"
                       "@3 close(f1)\n")
    dejavu = tmp_path / "t.dejavu"
    dejavu.write_text("open,f1,r\nclose,f1\nopen,f2,w\nclose,f2\nclose,f2\n")
    schema = Schema.of_module(module)
    r1 = run_check(module, read_trace(str(monpoly), schema, "monpoly"), str(monpoly))
    r2 = run_check(module, read_trace(str(dejavu), schema, "dejavu"), str(dejavu))
    assert (r1.properties[0].holds, r1.properties[0].step, r1.properties[0].line) == (False, 3, 4)
    assert (r2.properties[0].holds, r2.properties[0].step, r2.properties[0].line) == (False, 4, 5)


def test_parametric_definitions_apply_to_variables():
    text = ("def entered(X) = inside(X) and not previously inside(X)\n"
            "def going(X) = heading(X)\n"
            "property OW = forall X. inside(X) implies (going(X) since entered(X))\n")
    module = load_spec_text(text, "ow.rv")
    spec = analyse(text, "ow.rv")
    trace = [{"inside": {"e"}, "heading": {"e"}}, {"inside": {"e", "w"}, "heading": {"e", "w"}},
             {"inside": {"w"}, "heading": {"e"}}, {"inside": set(), "heading": set()},
             {"inside": {"e"}, "heading": set()}]
    got = verdicts(module, trace)["OW"]
    assert got == evaluate(spec.properties[0].formula, trace) == [True, True, False, True, True]


def test_values_singled_out_through_an_inner_variable():
    """X is compared with Y bound inside: the values at Y's places matter for X
    (found by the deep hypothesis profile)."""
    text = "property P = forall X. exists Y. p(Y) and X != Y\n"
    module = load_spec_text(text, "xy.rv")
    trace = [{"p": {"a"}}, {"p": {"a", "b"}}, {"p": {"b"}}, {"p": set()}]
    want = evaluate(analyse(text, "xy.rv").properties[0].formula, trace)
    assert verdicts(module, trace)["P"] == want == [False, True, False, False]


# ---------------------------------------------------------------- soundness at any depth

# The minimal cases of issue 8: verdicts the skipping of "fixed points" got
# wrong (a nested scope's context lacked the events read deeper down without
# its variable, and bounded operators' windows kept running while skipped).
ISSUE_8_CASES = [
    ("forall X. forall Y. forall Z. (s(Z) implies t(X, Y))", [{}, {"s": {"c"}}]),
    ("forall X. exists Y. forall Z. (r(c, Z, X) implies t(X, Y))",
     [{}, {}, {"r": {("c", "b", "a")}}]),
    ("exists X. exists Y. once[0:1] q(X, Y)", [{"q": {("a", "b")}}, {}, {}]),
    ("forall X. forall Y. not once[0:1] q(X, Y)", [{"q": {("a", "b")}}, {}, {}]),
    ("forall X. exists Z. ((once[0:2] p(Z)) and (s(Z) iff r(Z, X, X)))",
     [{"p": {"c"}}, {}, {}, {}]),
    ("forall m. forall c. forall i. not (next(i) and once (update(m) and once "
     "(iterator(c, i) and once create(m, c))))",
     [{"create": {("m1", "c2")}}, {"iterator": {("c2", "i4")}}, {"update": {"m1"}},
      {"create": {("m2", "c1")}}, {"next": {"i4"}}]),
    # the same with time-bounded windows, and a window under an inner quantifier
    ("exists X. exists Y. once[0s:1s] q(X, Y)",
     [{"q": {("a", "b")}, "time": 0.0}, {"time": 0.5}, {"time": 1.5}]),
    ("forall X. exists Y. (p(X) -> once[1:] q(X, Y))",
     [{"q": {("a", "b")}}, {}, {"p": {"a"}}, {}]),
    ("exists X. forall Y. historically[0:1] not q(X, Y)",
     [{"q": {("a", "b")}}, {}, {}, {}]),
]


def check_every_step(text: str, trace, module=None):
    module = module or load_spec_text(text, "fo.rv")
    spec = analyse(text, "fo.rv")
    got = verdicts(module, trace)
    for prop in spec.properties:
        assert got[prop.name] == evaluate(prop.formula, trace), (text, prop.name, trace)
    return module, spec


@pytest.mark.parametrize("formula, trace", ISSUE_8_CASES)
def test_issue_8_cases(formula, trace):
    check_every_step(f"property P = {formula}\n", trace)


def _set(module, cls: str, **values) -> None:
    """Set class attributes of a runtime class the module carries. A module carries only
    the runtime its code names: one whose quantifiers were simplified away has no
    ``_Quant``, and then no path for the setting to change (a module whose code reads
    ``_Quant.exhaustive`` carries ``_Quant``: tests/codegen/test_runtime_split.py)."""
    target = getattr(module, cls, None)
    if target is None:
        return
    for name, value in values.items():
        setattr(target, name, value)


def exhaustive_module(text: str):
    """The same spec compiled with the skipping turned off: every seen value
    and the unseen values' state evaluated every step, nothing forgotten."""
    module = load_source(compile_source(text, "fo.rv"))
    _set(module, "_Quant", exhaustive=True)
    return module


def generic_module(text: str):
    """The same spec compiled without the generated fast path (``fast_ok``):
    every quantifier a generic ``_Quant``, the skipping rule still on."""
    module = load_source(compile_source(text, "fo.rv"))
    _set(module, "_FastQuant", enabled=False)
    _set(module, "_RelQuant", enabled=False)
    return module


def fast_module(text: str):
    """The same spec with the generated fast path but without the memoised
    bindings (``_MemoQuant``): each binding's step worked out every time."""
    module = load_source(compile_source(text, "fo.rv"))
    _set(module, "_MemoQuant", enabled=False)
    _set(module, "_RelQuant", enabled=False)
    return module


def churned_memo_module(text: str):
    """The memoised bindings with tiny tables: compacted after nearly every
    step that makes a new state, and reviewed after every second miss, falling
    back to the fast path when more than half the lookups since the last
    review missed (``_MemoQuant.room``, ``window``, ``most_missed``)."""
    module = load_source(compile_source(text, "fo.rv"))
    _set(module, "_MemoQuant", room=2, window=2, most_missed=2)
    return module


def _retimed(suffix, after: float | None):
    """``suffix`` with its times moved to start after ``after``."""
    if after is None or not suffix or "time" not in suffix[0]:
        return suffix
    shift = after + 0.25 - suffix[0]["time"]
    return [{**s, "time": s["time"] + shift} for s in suffix]


def _first_false(verdict_list, start=0):
    return next((i for i in range(start, len(verdict_list)) if not verdict_list[i]), -1)


# Half (a third) of the profile's examples for the costlier tests (CI time; deep still runs 1000).
HALF = settings(max_examples=max(10, settings.default.max_examples // 2))
THIRD = settings(max_examples=max(10, settings.default.max_examples // 3))


@given(fo_nested(), fo_traces(), st.integers(0, 8), fo_traces(max_size=4), st.integers(0, 8))
def test_nested_quantifiers_match_reference(formula, trace, copy_at, suffix, run_from):
    """2-4 nested quantifiers against the reference at every step: stepping,
    a copy taken mid-trace and stepped on another suffix (the original goes
    on unchanged), and ``run`` from reset and from mid-trace."""
    check_against_reference(formula, trace, copy_at, suffix, run_from)


@HALF
@given(fo_guarded(), fo_traces(max_size=12), st.integers(0, 8), fo_traces(max_size=4),
       st.integers(0, 8))
def test_guarded_quantifiers_match_reference(formula, trace, copy_at, suffix, run_from):
    """The FILE shape (``lazy_ok``: touched bindings left alone while idle,
    their nested quantifiers catching up later) against the reference, as
    above."""
    check_against_reference(formula, trace, copy_at, suffix, run_from)


def check_against_reference(formula, trace, copy_at, suffix, run_from):
    text = f"property P = {formula}\n"
    module = load_spec_text(text, "fo.rv")
    (prop,) = analyse(text, "fo.rv").properties
    want = evaluate(prop.formula, trace)
    mon = module.Monitor()
    got, other = [], None
    for i, step in enumerate(trace):
        if i == copy_at:
            other = mon.copy()
        got.append(mon.step(step)["P"])
    assert got == want, (text, trace)
    if other is not None:
        after = trace[copy_at - 1]["time"] if copy_at else None
        branch = trace[:copy_at] + _retimed(suffix, after)
        expected = evaluate(prop.formula, branch)[copy_at:]
        assert [other.step(s)["P"] for s in branch[copy_at:]] == expected, (text, branch)
    assert module.Monitor().run(trace)["P"] == _first_false(want)
    k = min(run_from, len(trace))
    mon = module.Monitor()
    for step in trace[:k]:
        mon.step(step)
    assert mon.run(trace[k:])["P"] == _first_false(want, k)
    assert mon.steps == len(trace)



@HALF
@given(fo_nested(), fo_traces(max_size=20))
def test_skipping_equals_evaluating_everything(formula, trace):
    """The skipping rule against the path without it, on longer traces than
    the reference can afford: the same verdict at every step."""
    text = f"property P = {formula}\n"
    fast, slow = load_spec_text(text, "fo.rv"), exhaustive_module(text)
    assert verdicts(fast, trace) == verdicts(slow, trace), (text, trace)


@THIRD
@given(fo_guarded(), fo_traces(max_size=30), st.integers(0, 30))
def test_guarded_skipping_equals_evaluating_everything(formula, trace, copy_at):
    """The lazy path against the path without any skipping on longer traces,
    with a copy taken mid-trace (lagging nested quantifiers copied)."""
    text = f"property P = {formula}\n"
    fast, slow = load_spec_text(text, "fo.rv"), exhaustive_module(text)
    assert verdicts(fast, trace, copy_at) == verdicts(slow, trace), (text, trace)


def test_lazy_path_is_taken_where_it_applies():
    """FILE and the guarded shapes get ``_qlazy``; a temporal node of the
    outer scope, a comparison, a bounded operator inside, or an idle verdict
    that decides the quantifier do not."""
    def lazy(formula):
        return "def _qlazy" in compile_source(f"property P = {formula}\n", "fo.rv")
    assert lazy("forall f. close(f) -> exists m. previously (not close(f) since open(f, m))")
    assert lazy("exists x. p(x) and (forall y. once q(x, y))")
    assert not lazy("forall x. previously p(x) -> exists y. q(x, y)")
    assert not lazy("forall x. p(x) -> exists y. (y != c and q(x, y))")
    assert not lazy("forall x. p(x) -> exists y. once[0:2] q(x, y)")
    assert not lazy("forall x. p(x) or (exists y. q(x, y))")  # idle: exists y decides
    assert not lazy("forall x. q(x, c) -> exists y. previously (p(y) or q(x, y))")


# Found (not made) by this push: fo_traces repeating some predicates' events from one step to
# the next reached these; the code before the push (d47f8a5) gives the same wrong verdicts. In
# both, the innermost quantifier's body does not mention its variable and X == Y compares the
# outer two. Not fixed in the time of issue 8's speed work: left for the lead, strict so that a
# fix shows up.
PRE_EXISTING_CASES = [
    ("exists X. (forall Y. (once[0s:250ms] (forall Z. ((X == Y) iff (q(X, X))))))",
     [{"s": True, "time": 0.0}, {"s": True, "q": {("a", "a")}, "time": 0.25}]),
    ("exists X. (previously (forall Y. (once (forall Z. ((q(X, X)) iff (X == Y))))))",
     [{"s": True, "time": 2.0}, {"s": True, "time": 2.25}, {"s": True, "time": 4.25},
      {"s": True, "q": {("c", "a")}, "time": 5.25}, {"s": True, "time": 5.75}]),
]


@pytest.mark.parametrize("formula, trace", PRE_EXISTING_CASES)
def test_a_value_first_seen_keeps_its_nested_history_as_x(formula, trace):
    """Wrong verdicts since the unseen-values state (found by repeating
    events): ``Y == X`` inside, and X's value first seen late. The nested
    state for "Y is X's value" was kept under the stand-in of the unseen Xs
    (see the runtime's ``_rebind``), in the monitor and in the exhaustive path."""
    text = f"property P = {formula}\n"
    check_every_step(text, trace)
    check_every_step(text, trace, exhaustive_module(text))


def test_a_value_first_seen_keeps_the_nested_states_of_other_values():
    """Y = b, named by p(b) before X = b was seen, keeps its history in X = b's
    binding (a first version of ``_rebind`` dropped it: False at step 1)."""
    text = "property P = forall X. (q(X, c) -> exists Y. once (p(Y) and not q(X, Y)))\n"
    trace = [{"p": {"b"}, "q": set(), "s": True}, {"q": {("b", "c")}, "p": set(), "s": True}]
    check_every_step(text, trace)
    check_every_step(text, trace, exhaustive_module(text))


@THIRD
@given(fo_nested(), fo_traces(repeat=True), st.integers(0, 8), fo_traces(max_size=4), st.integers(0, 8))
def test_nested_quantifiers_on_repeated_events_match_reference(formula, trace, copy_at, suffix, run_from):
    """As ``test_nested_quantifiers_match_reference``, on traces whose steps
    often repeat the previous events (what found the cases above)."""
    check_against_reference(formula, trace, copy_at, suffix, run_from)


def test_inner_atom_without_the_outer_variable_is_not_idle():
    """p(Y) singles out Y = d at steps where no event mentions X = a: those
    steps are not idle for a (a lazy path here said False at step 3)."""
    text = "property P = forall X. q(X, c) -> exists Y. previously (p(Y) or q(X, Y))\n"
    trace = [{"q": {("a", "b")}}, {"p": {"d"}}, {"p": {"d"}}, {"p": {"d"}, "q": {("a", "c")}}]
    check_every_step(text, trace)


def test_lazy_binding_catches_up_before_it_is_compared():
    """An opened file left alone for many steps, then the context of the whole
    quantifier changing (``s``), a copy, a close: the nested quantifier has to
    catch up with the idle steps it missed each time."""
    text = ("property P = forall f. (close(f) and s) -> exists m. previously "
            "(not close(f) since open(f, m))\n")
    trace = ([{"open": {("a", "r")}, "s": True}] + [{"s": True}] * 5 + [{"s": False}] * 3
             + [{"close": {"a"}, "s": True}, {"s": True}, {"close": {"a"}, "s": True}])
    spec = analyse(text, "fo.rv")
    want = evaluate(spec.properties[0].formula, trace)
    assert want[-1] is False and all(want[:-1])
    for copy_at in (None, 3, 7, 10):
        assert verdicts(load_spec_text(text, "fo.rv"), trace, copy_at)["P"] == want


# ---------------------------------------------------------------- the generated fast path


def test_fast_path_is_taken_where_it_applies():
    """``fast_ok`` scopes (``lazy_ok``'s fragment) get a generated ``_QF``
    class and its memoised ``_QM``; the generic module and the exhaustive one
    get ``_Quant``."""
    def kind(module):
        return type(module.Monitor()._s0).__name__
    for formula in ("forall f. close(f) -> exists m. previously (not close(f) since open(f, m))",
                    "exists x. p(x) and (forall y. once q(x, y)) and (exists z. q(z, x))"):
        text = f"property P = {formula}\n"
        assert kind(load_spec_text(text, "fo.rv")) == "_QM0"
        assert kind(fast_module(text)) == "_QF0"
        assert kind(generic_module(text)) == "_Quant"
        assert kind(exhaustive_module(text)) == "_Quant"
    # outside the fragment: relations where first_order.rel_plan takes them, else _Quant
    for formula, want in (("forall x. previously p(x) -> exists y. q(x, y)", "_QR0"),
                          ("forall x. p(x) -> exists y. once[0:2] q(x, y)", "_Quant"),
                          # an or over different variables: neither set finite
                          ("forall x. q(x, c) -> exists y. previously (p(y) or q(x, y))",
                           "_Quant"),
                          # one variable: binding by binding is cheaper
                          ("forall x. p(x) -> previously q(x)", "_Quant"),
                          ("forall x. forall y. q(x, y) -> previously q(y, x)", "_QR0"),
                          ("forall x. p(x) -> exists y. (q(x, y) and x != y)", "_Quant"),
                          ("forall x. p(x) -> (q(x) <-> previously q(x))", "_Quant")):
        text = f"property P = {formula}\n"
        assert kind(load_spec_text(text, "fo.rv")) == want, formula
        assert kind(generic_module(text)) == "_Quant"


def _steps_and_witnesses(module, trace, copy_at=None, suffix=()):
    """Verdicts and witnesses at every step; with ``copy_at``, a copy taken
    there and stepped on ``suffix`` (the original goes on), then ``run`` of
    the rest from a mid-trace monitor."""
    mon = module.Monitor()
    out, other = [], None
    for i, step in enumerate(trace):
        if i == copy_at:
            other = mon.copy()
        out.append((mon.step(step)["P"], mon.witness("P")))
    if other is not None:
        out.append([(other.step(s)["P"], other.witness("P")) for s in suffix])
        out.append(other.run(list(suffix) + list(trace))["P"])
    return out


@HALF
@given(fo_fast(), fo_traces(max_size=12), st.integers(0, 8), fo_traces(max_size=4),
       st.integers(0, 8))
def test_fast_path_matches_reference(formula, trace, copy_at, suffix, run_from):
    """The generated fast path against the reference at every step (copy
    mid-trace, ``run`` from reset and mid-trace)."""
    check_against_reference(formula, trace, copy_at, suffix, run_from)


@THIRD
@given(fo_fast(), st.one_of(fo_traces(max_size=30, time=False),
                            fo_traces(max_size=30, time=False, repeat=True)),
       st.integers(0, 30), fo_traces(max_size=6, time=False))
def test_fast_path_equals_generic_and_exhaustive(formula, trace, copy_at, suffix):
    """The fast path against the generic ``_Quant`` path (skipping and lazy
    bindings on) and the exhaustive one (all skipping off) on longer traces:
    the same verdict and the same witness at every step, for a copy taken
    mid-trace and stepped on another suffix, and for ``run`` after it."""
    text = f"property P = {formula}\n"
    fast = _steps_and_witnesses(fast_module(text), trace, copy_at, suffix)
    assert fast == _steps_and_witnesses(generic_module(text), trace, copy_at, suffix), text
    memo = _steps_and_witnesses(load_spec_text(text, "fo.rv"), trace, copy_at, suffix)
    assert memo == fast, text
    assert _steps_and_witnesses(churned_memo_module(text), trace, copy_at, suffix) == fast, text
    slow = _steps_and_witnesses(exhaustive_module(text), trace, copy_at, suffix)
    assert [v for v, _ in fast[:len(trace)]] == [v for v, _ in slow[:len(trace)]], text


def test_fast_path_memory_follows_the_live_values():
    """generator 2's shape, small: the fast path keeps a state for each open
    file (and its mode) only, as the generic path does."""
    steps = [{"open": {(str(i), "r")}} for i in range(300)]
    steps += [{"close": {str(i)}} for i in range(299, 199, -1)] + [{}]
    generic = generic_module(FILE).Monitor()
    assert generic.run(steps) == {"FILE": -1}
    assert generic._s0.seen() == 200 and generic._s0.seen_nested() == 400
    for module in (fast_module(FILE), load_spec_text(FILE, "file.rv")):
        fast = module.Monitor()
        assert fast.run(steps) == {"FILE": -1}
        assert fast._s0.seen() == 200 and fast._s0.seen_nested() == 400


def test_fast_path_bindings_are_not_tracked_by_the_garbage_collector():
    """A seen value's binding holds atoms and tuples of atoms only (its nested
    dicts are kept beside it, in ``nests``), so the collector stops tracking it:
    tens of thousands of tracked bindings made it run full collections. The
    nested states are those of the generic path all the same."""
    import gc

    steps = [{"open": {(str(i), "r")}} for i in range(50)]
    steps += [{"close": {str(i)}} for i in range(49, 39, -1)]
    fast, generic = fast_module(FILE).Monitor(), generic_module(FILE).Monitor()
    assert fast.run(steps) == generic.run(steps)
    gc.collect()
    gc.collect()  # a tuple is untracked once its items are: some need a second pass
    q = fast._s0
    assert q.states and not any(gc.is_tracked(b) for b in q.states.values())
    for v, b in generic._s0.states.items():
        inner = b[0][0]
        assert {y: s for y, s in q.nests[0][v].items()} == inner.states
    copied = fast.copy()
    copied.step({"open": {("5", "w")}})  # a copy's nested dicts are its own
    assert "w" not in q.nests[0]["5"] and "w" in copied._s0.nests[0]["5"]


def _modes_log(n: int, modes: int | None):
    """``n`` files opened, then closed in reverse, a ghost close; the mode of
    file ``i`` is ``i % modes``, or its own (``modes`` None)."""
    steps = [{"open": {(str(i), f"m{i if modes is None else i % modes}")}} for i in range(n)]
    return steps + [{"close": {str(i)}} for i in range(n - 1, -1, -1)] + [{"close": {"ghost"}}]


def test_memoised_bindings_fall_back_where_states_keep_coming():
    """A mode of its own for every file: every binding's state is new and the
    lookups miss, so after a window of misses the quantifier becomes its
    ``_QF`` (same state) and goes on; where modes repeat it stays memoised.
    Either way every step's verdict and witness are the fast path's."""
    for modes, last in ((None, "_QF0"), (3, "_QM0")):
        memo, fast = load_spec_text(FILE, "file.rv").Monitor(), fast_module(FILE).Monitor()
        kinds = []
        for step in _modes_log(600, modes):
            assert memo.step(step) == fast.step(step)
            assert memo.witness("FILE") == fast.witness("FILE")
            kinds.append(type(memo._s0).__name__)
        assert kinds[0] == "_QM0" and kinds[-1] == last, modes
        assert memo._s0.seen_nested() == fast._s0.seen_nested()


def test_memo_tables_are_compacted_to_the_live_states():
    """With little room (``_MemoQuant.room``) and no fallback, the tables are
    rebuilt from the live bindings as new states come: their size stays
    within twice the live states plus the room, copies taken before a
    compaction go on with the old tables, and the verdicts are the fast
    path's throughout."""
    module = load_spec_text(FILE, "file.rv")
    module._MemoQuant.room, module._MemoQuant.window = 8, 10 ** 9
    memo, fast = module.Monitor(), fast_module(FILE).Monitor()
    copies, compactions, most_live, largest = [], 0, 0, 0
    table = memo._s0.table
    for i, step in enumerate(_modes_log(300, None)):
        assert memo.step(step) == fast.step(step)
        q = memo._s0
        compactions += q.table is not table
        table = q.table
        most_live = max(most_live, len(set(q.states.values()) | {q.dsid}))
        largest = max(largest, len(q.table), len(q.memo or ()))
        if i % 97 == 0:
            copies.append((memo.copy(), fast.copy()))
    assert type(memo._s0).__name__ == "_QM0" and compactions >= 5
    assert most_live > 250 and largest <= 2 * most_live + 8 + 2
    for a, b in copies:
        for step in _modes_log(40, 2):
            assert a.step(step) == b.step(step)


@pytest.mark.parametrize("run", [False, True])
def test_arity_of_events_is_checked_in_step_and_run(run):
    """The check of a 2-argument predicate's values, inlined in ``step`` and
    ``run``: a value of the wrong shape is an input error at its step, a tuple
    subclass of the right length is accepted."""
    from collections import namedtuple

    module = load_spec_text(FILE, "file.rv")
    pair = namedtuple("pair", "f m")
    good = [{"open": {pair("1", "r")}}, {"close": {"1"}}]
    mon = module.Monitor()
    assert (mon.run(good) if run else [mon.step(s) for s in good]) in (
        {"FILE": -1}, [{"FILE": True}, {"FILE": True}])
    for bad in [("1",), ("1", "r", "x"), "1r"]:
        mon = module.Monitor()
        mon.step({"open": {("0", "r")}})
        with pytest.raises(module.MonitorInputError) as e:
            if run:
                mon.run([{"open": {bad}}])
            else:
                mon.step({"open": {bad}})
        assert e.value.step == 1 and "'open' takes 2 arguments" in str(e.value)


# ---------------------------------------------------------------- witnesses


def _quantifier_of(node, var):
    if isinstance(node, ir.Quantifier) and node.var == var:
        return node
    for c in ir.children(node):
        found = _quantifier_of(c, var)
        if found is not None:
            return found
    return None


@HALF
@given(fo_nested(), fo_traces())
def test_witness_falsifies(formula, trace):
    """Whenever ``witness`` names a binding, the property is false and the
    binding falsifies it, by the reference: for each named variable (outermost
    first), the body of its forall is false under the binding so far. A
    property that is a forall over every value, when false, has a witness."""
    text = f"property P = {formula}\n"
    module = load_spec_text(text, "fo.rv")
    (prop,) = analyse(text, "fo.rv").properties
    ev = Evaluator(trace)
    ev.root = prop.formula
    fresh = [v for v in ev.values(prop.formula) if isinstance(v, _Fresh)]
    mon = module.Monitor()
    for i, step in enumerate(trace):
        holds = mon.step(step)["P"]
        w = mon.witness("P")
        if w is None:
            is_forall = isinstance(prop.formula, ir.Quantifier) and prop.formula.kind == "forall"
            assert holds or not (is_forall and prop.formula.domain is None), (text, i)
            continue
        assert not holds, (text, i, w)
        env, unused = {}, iter(fresh)
        for var, value in w.items():
            env[var] = next(unused) if value == module._UNSEEN else value
            q = _quantifier_of(prop.formula, var)
            assert q is not None and q.kind == "forall"
            assert not ev.holds(q.body, i, tuple(sorted(env.items()))), (text, i, w)


def test_witness_names_nested_foralls_and_leaves_out_exists():
    text = ("property FILE = forall f. close(f) -> exists m. previously (not close(f) since "
            "open(f, m))\n"
            "property NEST = forall x. s -> forall y. (q(x, y) -> forall z. r(x, y, z))\n"
            "property ALL = forall x. p(x)\n")
    mon = load_spec_text(text, "w.rv").Monitor()
    mon.step({"open": {(1, "r")}, "s": True})
    assert mon.witness("FILE") is None and mon.witness("NEST") is None
    assert mon.witness("ALL") == {"x": "(any value not seen so far)"}
    mon.step({"close": {"b", 10, 2}, "s": True, "q": {("a", "b"), ("a", "c")},
              "r": {("a", "b", "z")}, "p": {"x"}})
    assert mon.witness("FILE") == {"f": "2"}  # the smallest: numbers by value first
    assert mon.witness("NEST") == {"x": "a", "y": "b", "z": "(any value not seen so far)"}
    with pytest.raises(KeyError):
        mon.witness("NOPE")


def test_no_witness_while_the_property_holds():
    """A false forall under ``or`` at the top does not make the property false
    (found by the deep profile): only ``and`` leads to a property's witness."""
    text = ("property P = (forall X. (not (forall Y. (s)))) or (s)\n"
            "property Q = s -> forall x. p(x)\n"
            "property R = (forall x. p(x)) and (s or once s)\n")
    mon = load_spec_text(text, "w.rv").Monitor()
    assert mon.step({"s": True, "p": set()}) == {"P": True, "Q": False, "R": False}
    assert mon.witness("P") is None
    assert mon.witness("Q") is None  # a forall behind -> at the top names nothing
    assert mon.witness("R") == {"x": "(any value not seen so far)"}


def _generator_2_log(path, n=400, low=300):
    """DejaVu's FMSD'18 "generator 2" shape, small: files 1..n opened, closed
    in reverse down to low, reopened, closed again, one extra close of n."""
    lines = [f"open,{i},read" for i in range(1, n + 1)]
    lines += [f"close,{i}" for i in range(n, low - 1, -1)]
    lines += [f"open,{i},write" for i in range(low, n + 1)]
    lines += [f"close,{i}" for i in range(n, low - 1, -1)]
    lines.append(f"close,{n}")
    path.write_text("\n".join(lines) + "\n")
    return len(lines)


def test_check_reports_the_witness(tmp_path):
    from click.testing import CliRunner

    from rvspec.cli import main

    log = tmp_path / "g2.dejavu"
    n = _generator_2_log(log)
    spec = "specs/dejavu/file.rv"
    text = CliRunner().invoke(main, ["check", spec, "--trace", str(log)])
    assert text.exit_code == 1
    assert f"FILE: VIOLATED at step {n - 1}, {log}:{n} for f = 400  (" in text.output
    assert "\n    1 violating step\n" in text.output
    out = CliRunner().invoke(main, ["check", spec, "--trace", str(log), "--format", "json"])
    (prop,) = json.loads(out.output)["properties"]
    assert (prop["step"], prop["line"], prop["witness"]) == (n - 1, n, {"f": "400"})
    # a property that holds, or fails without a forall over every value, has none
    plain = tmp_path / "plain.rv"
    plain.write_text("property E = exists f. open(f, f)\n")
    out = CliRunner().invoke(main, ["check", str(plain), "--trace", str(log), "--format", "json"])
    assert "witness" not in json.loads(out.output)["properties"][0]
