"""Declared inputs: `input x: number`, `input p(domain)`, `event e(domain)`.

With declarations, every name a spec reads must be declared (as the kind it is
used as), constant arguments lie in their domains, the generated module carries
the declarations as data, and `rvspec check` refuses trace keys and predicate
values the declarations do not allow.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from rvspec.check.run import run_check, validate_declared
from rvspec.cli import main
from rvspec.codegen.compile import analyse, load_spec, load_spec_text
from rvspec.errors import SpecError, TraceError

SPECS = Path(__file__).resolve().parents[2] / "specs"

OFFICE = """\
domain node = {A, D, D1, D6A, N13, N15}
domain obstacle = {obstacles}
input orientation: number, moving: bool
input dangerously_close(obstacle), near(any)
event visit(node)
"""


def error_of(text: str) -> SpecError:
    with pytest.raises(SpecError) as e:
        analyse(text, "d.rv")
    return e.value


@pytest.mark.parametrize("body, message, column", [
    ("property P = never dangerously_clsoe(obstacles)",
     "'dangerously_clsoe' is not a declared input (did you mean 'dangerously_close'?)", 20),
    ("property P = !visit(D6a)", "'D6a' is not in domain 'node', the type of argument 1 of "
     "'visit' (did you mean 'D6A'?)", 21),
    ("property P = orientation", "'orientation' is used here as a Boolean signal, but declared "
     "as a number input", 14),
    ("property P = moving > 1", "'moving' is used here as a numeric signal, but declared as a "
     "bool input", 14),
    ("property P = visit(A, D)", "'visit' is used here as a predicate of 2 arguments, but "
     "declared as a predicate visit(node)", 14),
    ("property P = speed > 1", "'speed' is not a declared input", 14),
])
def test_undeclared_and_misused_inputs_are_located_errors(message, body, column):
    e = error_of(OFFICE + body + "\n")
    assert e.message == message
    assert (e.file, e.line, e.column) == ("d.rv", 6, column)


def test_declaration_errors():
    e = error_of("input visit(nodes)\nproperty P = visit(A)\n")
    assert "unknown domain 'nodes'" in e.message and (e.line, e.column) == (1, 7)
    e = error_of("input x: integer\nproperty P = x > 1\n")
    assert "unknown input type 'integer'" in e.message and (e.line, e.column) == (1, 10)
    e = error_of("input p: bool\ndef p = true\nproperty P = p\n")
    assert "'p' is already declared" in e.message
    e = error_of("input since: bool\nproperty P = true\n")
    assert "reserved word" in e.message


def test_declared_spec_compiles_and_carries_its_declarations():
    m = load_spec_text(OFFICE + "property ND = (visit(A) and once visit(D)) -> "
                       "(!visit(D6A) since visit(D))\nproperty F = forall X. near(X) -> moving\n")
    assert m.DECLARED_INPUTS == {"dangerously_close": ("obstacle",), "moving": "bool",
                                 "near": ("any",), "orientation": "number",
                                 "visit": ("node",)}
    assert m.DOMAINS == {"node": ("A", "D", "D1", "D6A", "N13", "N15"),
                         "obstacle": ("obstacles",)}
    # the names the monitor reads are unchanged (the INPUT half reads these)
    assert m.PREDICATES == {"near": 1, "visit": 1} and m.BOOLEAN_SIGNALS == ("moving",)
    undeclared = load_spec_text("property P = p\n")
    assert undeclared.DECLARED_INPUTS is None and undeclared.DOMAINS == {}


def test_definitions_with_parameters_are_checked_at_their_uses():
    # `entered(X)` is checked with its parameter as a stand-in: no domain error
    # there, but a use with a constant outside the domain is one.
    text = ("domain region = {eastway, westway}\ninput inside(region)\n"
            "def entered(X) = inside(X) and not previously inside(X)\n")
    analyse(text + "property P = entered(eastway)\n", "d.rv")
    e = error_of(text + "property P = entered(eastwya)\n")
    assert "'eastwya' is not in domain 'region'" in e.message and "eastway" in e.message


def test_specs_of_the_suite_declare_their_inputs():
    for name in ("safety", "routes", "missions"):
        m = load_spec(SPECS / f"{name}.rv")
        assert m.DECLARED_INPUTS is not None, name
        reads = set(m.BOOLEAN_SIGNALS) | set(m.NUMERIC_SIGNALS) | set(m.PREDICATES)
        assert reads <= set(m.DECLARED_INPUTS), name


# ------------------------------------------------------------------ traces


@pytest.fixture(scope="module")
def routes():
    return load_spec(SPECS / "routes.rv")


def test_validate_declared_refuses_unknown_keys_and_values(routes):
    validate_declared(routes, {"visit": {"D6A"}, "time": 1.0}, "t.jsonl", 3)
    with pytest.raises(TraceError) as e:
        validate_declared(routes, {"vist": {"D6A"}}, "t.jsonl", 3)
    assert (e.value.file, e.value.line) == ("t.jsonl", 3)
    assert e.value.message == "'vist' is not an input the spec declares (did you mean 'visit'?)"
    with pytest.raises(TraceError, match="'X99' is not in the domain of argument 1 of 'visit'"):
        validate_declared(routes, {"visit": frozenset({"X99"})}, "t.jsonl", 4)
    # a spec without declarations accepts any key
    validate_declared(load_spec_text("property P = p"), {"p": True, "q": 1}, "t", 1)


def test_run_check_validates_before_checking(routes):
    steps = [(1, {"visit": {"D"}}), (2, {"visit": {"D6a"}})]
    with pytest.raises(TraceError, match="'D6a' is not in the domain .*did you mean 'D6A'"):
        run_check(routes, steps, "t.jsonl")


@pytest.mark.parametrize("route, position, node", [
    ("D,D6a,A", 2, "D6a"), ("D,D1,N13,N15,D6a,A", 5, "D6a"), ("X99", 1, "X99"),
])
def test_route_nodes_outside_the_domain_are_errors(route, position, node):
    result = CliRunner().invoke(main, ["check", str(SPECS / "routes.rv"), "--route", route])
    assert result.exit_code == 2, result.output
    assert result.output.startswith("--route: error: ")
    assert f"{node!r} is not in the domain of argument 1 of 'visit' (node {position} of the " \
           "route)" in result.output


@pytest.mark.parametrize("route, position, item", [
    ("D;D6A;A", 1, "D;D6A;A"), ("D D6A A", 1, "D D6A A"), ("D,D1,N1З,A", 3, "N1З"),
])
def test_malformed_route_items_are_errors_before_the_domain(route, position, item):
    """A route item that is not a node name at all is a syntax error, located in --route."""
    result = CliRunner().invoke(main, ["check", str(SPECS / "routes.rv"), "--route", route])
    assert result.exit_code == 2, result.output
    assert result.output.startswith("--route:1:")
    assert f"error: route item {position} {item!r}" in result.output


def test_check_trace_with_a_misspelt_key(tmp_path):
    trace = tmp_path / "t.jsonl"
    trace.write_text(json.dumps({"orientation": 90, "inside": ["eastway"],
                                 "outside": [], "dangerously_clsoe": ["obstacles"]}) + "\n")
    result = CliRunner().invoke(main, ["check", str(SPECS / "safety.rv"), "--trace", str(trace)])
    assert result.exit_code == 2
    assert result.output.startswith(f"{trace}:1:59: error: 'dangerously_clsoe' is not an input "
                                    "the spec declares (did you mean 'dangerously_close'?)")
    trace.write_text(json.dumps({"orientation": 90, "inside": ["eastwya"],
                                 "dangerously_close": []}) + "\n")
    result = CliRunner().invoke(main, ["check", str(SPECS / "safety.rv"), "--trace", str(trace)])
    assert result.exit_code == 2 and "'eastwya' is not in the domain" in result.output
    assert "did you mean 'eastway'?" in result.output


def test_route_checks_unchanged_for_good_routes():
    runner = CliRunner()
    result = runner.invoke(main, ["check", str(SPECS / "routes.rv"), "--route",
                                  "D,D1,N13,N15,D6A,A"])
    assert result.exit_code == 1 and "ND: VIOLATED at step 5" in result.output
    result = runner.invoke(main, ["check", str(SPECS / "routes.rv"), "--route",
                                  "D,D1,N13,N15,N09,N11,D6B,A"])
    assert result.exit_code == 0, result.output


# ------------------------------------------------------------------ scenarios


def test_a_layer_spec_reading_what_the_layer_does_not_provide_is_a_scenario_error():
    from rvspec.nav.model.scenario import ScenarioError, SpecRef
    from rvspec.nav.monitors import load_spec_module

    # CA reads dangerously_close: the route layer gives only visit.
    ref = SpecRef(SPECS / "safety.rv", ("CA",))
    with pytest.raises(ScenarioError) as e:
        load_spec_module(ref, "specs.route", "properties", "office.yaml")
    assert str(e.value) == ("office.yaml: specs.route.properties[0]: CA reads "
                            "'dangerously_close', which the route layer does not provide "
                            "(it provides visit)")
    # ND reads visit: the trajectory layer does not give it.
    ref = SpecRef(SPECS / "routes.rv", ("SP", "ND"))
    with pytest.raises(ScenarioError, match=r"specs.trajectory.properties\[1\]: ND reads 'visit'"):
        load_spec_module(ref, "specs.trajectory", "properties", "office.yaml")
    # the office's own layers load
    load_spec_module(SpecRef(SPECS / "safety.rv", ("CA", "OWE", "OWW")), "specs.trajectory",
                     "properties", "office.yaml")
    load_spec_module(SpecRef(SPECS / "missions.rv", ("M1",)), "specs.mission", "missions",
                     "office.yaml")


@pytest.mark.parametrize("name, text", [
    ("t.log", "@0 visit(D)\n@1 vist(D6A)\n"),  # MonPoly
    ("t.dejavu", "visit,D\nvist,D6A\n"),  # DejaVu
    ("t.csv", "visit\nD\nD6A\n"),  # CSV: a value column; the second row is fine
])
def test_event_logs_with_misspelt_events(tmp_path, name, text):
    trace = tmp_path / name
    trace.write_text(text)
    result = CliRunner().invoke(main, ["check", str(SPECS / "routes.rv"), "--trace", str(trace)])
    if name == "t.csv":
        assert result.exit_code == 0, result.output
        return
    assert result.exit_code == 2
    column = {"t.log": 4, "t.dejavu": 1}[name]  # the event name's column
    assert result.output.startswith(f"{trace}:2:{column}: error: 'vist' is not an input the "
                                    "spec declares (did you mean 'visit'?)")
