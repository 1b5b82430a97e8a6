"""Generated robustness (modules compiled with robustness=True) against the reference
(rvspec.semantics.robustness) at every step: ``step`` then ``robustness(name)``, ``run`` over
chunks, ``batch_robustness`` from a random prefix, ``copy``; random specs over every
operator (bounded ones counting steps and seconds, comparisons with arithmetic,
predicates). Plus: the module without robustness says how to get it, the Boolean code of a
robust module is the Boolean module's, quantifiers over every value are refused at compile
time, and missions have no robustness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, note, settings
from hypothesis import strategies as st
from strategies import DEFAULT_SIGNATURE, default_specs, prefix_and_futures, traces
from test_runtime_split import SPECS, undefined_globals  # the same directory's

from rvspec.codegen.compile import analyse, compile_file, compile_source, load_spec_text
from rvspec.errors import SpecError
from rvspec.semantics import reference
from rvspec.semantics.robustness import robustness

SIG = DEFAULT_SIGNATURE


def same(a: float, b: float) -> bool:
    return a == b or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)


@given(default_specs(), traces(SIG, max_size=10))
def test_step_robustness_equals_reference(text, trace):
    note(text)
    spec = analyse(text, "gen.rv")
    module = load_spec_text(text, "gen.rv", robustness=True)
    want = {p.name: robustness(p.formula, trace) for p in spec.properties}
    verdicts = {p.name: reference.evaluate(p.formula, trace) for p in spec.properties}
    mon = module.Monitor()
    for i, state in enumerate(trace):
        got = mon.step(dict(state))
        for name in module.PROPERTIES:
            assert got[name] == verdicts[name][i], (name, i)
            assert same(mon.robustness(name), want[name][i]), (name, i)


@given(default_specs(), traces(SIG, min_size=1, max_size=12), st.data())
def test_run_and_copy_carry_the_robustness_state(text, trace, data):
    spec = analyse(text, "gen.rv")
    module = load_spec_text(text, "gen.rv", robustness=True)
    want = {p.name: robustness(p.formula, trace) for p in spec.properties}
    cut = data.draw(st.integers(1, len(trace)))
    mon = module.Monitor()
    mon.run(dict(s) for s in trace[:cut])
    for name in module.PROPERTIES:
        assert same(mon.robustness(name), want[name][cut - 1]), name
    other = mon.copy()
    rest = trace[cut:]
    mon.run(dict(s) for s in rest)
    for i, state in enumerate(rest):
        other.step(dict(state))
        for name in module.PROPERTIES:
            assert same(other.robustness(name), want[name][cut + i]), name
    for name in module.PROPERTIES:
        assert same(mon.robustness(name), want[name][-1]), name
    mon.reset()
    with pytest.raises(module.MonitorInputError, match="no step"):
        mon.robustness(module.PROPERTIES[0])


@given(default_specs(max_leaves=6), prefix_and_futures())
def test_batch_robustness_equals_reference(text, data):
    prefix, futures, inputs, time = data
    note(text)
    spec = analyse(text, "gen.rv")
    module = load_spec_text(text, "gen.rv", robustness=True)
    mon = module.Monitor()
    for s in prefix:
        mon.step(dict(s))
    before = mon.copy()
    got = mon.batch_robustness(inputs, time=time)
    n, t = len(futures), len(futures[0])
    for p in spec.properties:
        r = got[p.name]
        assert r.shape == (n, t) and r.dtype == float
        for row, future in enumerate(futures):
            want = robustness(p.formula, prefix + future)[len(prefix):]
            assert all(same(a, b) for a, b in zip(r[row].tolist(), want, strict=True)), (p.name, row)
    # the monitor's state is left as it was
    for s in futures[0]:
        mon.step(dict(s))
        before.step(dict(s))
        for name in module.PROPERTIES:
            assert mon.robustness(name) == before.robustness(name)


def test_boolean_code_is_unchanged_and_the_plain_module_says_how():
    text = "property P = x > 1 since once[1:2] p\n"
    plain = compile_source(text)
    assert "_RWindow" not in plain and "_rb_" not in plain and "r0 =" not in plain
    module = load_spec_text(text)
    mon = module.Monitor()
    mon.step({"x": 2.0, "p": True})
    with pytest.raises(module.MonitorInputError, match="compiled without robustness"):
        mon.robustness("P")
    with pytest.raises(module.MonitorInputError, match="compiled without robustness"):
        mon.batch_robustness({"x": np.zeros((2, 3)), "p": np.zeros((2, 3), dtype=bool)})
    robust = compile_source(text, robustness=True)
    assert "def run_columns" not in robust
    # every Boolean line of the plain step is in the robust step, in order
    def step_lines(src):
        body = src.split("    def step(self, state):")[1].split("    def run(")[0]
        return [ln for ln in body.splitlines() if ln.strip()]
    plain_lines, robust_lines = step_lines(plain), iter(step_lines(robust))
    assert all(any(ln == r for r in robust_lines) for ln in plain_lines)


def test_examples():
    module = load_spec_text("property A = x > 1.5\nproperty B = not (x == 2)\n"
                            "property C = previously (x < 0)\nproperty D = p and x != 1\n",
                            robustness=True)
    mon = module.Monitor()
    mon.step({"x": 2.0, "p": True})
    assert [mon.robustness(n) for n in "ABCD"] == [0.5, 0.0, -math.inf, 1.0]
    mon.step({"x": -1.0, "p": False})
    assert [mon.robustness(n) for n in "ABCD"] == [-2.5, 3.0, -2.0, -math.inf]
    with pytest.raises(module.MonitorInputError, match="no property named 'E'"):
        mon.robustness("E")


def test_quantifiers_over_every_value_are_refused_with_their_place():
    text = "property P = forall X. at(X) implies once ready(X)\n"
    compile_source(text)  # fine without robustness
    with pytest.raises(SpecError, match="robustness is not generated for quantifiers") as e:
        compile_source(text, "q.rv", robustness=True)
    assert "q.rv:1:14" in str(e.value)
    # over a finite domain: the and of its cases, min of theirs
    module = load_spec_text("property P = forall X in {a, b}. at(X) or x > 1\n", robustness=True)
    mon = module.Monitor()
    mon.step({"at": {"a"}, "x": 0.5})
    assert mon.robustness("P") == -0.5


def test_missions_have_no_robustness():
    module = load_spec_text("property P = x > 0\nmission M = (a; b)*\n", robustness=True)
    mon = module.Monitor()
    mon.step({"x": 1.0, "a": True, "b": False})
    assert mon.robustness("P") == 1.0
    with pytest.raises(module.MonitorInputError, match="missions have no robustness"):
        mon.robustness("M")


@settings(max_examples=30)
@given(default_specs())
def test_robust_modules_define_what_they_read(text):
    source = compile_source(text, "<t>", robustness=True)
    assert undefined_globals(source) == set()
    assert "class _RWindow" in source or "_RWindow(" not in source


def test_suite_specs_compile_with_robustness():
    compiled = 0
    for spec in SPECS:
        try:
            source = compile_file(spec, robustness=True)
        except SpecError as e:
            assert "quantifiers over every value" in str(e), spec
            continue
        assert undefined_globals(source) == set(), spec
        compiled += 1
    assert compiled >= 5
