"""The generated monitors against the reference semantics (rvspec.semantics.reference).

Property-based: random spec text over every operator (bounded ones with step
and time units, numeric comparisons with arithmetic, predicates applied to
constants) and random traces with strictly increasing times. Checked:
- ``step`` verdicts equal ``reference.evaluate`` at every position;
- the reference agrees on the optimised and the un-optimised IR, and a
  monitor generated from the un-optimised IR agrees too (so the passes are
  checked, not only code generation);
- ``batch_verdicts``/``batch`` from a random prefix state equal stepping
  copies of the monitor through each future;
- ``copy()`` is independent of the original; ``reset()`` restores the start.
Plus example-based tests of the monitor API and of ``MonitorInputError``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, note
from hypothesis import strategies as st
from strategies import (
    DEFAULT_SIGNATURE,
    Signature,
    default_leaves,
    default_specs,
    formula_text,
    prefix_and_futures,
    spec_text,
    traces,
)

from rvspec.codegen.compile import analyse, load_source, load_spec_text
from rvspec.codegen.python import ModuleGenerator
from rvspec.lang.build import build
from rvspec.lang.passes.resolve import resolve
from rvspec.semantics import reference

SIG = DEFAULT_SIGNATURE


def run(module, trace):
    mon = module.Monitor()
    return [mon.step(dict(s)) for s in trace]


def verdict_columns(steps, names):
    return {n: [v[n] for v in steps] for n in names}


# ---------------------------------------------------------------- step vs reference


@given(default_specs(), traces(SIG, max_size=10))
def test_step_equals_reference(text, trace):
    note(text)
    spec = analyse(text, "gen.rv")
    module = load_spec_text(text, "gen.rv")
    got = verdict_columns(run(module, trace), module.PROPERTIES)
    for prop in spec.properties:
        assert got[prop.name] == reference.evaluate(prop.formula, trace), prop.name


@given(default_specs(), traces(SIG, max_size=8))
def test_unoptimised_ir_agrees(text, trace):
    """Reference on resolved-but-not-optimised IR == reference on optimised IR
    == a monitor generated from the un-optimised IR."""
    note(text)
    raw = resolve(build(text, "gen.rv"), text)
    opt = analyse(text, "gen.rv")
    raw_module = load_source(ModuleGenerator(raw, text).generate())
    got = verdict_columns(run(raw_module, trace), raw_module.PROPERTIES)
    for p_raw, p_opt in zip(raw.properties, opt.properties, strict=True):
        want = reference.evaluate(p_raw.formula, trace)
        assert reference.evaluate(p_opt.formula, trace) == want, p_raw.name
        assert got[p_raw.name] == want, p_raw.name


@given(spec_text(formula_text(default_leaves(Signature(booleans=("p", "q"), time=False)),
                              seconds=False, max_leaves=6)),
       traces(Signature(booleans=("p", "q"), time=False), max_size=14))
def test_step_bounds_without_time(text, trace):
    """Step-counted intervals need no ``time`` field at all."""
    spec = analyse(text)
    module = load_spec_text(text)
    got = verdict_columns(run(module, trace), module.PROPERTIES)
    for prop in spec.properties:
        assert got[prop.name] == reference.evaluate(prop.formula, trace)


# ---------------------------------------------------------------- batch


@given(default_specs(max_leaves=6), prefix_and_futures())
def test_batch_equals_stepping_copies(text, data):
    prefix, futures, inputs, time = data
    note(text)
    module = load_spec_text(text)
    mon = module.Monitor()
    for s in prefix:
        mon.step(s)
    before = mon.copy()
    verdicts = mon.batch_verdicts(inputs, time=time)
    first = mon.batch(inputs, time=time)
    n, t = len(futures), len(futures[0])
    for name in module.PROPERTIES:
        v = verdicts[name]
        if not module._BATCH_NAMES and not module.USES_TIME:
            # A property with no inputs at all (folded to a constant): the batch
            # cannot know N and T; it answers one row for every candidate.
            v = np.broadcast_to(v, (n, t))
        assert v.shape == (n, t) and v.dtype == bool
    for row, future in enumerate(futures):
        c = mon.copy()
        stepped = verdict_columns([c.step(s) for s in future], module.PROPERTIES)
        for name in module.PROPERTIES:
            v = np.broadcast_to(verdicts[name], (n, t))
            assert list(v[row]) == stepped[name], (name, row)
            fails = [i for i, ok in enumerate(stepped[name]) if not ok]
            assert first[name][row] == (fails[0] if fails else -1)
    # batch leaves the monitor's state alone
    assert [mon.step(s) for s in futures[0]] == [before.step(s) for s in futures[0]]


# ---------------------------------------------------------------- copy and reset


@given(default_specs(max_leaves=6), traces(SIG, min_size=2, max_size=10), st.data())
def test_copy_is_independent_and_reset_restarts(text, trace, data):
    module = load_spec_text(text)
    cut = data.draw(st.integers(0, len(trace)))
    mon = module.Monitor()
    for s in trace[:cut]:
        mon.step(s)
    twin = mon.copy()
    assert twin.steps == mon.steps == cut
    # Drive the original through something else first: the copy must not notice.
    other = data.draw(traces(SIG, min_size=1, max_size=4,
                             start=(trace[cut - 1]["time"] + 0.25) if cut else 0.0))
    for s in other:
        mon.step(s)
    whole = run(module, trace)
    assert [twin.step(s) for s in trace[cut:]] == whole[cut:]
    mon.reset()
    assert mon.steps == 0
    assert [mon.step(s) for s in trace] == whole


# ---------------------------------------------------------------- examples


SAFETY = """
def going_east = 75 < orientation < 105
def entered(X) = inside(X) and not previously inside(X)
property CA = never dangerously_close(obstacles)
property OWE = inside(eastway) implies (going_east since entered(eastway))
"""


def test_api_constants():
    m = load_spec_text(SAFETY, "safety.rv")
    assert m.PROPERTIES == ("CA", "OWE")
    assert m.NUMERIC_SIGNALS == ("orientation",)
    assert m.PREDICATES == {"dangerously_close": 1, "inside": 1}
    assert m.USES_TIME is False
    assert m.SPEC_FILE == "safety.rv"


def test_owe_example():
    m = load_spec_text(SAFETY)
    mon = m.Monitor()
    E = frozenset({"eastway"})
    steps = [
        {"orientation": 0.0, "inside": frozenset(), "dangerously_close": frozenset()},
        {"orientation": 90.0, "inside": E},  # enters going east
        {"orientation": 80.0, "inside": E},
        {"orientation": 120.0, "inside": E},  # turns: violation
        {"orientation": 90.0, "inside": E},  # still violated (since broken)
        {"orientation": 0.0, "inside": frozenset()},  # left: holds again
        {"orientation": 100.0, "inside": E, "dangerously_close": {"obstacles"}},
    ]
    got = [mon.step(s) for s in steps]
    assert [v["OWE"] for v in got] == [True, True, True, False, False, True, True]
    assert [v["CA"] for v in got] == [True] * 6 + [False]


def test_predicates_accept_sets_lists_and_missing():
    m = load_spec_text("property P = at(a) or link(a, 3)")
    assert m.Monitor().step({"at": ["a"]}) == {"P": True}
    assert m.Monitor().step({"link": {("a", 3)}}) == {"P": True}
    assert m.Monitor().step({"link": [("a", 4)]}) == {"P": False}
    assert m.Monitor().step({}) == {"P": False}  # an absent predicate holds for nothing


def test_numpy_scalars_are_accepted():
    m = load_spec_text("property P = p and x > 1")
    assert m.Monitor().step({"p": np.bool_(True), "x": np.float32(2.0)}) == {"P": True}
    assert m.Monitor().step({"p": True, "x": np.int64(1)}) == {"P": False}


@pytest.mark.parametrize("state, message", [
    ({"x": 1.0}, "step 0: missing signal 'p' (read by P)"),
    ({"p": 1, "x": 1.0}, "step 0: signal 'p' must be true or false, got 1"),
    ({"p": True, "x": "3"}, "step 0: signal 'x' must be a number, got '3'"),
    ({"p": True, "x": float("nan")}, "step 0: signal 'x' is NaN"),
    ({"p": True, "x": True}, "step 0: signal 'x' must be a number, got True"),
    ({"p": True, "x": 1.0, "at": "a"},
     "step 0: predicate 'at' must be given a collection of the values it holds for, got 'a'"),
    ({"p": True, "x": 1.0, "at": [("a", 1)]},
     "step 0: predicate 'at' takes 1 argument, got the value ('a', 1)"),
    ([1, 2], "step 0: a step must be a mapping from signal names to values, got [1, 2]"),
])
def test_monitor_input_errors(state, message):
    m = load_spec_text("property P = p and x > 0 or at(a)")
    with pytest.raises(m.MonitorInputError) as e:
        m.Monitor().step(state)
    assert str(e.value) == message
    assert e.value.step == 0


def test_input_error_reports_step_index_and_signal():
    m = load_spec_text("property P = p")
    mon = m.Monitor()
    mon.step({"p": True})
    with pytest.raises(m.MonitorInputError) as e:
        mon.step({})
    assert (e.value.step, e.value.signal) == (1, "p")


def test_time_must_increase_strictly():
    m = load_spec_text("property P = once[0s:1s] p")
    mon = m.Monitor()
    mon.step({"p": True, "time": 1.0})
    with pytest.raises(m.MonitorInputError, match="time must increase strictly"):
        mon.step({"p": True, "time": 1.0})
    with pytest.raises(m.MonitorInputError, match="missing signal 'time'"):
        m.Monitor().step({"p": True})


def test_division_by_zero_is_an_input_error():
    m = load_spec_text("property P = x / y > 1")
    assert m.Monitor().step({"x": 3.0, "y": 2.0}) == {"P": True}
    with pytest.raises(m.MonitorInputError, match="division by zero"):
        m.Monitor().step({"x": 3.0, "y": 0.0})
    with pytest.raises(m.MonitorInputError, match="division by zero"):
        m.Monitor().batch_verdicts({"x": np.ones((2, 3)), "y": np.zeros((2, 3))})


def test_batch_input_errors():
    m = load_spec_text("property P = p and x > 0\nproperty Q = once[0s:1s] p")
    ok = {"p": np.ones((2, 3), bool), "x": np.ones((2, 3))}
    t = np.array([[0.0, 1, 2], [0, 1, 2]])
    assert m.Monitor().batch(ok, time=t)["P"].tolist() == [-1, -1]
    with pytest.raises(m.MonitorInputError, match="missing signal 'x'"):
        m.Monitor().batch({"p": np.ones((2, 3), bool)}, time=t)
    with pytest.raises(m.MonitorInputError, match="has NaN"):
        m.Monitor().batch({**ok, "x": np.full((2, 3), np.nan)}, time=t)
    with pytest.raises(m.MonitorInputError, match="must be a Boolean array"):
        m.Monitor().batch({**ok, "p": np.ones((2, 3))}, time=t)
    with pytest.raises(m.MonitorInputError, match="needs time="):
        m.Monitor().batch(ok)
    with pytest.raises(m.MonitorInputError, match="increase strictly"):
        m.Monitor().batch(ok, time=np.zeros((2, 3)))
    with pytest.raises(m.MonitorInputError, match="must be a dict"):
        m.Monitor().batch([1, 2])


def test_batch_broadcasts_rows():
    """A (1, T) or (T,) input broadcasts against (N, T) ones."""
    m = load_spec_text("property P = p since q")
    p = np.array([[True, True, False], [True, True, True]])
    q = np.array([[True, False, False]])
    out = m.Monitor().batch_verdicts({"p": p, "q": q})
    assert out["P"].tolist() == [[True, True, False], [True, True, True]]


def test_infinite_constant_in_generated_code():
    m = load_spec_text("property P = x < 1e300 * 1e300")
    assert m.Monitor().step({"x": 1.0}) == {"P": True}
    assert m.Monitor().batch_verdicts({"x": np.ones((1, 2))})["P"].tolist() == [[True, True]]


# ---------------------------------------------------------------- run (the stream loop)


@given(default_specs(), traces(SIG, max_size=10), st.integers(0, 10))
def test_run_equals_stepping(text, trace, split):
    """``run`` gives each property's first failure as stepping does, calls
    ``on_violation`` once per failing property, and leaves the same state:
    stepping on after a run agrees with stepping on after steps."""
    note(text)
    module = load_spec_text(text, "gen.rv")
    head, tail = trace[:split], trace[split:]
    stepped = module.Monitor()
    firsts = dict.fromkeys(module.PROPERTIES, -1)
    for i, s in enumerate(head):
        for name, ok in stepped.step(dict(s)).items():
            if not ok and firsts[name] < 0:
                firsts[name] = i
    ran = module.Monitor()
    called = []
    got = ran.run((dict(s) for s in head), lambda name, i: called.append((name, i)))
    assert got == firsts
    assert sorted(called) == sorted((n, i) for n, i in firsts.items() if i >= 0)
    assert ran.steps == stepped.steps == len(head)
    assert [ran.step(dict(s)) for s in tail] == [stepped.step(dict(s)) for s in tail]


def test_run_stops_at_bad_input_with_the_state_before_it():
    module = load_spec_text("property P = once p")
    mon = module.Monitor()
    with pytest.raises(module.MonitorInputError, match="step 2: missing signal 'p'"):
        mon.run([{"p": False}, {"p": True}, {}])
    assert mon.steps == 2
    assert mon.step({"p": False}) == {"P": True}


# ---------------------------------------------------------------- batch, exhaustively


EXHAUSTIVE_OPERATORS = [
    "previously a", "once a", "historically a", "a since b", "once[0:1] a", "once[1:2] a",
    "once[1:] a", "historically[0:1] a", "historically[1:] a", "a since[0:1] b",
    "a since[1:2] b", "a since[1:] b", "not a since (b and not a)",
]


@pytest.mark.parametrize("formula", EXHAUSTIVE_OPERATORS)
def test_batch_every_operator_on_every_small_future(formula):
    """From every prefix of up to 2 steps, every future of 3 steps over a and b
    (64 rows in one batch): batch verdicts equal stepping copies."""
    import itertools

    module = load_spec_text(f"property P = {formula}")
    steps = [dict(a=a, b=b) for a in (False, True) for b in (False, True)]
    futures = list(itertools.product(steps, repeat=3))
    inputs = {k: np.array([[s[k] for s in f] for f in futures]) for k in ("a", "b")}
    for n in range(3):
        for prefix in itertools.product(steps, repeat=n):
            mon = module.Monitor()
            for s in prefix:
                mon.step(s)
            got = mon.batch_verdicts(inputs)["P"]
            for row, future in enumerate(futures):
                c = mon.copy()
                assert list(got[row]) == [c.step(s)["P"] for s in future], (prefix, future)
