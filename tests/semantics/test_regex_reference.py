"""The mission reference (rvspec.semantics.regex_reference) against Python's re and by hand."""

from __future__ import annotations

import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from regex_cases import SYMBOLS, Viability, leaf_count, re_pattern, regex_trees, spec_text

from rvspec.codegen.compile import analyse
from rvspec.lang import ir
from rvspec.semantics import regex_reference
from rvspec.semantics.regex_reference import Status


def mission(text: str, prelude: str = "") -> ir.Spec:
    return analyse(f"{prelude}mission M = {text}\n", "t.rv")


def symbol_trace(word: str) -> list[dict]:
    return [{"at": frozenset((ch,))} for ch in word]


GOAL_ATOMS = [f"at({x})" for x in SYMBOLS]


@settings(max_examples=150, deadline=None)
@given(regex_trees(3, max_leaves=5), st.text(SYMBOLS, max_size=7))
def test_against_python_re_on_symbol_traces(tree, word):
    """matched on every prefix as re.fullmatch; alive iff the prefix can be
    completed; goals = the symbols that keep it completable."""
    spec = mission(spec_text(tree, GOAL_ATOMS), "goal at\n")
    regex = spec.missions[0].regex
    trace = symbol_trace(word)
    pattern = re.compile(re_pattern(tree))
    viable = Viability(pattern.pattern, leaf_count(tree))
    assert regex_reference.matches(regex, trace) == [
        bool(pattern.fullmatch(word[:i + 1])) for i in range(len(word))]
    initial, after = regex_reference.statuses(regex, trace, spec.goal_predicates)
    assert initial.matched == bool(pattern.fullmatch("")) == regex_reference.nullable(regex)
    assert initial.alive
    assert initial.goals == viable.next_symbols("")
    for i, status in enumerate(after):
        prefix = word[:i + 1]
        assert status.matched == bool(pattern.fullmatch(prefix)), prefix
        assert status.alive == viable(prefix), prefix
        assert status.goals == (viable.next_symbols(prefix) if status.alive else frozenset())


OVERLAPPING = ["a", "b", "a and not b", "once a", "previously b", "a or c", "b since c"]


@settings(max_examples=150, deadline=None)
@given(regex_trees(len(OVERLAPPING), max_leaves=5),
       st.lists(st.fixed_dictionaries({x: st.booleans() for x in "abc"}), max_size=7))
def test_derivatives_agree_with_the_recursive_matcher(tree, trace):
    """Two definitions of matched inside the reference, on overlapping atoms."""
    regex = mission(spec_text(tree, OVERLAPPING)).missions[0].regex
    _, after = regex_reference.statuses(regex, trace)
    assert [s.matched for s in after] == regex_reference.matches(regex, trace)
    # Once dead, always dead, and a matching prefix is alive.
    for before, now in zip(after, after[1:], strict=False):
        assert before.alive or not now.alive
    assert all(s.alive for s in after if s.matched)


def run(text, word, prelude="goal at\n"):
    spec = mission(text, prelude)
    return regex_reference.statuses(spec.missions[0].regex, symbol_trace(word),
                                    spec.goal_predicates)


def rounds(text, word):
    return [s.rounds for s in run(text, word)[1]]


@pytest.mark.parametrize("text, word, expected", [
    ("(at(a); at(b))*", "ababa", [0, 1, 1, 2, 2]),
    ("(at(a); at(b))+", "abab", [0, 1, 1, 2]),
    ("at(c); (at(a); at(b))*", "cabab", [0, 0, 1, 1, 2]),
    ("(at(a); at(b)?)*", "aabab", [1, 2, 2, 3, 3]),
    ("(at(a)?)*", "aaa", [1, 2, 3]),
    ("(at(a)*)*", "aaa", [1, 2, 3]),  # the most iterations over the runs
    ("(at(a); at(b))*; at(c)", "abab", [0, 0, 0, 0]),  # not the last item: not counted
    ("(at(a); at(b))*", "abb", [0, 1, 0]),  # dead: no active run
])
def test_rounds_by_hand(text, word, expected):
    assert rounds(text, word) == expected


def test_status_sequence_by_hand():
    initial, after = run("at(a); (at(b) | at(c))*", "abcb")
    assert initial == Status(False, True, frozenset("a"), 0)
    assert after == [Status(True, True, frozenset("bc"), 0),
                     Status(True, True, frozenset("bc"), 1),
                     Status(True, True, frozenset("bc"), 2),
                     Status(True, True, frozenset("bc"), 3)]
    _, dead = run("at(a); at(b)", "ac")
    assert dead[1] == Status(False, False, frozenset(), 0)


def test_only_exact_goal_predicates_name_goals():
    initial, _ = run("(at(a) and at(b)) | at(c) | other(d)", "")
    assert initial.goals == frozenset("c")
