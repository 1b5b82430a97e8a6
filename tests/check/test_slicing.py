"""`rvspec check --jobs N`: the trace checked in slices by the value of a top-level forall
variable gives the unsliced report (hypothesis-generated first-order specs and traces, and the
FILE property on a DejaVu log through the CLI on both executors); unsound shapes are refused
with exit 2, and events that cannot be sliced make the check fall back to the unsliced one."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from hypothesis import assume, given
from hypothesis import strategies as st
from strategies import fo_formula

from rvspec.check import slicing
from rvspec.check.run import run_check
from rvspec.check.traces import Schema, read_trace
from rvspec.cli import main
from rvspec.codegen.compile import load_spec
from rvspec.errors import SpecError

VALUES = ["a", "b", "c", "d", "e", "f", 1, 2, 30]  # c is also a constant of the specs


@st.composite
def sliceable_specs(draw):
    """One or two properties ``forall X. ...`` (or ``forall X, Y.``) whose bodies are the
    first-order tests' formulas: nested quantifiers, r/2 with variables and the constant c,
    comparisons with constants and (a shape to refuse) with other variables."""
    props = []
    for i, top in enumerate(draw(st.lists(st.sampled_from(["X", "Z"]), min_size=1,
                                          max_size=2))):
        bound = draw(st.sampled_from([(top,), (top, "Y")]))
        props.append(f"property P{i} = forall {', '.join(bound)}. "
                     f"({draw(fo_formula(bound))})\n")
    return "".join(props)


@st.composite
def traces(draw):
    steps = []
    for _ in range(draw(st.integers(1, 14))):
        step = {"s": draw(st.booleans())}
        for name in ("p", "q"):
            step[name] = draw(st.lists(st.sampled_from(VALUES), max_size=2, unique=True))
        step["r"] = draw(st.lists(st.tuples(st.sampled_from(VALUES), st.sampled_from(VALUES)),
                                  max_size=2, unique=True))
        steps.append(step)
    return steps


def write_jsonl(path, steps):
    path.write_text("".join(json.dumps(s) + "\n" for s in steps))
    return path


def report_json(report):
    return {"steps": report.steps, "ok": report.ok,
            "properties": [p.as_json() for p in report.properties]}


def unsliced(spec, trace, properties=()):
    module = load_spec(spec, properties)
    return run_check(module, read_trace(str(trace), Schema.of_module(module)), str(trace),
                     properties)


@given(sliceable_specs(), traces(), st.sampled_from([2, 3, 5]))
def test_sliced_reports_equal_unsliced(tmp_path_factory, text, steps, jobs):
    tmp = tmp_path_factory.mktemp("s")
    spec = tmp / "fo.rv"
    spec.write_text(text)
    try:
        slicing.plan_slicing(slicing.selected_spec(str(spec), ()))
    except SpecError as e:
        assert "--jobs cannot slice" in e.message
        assume(False)
    trace = write_jsonl(tmp / "t.jsonl", steps)
    fell_back = []
    got = slicing.check_sliced(str(spec), str(trace), None, (), jobs, "inline",
                               on_fallback=fell_back.append)
    assert report_json(got) == report_json(unsliced(str(spec), trace)), text
    assume(not fell_back)  # count only the examples that were really checked in slices


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


FILE = "property FILE = forall f. close(f) -> exists m. previously (not close(f) since open(f, m))\n"


@pytest.fixture(scope="module")
def file_log(tmp_path_factory):
    """The FILE property and a DejaVu log of 6000 events with a few violations."""
    from bench.first_order import file_log as events

    tmp = tmp_path_factory.mktemp("file")
    spec = tmp / "file.rv"
    spec.write_text(FILE + "property NOREOPEN = forall g. forall m. open(g, m) -> "
                    "not previously ((not close(g)) since open(g, m))\n")
    log = tmp / "file.dejavu"
    log.write_text("".join(f"open,{f},{m}\n" if k == "open" else f"close,{f}\n"
                           for k, f, m in events(6000, seed=3)))
    return spec, log


@pytest.mark.parametrize("executor", ["process", "dask"])
def test_cli_jobs_equal_unsliced_on_a_dejavu_log(file_log, executor):
    spec, log = file_log
    plain = cli("check", spec, "--trace", log, "--format", "json")
    assert plain.exit_code == 1, plain.output
    assert json.loads(plain.output)["properties"][0]["holds"] is False
    sliced = cli("check", spec, "--trace", log, "--format", "json", "--jobs", 2,
                 "--executor", executor)
    assert sliced.exit_code == 1, sliced.output
    assert sliced.output == plain.output
    if executor == "process":
        text = cli("check", spec, "--trace", log, "--jobs", 3)
        assert text.output == cli("check", spec, "--trace", log).output


def test_an_event_that_cannot_be_sliced_falls_back(tmp_path):
    spec = tmp_path / "r.rv"
    spec.write_text("property P = forall X. r(c, X) -> not once r(X, c)\n")
    trace = write_jsonl(tmp_path / "t.jsonl", [{"r": [["a", "b"]]}, {"r": [["b", "c"]]},
                                               {"r": [["c", "b"]]}])
    res = cli("check", spec, "--trace", trace, "--jobs", 2, "--format", "json")
    assert "checking without slices: line 2: the event r(b, c) cannot be sliced: it mixes " \
           "a constant of the spec with other values" in res.output
    assert res.exit_code == 1
    plain = cli("check", spec, "--trace", trace, "--format", "json")
    assert res.output.endswith(plain.output)
    # two values of one event in two slices
    router = slicing.Router(slicing.plan_slicing(slicing.selected_spec(
        str(_write(tmp_path / "q.rv", "property Q = forall X. r(X, X) or r(X, c)\n")), ())), 50)
    a, b = next((a, b) for a in VALUES for b in VALUES
                if slicing.slice_of(a, 50) != slicing.slice_of(b, 50))
    with pytest.raises(slicing.SliceRefused, match="belong to different slices"):
        router.target("r", (a, b), 7)
    assert router.target("r", ("c", "c"), 7) == router.ALL  # the constant's events: everywhere
    assert router.target("r", (a, a), 7) == slicing.slice_of(a, 50)


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ("property P = never p(a)\n", "cannot slice the property P: it is not of the form 'forall X"),
    ("property P = exists X. p(X)\n", "not of the form"),
    ("domain d = {a, b}\nproperty P = forall X in d. p(X)\n", "not of the form"),
    ("property P = forall X. exists Y. q(Y) and Y == X and p(X)\n",
     "it compares X with the variable Y"),
    ("property P = forall X. p(X) -> exists Y. once p(Y)\n",
     "the predicate p is read with X (at"),
    ("property P = forall X. p(X)\nproperty Q = forall Y. q(Y) -> once p(Y) or (exists Z. p(Z))\n",
     "the predicate p is read with Y"),
    ("property P = forall X. p(X)\nproperty Q = forall Y. q(Y) or (exists Z. p(Z))\n",
     "read with a sliced variable in one property and for any value in another"),
    ("property P = forall X. X == a\n", "no predicate takes X, so there is nothing to slice by"),
    ("goal inside\nmission M = inside(a)\n", "cannot slice the mission M"),
])
def test_unsound_shapes_are_refused(tmp_path, text, message):
    spec = _write(tmp_path / "s.rv", text)
    trace = write_jsonl(tmp_path / "t.jsonl", [{"p": ["a"], "q": [], "inside": []}])
    res = cli("check", spec, "--trace", trace, "--jobs", 2)
    assert res.exit_code == 2, res.output
    assert message in res.output and "Traceback" not in res.output


def test_jobs_needs_a_trace_file(tmp_path):
    spec = _write(tmp_path / "s.rv", "property P = forall X. p(X)\n")
    for args in (["--trace", "-"], ["--route", "a,b"], ["--trace", "t.jsonl", "--goals"]):
        res = CliRunner().invoke(main, ["check", str(spec), *args, "--jobs", "2"], input="{}\n")
        assert res.exit_code == 2 and "--jobs" in res.output, res.output


def test_a_block_of_foralls_is_sliced_by_a_variable_that_allows_it(tmp_path):
    spec = _write(tmp_path / "s.rv", "property P = forall X, Y. r(X, Y) -> X != Y\n"
                  "property Q = forall X, Y. q(Y) -> once r(Y, a)\n")
    with pytest.raises(SpecError, match="cannot slice the property P by X or Y"):
        slicing.plan_slicing(slicing.selected_spec(str(spec), ("P",)))
    plan = slicing.plan_slicing(slicing.selected_spec(str(spec), ("Q",)))
    assert plan.variables == {"Q": "Y"} and plan.positions == {"q": {0}, "r": {0}}


def test_an_inner_quantifier_of_the_same_name_is_another_variable(tmp_path):
    spec = _write(tmp_path / "s.rv", "property P = forall X. q(X) -> (exists X. p(X) and "
                  "X == a) or (exists Y. r(X, Y))\n")
    plan = slicing.plan_slicing(slicing.selected_spec(str(spec), ()))
    assert plan.positions == {"q": {0}, "r": {0}} and plan.shared == {"p": ((None,),)}
    assert "a" in plan.constants


def test_equal_values_share_a_slice():
    for n in (2, 3, 7):
        assert slicing.slice_of(1, n) == slicing.slice_of(1.0, n) == slicing.slice_of(True, n)
        assert slicing.slice_of(("a", 1), n) == slicing.slice_of(("a", 1.0), n)
    assert slicing.stable_key("1") != slicing.stable_key(1)
