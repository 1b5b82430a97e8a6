"""Parse tree -> unresolved IR: items, intervals and units, literals, spans,
and the errors the builder raises (golden files tests/golden/build_*.txt;
regenerate with RVSPEC_REGEN_GOLDEN=1, see tests/conftest.py)."""

from __future__ import annotations

import pytest

from rvspec.errors import SpecError
from rvspec.lang import ir
from rvspec.lang.build import build


def body(text: str):
    (item,) = build(f"property P = {text}\n").items
    return item.body


@pytest.mark.parametrize("text, interval", [
    ("once[2:5] p", ir.Interval(2, 5, "steps")),
    ("once[0:0] p", ir.Interval(0, 0, "steps")),
    ("once[3:] p", ir.Interval(3, None, "steps")),
    ("once[500ms:2s] p", ir.Interval(0.5, 2.0, "seconds")),
    ("once[1.5s:] p", ir.Interval(1.5, None, "seconds")),
    ("once[0s:250ms] p", ir.Interval(0.0, 0.25, "seconds")),
    ("once[2.0:3] p", ir.Interval(2, 3, "steps")),
])
def test_intervals(text, interval):
    got = body(text).interval
    assert got == interval
    assert type(got.lo) is type(interval.lo)


def test_step_bounds_are_ints_and_time_bounds_floats():
    iv = body("once[2:5] p").interval
    assert isinstance(iv.lo, int) and isinstance(iv.hi, int)
    iv = body("once[2s:5s] p").interval
    assert isinstance(iv.lo, float) and isinstance(iv.hi, float)


def test_bounded_operators_carry_intervals():
    assert body("historically[1:2] p") == ir.Historically(ir.Name("p"), ir.Interval(1, 2, "steps"))
    assert body("p since[1s:] q") == ir.Since(ir.Name("p"), ir.Name("q"),
                                              ir.Interval(1.0, None, "seconds"))
    assert body("never[0:3] p") == ir.Historically(ir.Not(ir.Name("p")),
                                                   ir.Interval(0, 3, "steps"))


def test_items():
    spec = build("def d(X, Y) = at(X) and at(Y)\ndomain Z = {a, 2, \"c d\"}\n"
                 "goal g, h\nproperty P = d(a, b)\n", "f.rv")
    d, z, g, pr = spec.items
    assert d == ir.Definition("d", ("X", "Y"), ir.And((
        ir.Apply("at", (ir.Ident("X"),)), ir.Apply("at", (ir.Ident("Y"),)))))
    assert z == ir.DomainDecl("Z", (ir.Value("a"), ir.Value(2), ir.Value("c d")))
    assert g == ir.GoalDecl(("g", "h"))
    assert pr == ir.PropertyDecl("P", ir.Apply("d", (ir.Ident("a"), ir.Ident("b"))))
    assert spec.path == "f.rv"


@pytest.mark.parametrize("literal, value", [
    ('"plain"', "plain"),
    ("'single'", "single"),
    (r'"with \"quote\""', 'with "quote"'),
    (r'"back\\slash"', "back\\slash"),
    (r'"tab\there"', "tab\there"),
    ("42", 42),
])
def test_argument_literals(literal, value):
    assert body(f"at({literal})") == ir.Apply("at", (ir.Value(value),))


@pytest.mark.parametrize("text, value", [
    ("1", 1.0), ("2.5", 2.5), (".5", 0.5), ("1e3", 1000.0), ("2.5E-1", 0.25),
])
def test_number_literals(text, value):
    assert body(f"x > {text}") == ir.RawCompare(">", ir.Name("x"), ir.Number(value))


def test_spans_point_at_the_source():
    text = "def going_east = 75 < orientation < 105\nproperty OWE = once going_east\n"
    spec = build(text, "s.rv")
    d, prop = spec.items
    assert (d.span.file, d.span.line, d.span.column) == ("s.rv", 1, 5)
    assert (prop.span.line, prop.span.column) == (2, 10)
    once = prop.body
    assert (once.span.line, once.span.column, once.span.end_column) == (2, 16, 31)
    name = once.arg
    assert (name.span.line, name.span.column, name.span.end_column) == (2, 21, 31)


def test_spans_do_not_take_part_in_equality():
    a = body("p and q")
    b = build("\n\n   property   P   =   p   and   q").items[0].body
    assert a == b and hash(a) == hash(b)
    assert a.span != b.span


BUILD_ERRORS = {
    "mixed_units": "property P = once[1:2s] p\n",
    "empty_interval": "property P = once[5:2] p\n",
    "empty_time_interval": "property P = p since[2s:1500ms] q\n",
    "fractional_step_bound": "property P = once[0.5:2] p\n",
    "repeated_parameter": "def d(X, X) = at(X)\nproperty P = d(a, b)\n",
}


@pytest.mark.parametrize("name", list(BUILD_ERRORS))
def test_build_error_golden(name, golden):
    """These errors are raised inside the Lark transformer; they must reach the
    user as SpecError (they used to escape wrapped in lark's VisitError)."""
    with pytest.raises(SpecError) as e:
        build(BUILD_ERRORS[name], f"{name}.rv")
    golden(f"build_{name}", e.value.format())


def test_mixed_units_is_a_spec_error_not_an_internal_error():
    with pytest.raises(SpecError, match="both count steps or both measure time"):
        build("property P = once[1:2s] p\n")


@pytest.mark.parametrize("text", ["property not = p", "def once = 3", "mission since = a",
                                  "domain in = {a}"])
def test_reserved_words_cannot_name_items(text):
    with pytest.raises(SpecError, match="is a reserved word"):
        build(text, "r.rv")
