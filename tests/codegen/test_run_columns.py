"""``Monitor.run_columns`` (T steps of one trace as columns, the state carried
from chunk to chunk) against ``step`` and against the reference semantics.

Hypothesis draws a spec over every operator (bounded ones with step and time
units, so windows span chunks), a trace, and a cut of it into chunks of any
sizes (1 up to the whole trace). Checked after each chunk: the first failing
step of every property in the chunk equals stepping's and the reference's, and
the monitor's state slots equal those of a monitor stepped to the same point.
"""

from __future__ import annotations

import collections

import numpy as np
import pytest
from hypothesis import given, note
from hypothesis import strategies as st
from strategies import DEFAULT_SIGNATURE, default_specs, futures_to_batch, traces

from rvspec.codegen.compile import analyse, load_spec_text
from rvspec.semantics import reference

SIG = DEFAULT_SIGNATURE


def columns_of(chunk):
    inputs, time = futures_to_batch([chunk], SIG)
    cols = {k: ({v: a[0] for v, a in x.items()} if isinstance(x, dict) else x[0])
            for k, x in inputs.items()}
    return cols, None if time is None else time[0]


def slots(mon):
    out = {}
    for name in type(mon).__slots__:
        v = getattr(mon, name)
        out[name] = list(v.cands) if hasattr(v, "cands") else v
    return out


@st.composite
def cuts(draw, n):
    sizes, left = [], n
    while left:
        k = draw(st.integers(1, left))
        sizes.append(k)
        left -= k
    return sizes


@given(default_specs(max_leaves=7), traces(SIG, max_size=14), st.data())
def test_chunks_equal_step_and_reference(text, trace, data):
    note(text)
    sizes = data.draw(cuts(len(trace)))
    module = load_spec_text(text, "gen.rv")
    spec = analyse(text, "gen.rv")
    ref = {p.name: reference.evaluate(p.formula, trace) for p in spec.properties}
    fast, slow = module.Monitor(), module.Monitor()
    start = 0
    for k in sizes:
        chunk = trace[start:start + k]
        cols, time = columns_of(chunk)
        got = fast.run_columns(cols, time=time, length=k)
        stepped = [slow.step(dict(s)) for s in chunk]
        for name in module.PROPERTIES:
            want = next((start + i for i, v in enumerate(stepped) if not v[name]), -1)
            assert got[name] == want, (name, sizes)
            assert want == next((start + i for i in range(k) if not ref[name][start + i]), -1)
        assert slots(fast) == slots(slow), sizes
        start += k


SPEC = """
property W = p since[2:5] q
property WT = p since[0.5s:1.25s] q
property H = historically[0:3] p
property O = once[2:] q
property N = q since[0s:0.75s] p
property P = previously p and once q
"""


@pytest.mark.parametrize("chunk", [1, 2, 3, 7, 64, 1000])
def test_long_trace_in_chunks(chunk):
    """Windows spanning chunks on a longer trace, in steps and seconds (times
    that are not multiples of a power of two, so clock differences round)."""
    module = load_spec_text(SPEC, "long.rv")
    rng = np.random.default_rng(chunk)
    n = 1000
    p, q = rng.random(n) < 0.8, rng.random(n) < 0.3
    time = np.cumsum(rng.choice([0.1, 0.2, 0.25, 0.3], n))
    slow = module.Monitor()
    want = collections.defaultdict(lambda: -1)
    for i in range(n):
        for name, v in slow.step({"p": bool(p[i]), "q": bool(q[i]), "time": float(time[i])}).items():
            if not v and want[name] < 0:
                want[name] = i
    fast = module.Monitor()
    got = collections.defaultdict(lambda: -1)
    for a in range(0, n, chunk):
        r = fast.run_columns({"p": p[a:a + chunk], "q": q[a:a + chunk]}, time=time[a:a + chunk])
        for name, s in r.items():
            if s >= 0 and got[name] < 0:
                got[name] = s
    assert dict(got) == dict(want)
    assert slots(fast) == slots(slow)


def test_bad_chunk_leaves_the_state():
    module = load_spec_text("property A = once[0s:2s] (x > 1)", "bad.rv")
    mon = module.Monitor()
    mon.run_columns({"x": np.array([2.0, 0.0])}, time=np.array([0.0, 1.0]))
    before = slots(mon)
    for cols, time in [({"x": np.array([1.0, np.nan])}, [2.0, 3.0]),
                       ({"x": np.array([1.0, 1.0])}, [0.5, 3.0]),  # not after the last time
                       ({"x": np.array([1.0, 1.0])}, [3.0, 3.0]),
                       ({"x": np.array([True, False])}, [2.0, 3.0]),
                       ({}, [2.0, 3.0])]:
        with pytest.raises(module.MonitorInputError):
            mon.run_columns(cols, time=np.array(time))
        assert slots(mon) == before
    with pytest.raises(module.MonitorInputError):
        mon.run_columns({"x": np.array([1.0])}, time=None)
    assert mon.run_columns({"x": np.array([], dtype=float)}, time=np.array([])) == {"A": -1}
    assert slots(mon) == before


def test_no_run_columns_for_missions_and_open_quantifiers():
    assert not hasattr(load_spec_text("property F = forall f. p(f)", "q.rv").Monitor,
                       "run_columns")
    assert not hasattr(load_spec_text("goal at\nmission M = at(a); at(b)", "m.rv").Monitor,
                       "run_columns")
    assert hasattr(load_spec_text("property F = forall f in {a, b}. p(f)", "d.rv").Monitor,
                   "run_columns")
