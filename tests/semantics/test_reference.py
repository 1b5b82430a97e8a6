"""The reference evaluator on hand-worked traces: the oracle must itself follow
the documented semantics (issue 2), operator by operator, bound by bound."""

from __future__ import annotations

import pytest

from rvspec.codegen.compile import analyse
from rvspec.semantics.reference import evaluate


def ev(text, trace, prelude=""):
    (prop,) = analyse(prelude + f"property P = {text}\n").properties
    return evaluate(prop.formula, trace)


def bools(s: str):
    return [c == "1" for c in s]


def trace_of(**columns):
    """trace_of(p="0110", q="1000") -> [{p: False, q: True}, ...]"""
    n = len(next(iter(columns.values())))
    return [{k: v[i] == "1" for k, v in columns.items()} for i in range(n)]


@pytest.mark.parametrize("formula, p, expected", [
    ("previously p", "1101", "0110"),  # false at the first step
    ("once p", "0010", "0011"),
    ("historically p", "1101", "1100"),
    ("never p", "0010", "1100"),
    ("once[1:2] p", "10000", "01100"),  # distances 1 and 2, inclusive
    ("once[0:0] p", "1010", "1010"),
    ("once[2:] p", "1000", "0011"),
    ("historically[1:2] p", "10111", "11001"),  # vacuously true at step 0
    ("historically[0:1] p", "1101", "1100"),
    ("never[1:1] p", "0100", "1101"),
])
def test_unary_operators(formula, p, expected):
    assert ev(formula, trace_of(p=p)) == bools(expected)


@pytest.mark.parametrize("formula, p, q, expected", [
    ("p since q", "0110", "1000", "1110"),
    ("p since q", "0101", "1000", "1100"),  # p fails at 2
    ("p since q", "0000", "0101", "0101"),  # q now is enough
    ("p since[1:2] q", "1111", "1000", "0110"),
    ("p since[0:1] q", "1111", "1000", "1100"),
    ("p since[2:] q", "11111", "10000", "00111"),
    ("p since[1:3] q", "11011", "10000", "01000"),  # p broken at 2 stops it
])
def test_since(formula, p, q, expected):
    assert ev(formula, trace_of(p=p, q=q)) == bools(expected)


def test_time_bounds_use_the_time_field_inclusively():
    times = [0.0, 0.5, 1.0, 2.0, 2.25]
    trace = [{"p": i == 0, "time": t} for i, t in enumerate(times)]
    assert ev("once[500ms:1s] p", trace) == [False, True, True, False, False]
    assert ev("once[0s:1s] p", trace) == [True, True, True, False, False]
    assert ev("historically[0.5s:1.5s] p", trace) == [True, True, False, False, False]
    q = [{"p": True, "q": i == 1, "time": t} for i, t in enumerate(times)]
    assert ev("p since[1s:] q", q) == [False, False, False, True, True]


def test_numbers_and_arithmetic():
    trace = [{"x": 1.0, "y": 2.0}, {"x": -3.0, "y": 0.5}]
    assert ev("x + y * 2 > 4", trace) == [True, False]
    assert ev("abs(x) / 2 >= 1.5", trace) == [False, True]
    assert ev("-x == 3", trace) == [False, True]
    assert ev("0 < y < 1", trace) == [False, True]


def test_predicates_with_constants():
    trace = [{"at": {"a", 3}}, {"at": set(), "link": {("a", "two words")}}, {}]
    assert ev("at(a) and at(3)", trace) == [True, False, False]
    assert ev('link(a, "two words")', trace) == [False, True, False]
    assert ev("not at(b)", trace) == [True, True, True]


def test_connectives():
    tr = trace_of(p="0011", q="0101")
    assert ev("p and q", tr) == bools("0001")
    assert ev("p or q", tr) == bools("0111")
    assert ev("p -> q", tr) == bools("1101")
    assert ev("p <-> q", tr) == bools("1001")
    assert ev("not p", tr) == bools("1100")


def test_definitions_inline():
    pre = "def entered(X) = inside(X) and not previously inside(X)\n"
    trace = [{"inside": set()}, {"inside": {"e"}}, {"inside": {"e"}}]
    assert ev("entered(e)", trace, pre) == [False, True, False]
