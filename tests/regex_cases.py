"""Random regular expressions for the mission tests, as spec text and as Python ``re``.

A regex is drawn as a small tree whose leaves index into a list of atoms;
``spec_text`` writes it in the spec language (every operand parenthesised, so
precedence never matters) and ``re_pattern`` writes it for Python's ``re``
with one letter per leaf atom, for traces where exactly one symbol holds per
step. ``viable`` decides by brute force whether a word can still be completed.
"""

from __future__ import annotations

import itertools
import re

from hypothesis import strategies as st

SYMBOLS = "abc"


def regex_trees(n_atoms: int, max_leaves: int = 6) -> st.SearchStrategy:
    """Trees: ("atom", i), ("seq"|"alt", l, r), ("star"|"plus"|"opt"|"braces", x)."""
    leaves = st.integers(0, n_atoms - 1).map(lambda i: ("atom", i))

    def extend(inner):
        return st.one_of(
            st.tuples(st.sampled_from(["seq", "alt"]), inner, inner),
            st.tuples(st.sampled_from(["star", "plus", "opt", "braces"]), inner),
        )

    return st.recursive(leaves, extend, max_leaves=max_leaves)


def spec_text(tree, atoms: list[str]) -> str:
    match tree:
        case ("atom", i):
            return atoms[i]
        case ("seq", a, b):
            return f"({spec_text(a, atoms)}); ({spec_text(b, atoms)})"
        case ("alt", a, b):
            return f"({spec_text(a, atoms)}) | ({spec_text(b, atoms)})"
        case ("star", x):
            return f"({spec_text(x, atoms)})*"
        case ("braces", x):
            return f"({spec_text(x, atoms)}){{*}}"
        case ("plus", x):
            return f"({spec_text(x, atoms)})+"
        case ("opt", x):
            return f"({spec_text(x, atoms)})?"
    raise ValueError(tree)


def re_pattern(tree, letters: str = SYMBOLS) -> str:
    match tree:
        case ("atom", i):
            return letters[i]
        case ("seq", a, b):
            return f"(?:{re_pattern(a, letters)})(?:{re_pattern(b, letters)})"
        case ("alt", a, b):
            return f"(?:{re_pattern(a, letters)}|{re_pattern(b, letters)})"
        case ("star" | "braces", x):
            return f"(?:{re_pattern(x, letters)})*"
        case ("plus", x):
            return f"(?:{re_pattern(x, letters)})+"
        case ("opt", x):
            return f"(?:{re_pattern(x, letters)})?"
    raise ValueError(tree)


def leaf_count(tree) -> int:
    return 1 if tree[0] == "atom" else sum(leaf_count(t) for t in tree[1:])


class Viability:
    """Whether a word is a prefix of some word of the pattern's language, by
    trying every completion up to ``bound`` letters (the number of atom
    occurrences suffices: a shortest completion never repeats a position)."""

    def __init__(self, pattern: str, bound: int, alphabet: str = SYMBOLS):
        self.regex = re.compile(pattern)
        self.bound = bound
        self.alphabet = alphabet
        self.memo: dict[str, bool] = {}

    def __call__(self, word: str) -> bool:
        known = self.memo.get(word)
        if known is None:
            known = self.memo[word] = any(
                self.regex.fullmatch(word + "".join(rest))
                for k in range(self.bound + 1)
                for rest in itertools.product(self.alphabet, repeat=k))
        return known

    def next_symbols(self, word: str) -> frozenset[str]:
        return frozenset(x for x in self.alphabet if self(word + x))
