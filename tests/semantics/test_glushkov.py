"""The position analysis: nullable/first/last/follow and the outermost repetition."""

from __future__ import annotations

import itertools
import re

import pytest
from hypothesis import given, settings
from regex_cases import SYMBOLS, re_pattern, regex_trees, spec_text

from rvspec.codegen.compile import analyse
from rvspec.lang import ir
from rvspec.semantics import glushkov


def regex_of(text: str) -> ir.Regex:
    """The mission regex of ``mission M = text`` after the real front end."""
    return analyse(f"mission M = {text}\n", "t.rv").missions[0].regex


def fs(*xs):
    return frozenset(xs)


def test_atom_positions_are_numbered_left_to_right():
    a = glushkov.automaton(regex_of("a; (b | c)*; a"))
    assert [f.name for f in a.atoms] == ["a", "b", "c", "a"]
    assert a.first == fs(0)
    assert a.last == fs(3)
    assert a.follow == (fs(1, 2, 3), fs(1, 2, 3), fs(1, 2, 3), fs())


def test_optional_has_no_self_loop():
    a = glushkov.automaton(regex_of("a?"))
    assert (a.nullable, a.first, a.last, a.follow) == (True, fs(0), fs(0), (fs(),))


def test_star_and_braces_loop():
    for text in ("a*", "a{*}"):
        a = glushkov.automaton(regex_of(text))
        assert (a.nullable, a.first, a.last, a.follow) == (True, fs(0), fs(0), (fs(0),))


def test_plus_loops_without_copying_positions():
    a = glushkov.automaton(regex_of("(a; b)+"))
    assert len(a.atoms) == 2
    assert (a.nullable, a.first, a.last) == (False, fs(0), fs(1))
    assert a.follow == (fs(1), fs(0))


def test_optional_items_of_a_sequence():
    a = glushkov.automaton(regex_of("a?; b?; c"))
    assert (a.nullable, a.first, a.last) == (False, fs(0, 1, 2), fs(2))
    assert a.follow == (fs(1, 2), fs(2), fs())
    b = glushkov.automaton(regex_of("a; b?; c?"))
    assert (b.nullable, b.first, b.last) == (False, fs(0), fs(0, 1, 2))
    assert b.follow == (fs(1, 2), fs(2), fs())


def test_star_of_empty_matching_body():
    a = glushkov.automaton(regex_of("(a?)*"))
    assert (a.nullable, a.follow) == (True, (fs(0),))
    b = glushkov.automaton(regex_of("(a?; b?)*"))
    assert b.first == b.last == fs(0, 1)
    assert b.follow == (fs(0, 1), fs(0, 1))


def test_nested_stars():
    a = glushkov.automaton(regex_of("((a; b*)*; c)*"))
    assert a.first == fs(0, 2)
    assert a.last == fs(2)
    assert a.follow == (fs(0, 1, 2), fs(0, 1, 2), fs(0, 2))


def test_optional_inside_plus_is_not_a_star_of_its_own():
    a = glushkov.automaton(regex_of("(a; b?)+; c"))
    assert a.follow == (fs(0, 1, 2), fs(0, 2), fs())
    assert not a.nullable


def test_predecessors():
    a = glushkov.automaton(regex_of("a; (b | c)*; a"))
    assert [a.predecessors(p) for p in range(4)] == [fs(), fs(0, 1, 2), fs(0, 1, 2),
                                                    fs(0, 1, 2)]


@pytest.mark.parametrize("text, positions, first, last", [
    ("(a; b)*", {0, 1}, {0}, {1}),
    ("(a | b)+", {0, 1}, {0, 1}, {0, 1}),
    ("x; (a; b)*", {1, 2}, {1}, {2}),
    ("x; (y; (a; b?)*)", {2, 3}, {2}, {2, 3}),  # nested sequences flatten
])
def test_outer_repetition(text, positions, first, last):
    rep = glushkov.automaton(regex_of(text)).repetition
    assert rep == glushkov.Repetition(frozenset(positions), frozenset(first), frozenset(last))


@pytest.mark.parametrize("text", ["a*; b", "(a; b)*?", "a | b*", "a; b"])
def test_no_outer_repetition(text):
    assert glushkov.automaton(regex_of(text)).repetition is None


def _accepts(a: glushkov.Automaton, word: str) -> bool:
    """Run the automaton as a table (fine in a test, never in a monitor)."""
    if not word:
        return a.nullable
    letter = [f.name for f in a.atoms]
    bits = {p for p in a.first if letter[p] == word[0]}
    for ch in word[1:]:
        bits = {p for q in bits for p in a.follow[q] if letter[p] == ch}
    return bool(bits & a.last)


WORDS = ["".join(w) for k in range(6) for w in itertools.product(SYMBOLS, repeat=k)]


@settings(max_examples=150, deadline=None)
@given(regex_trees(3))
def test_same_language_as_python_re(tree):
    """Every word of up to 5 symbols: accepted iff Python's re matches it."""
    a = glushkov.automaton(regex_of(spec_text(tree, list(SYMBOLS))))
    pattern = re.compile(re_pattern(tree))
    for word in WORDS:
        assert _accepts(a, word) == bool(pattern.fullmatch(word)), word
