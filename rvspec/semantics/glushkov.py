"""The position (Glushkov) analysis of a regular expression over formulas.

Every atom occurrence of the expression is a *position*, numbered from 0 in
left-to-right order. The analysis gives, for the whole expression:

- ``nullable``: the empty trace is in the language;
- ``first``: the positions a match can start with;
- ``last``: the positions a match can end with;
- ``follow[p]``: the positions that can come right after position ``p``.

A monitor keeps one bit per position ("a run of the expression ends here");
each step a position's bit is set when its atom holds and it can follow a set
bit, or, on the first step, when it is in ``first``.

The outermost repetition of a mission (``rounds``) is the top-level ``*`` or
``+``, or the one that is the last item of the top-level sequence; its body
occupies a contiguous range of positions because numbering is left to right.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from rvspec.lang import ir


@dataclass(frozen=True)
class Shape:
    """nullable/first/last of one sub-expression whose positions start at
    ``offset``; ``size`` is its number of positions."""

    offset: int
    size: int
    nullable: bool
    first: frozenset[int]
    last: frozenset[int]


@dataclass(frozen=True)
class Repetition:
    """The outermost repetition: its body's positions, first and last."""

    positions: frozenset[int]
    first: frozenset[int]
    last: frozenset[int]


@dataclass(frozen=True)
class Automaton:
    """The position automaton of a regex: atom, follow set per position."""

    atoms: tuple[ir.Formula, ...]
    nullable: bool
    first: frozenset[int]
    last: frozenset[int]
    follow: tuple[frozenset[int], ...]
    repetition: Repetition | None

    def predecessors(self, p: int) -> frozenset[int]:
        """The positions ``q`` with ``p`` in ``follow[q]``."""
        return self._predecessors[p]

    @functools.cached_property
    def _predecessors(self) -> tuple[frozenset[int], ...]:
        # One pass over the follow sets, not one per position (quadratic).
        preds: list[list[int]] = [[] for _ in self.atoms]
        for q, f in enumerate(self.follow):
            for p in f:
                preds[p].append(q)
        return tuple(frozenset(ps) for ps in preds)


class _PairCount:
    """Stands in for the follow sets in ``_walk`` to count the follow pairs
    (an upper bound: a pair added twice counts twice) without storing them."""

    def __init__(self):
        self.pairs = 0


def follow_pair_bound(regex: ir.Regex) -> int:
    """An upper bound on the number of follow pairs (the size of the automaton
    and of its generated code), in time linear in the regex's size."""
    count = _PairCount()
    _walk(regex, 0, count)
    return count.pairs


def atoms(regex: ir.Regex) -> tuple[ir.Formula, ...]:
    """The atom formula of each position, in position order."""
    if isinstance(regex, ir.ReAtom):
        return (regex.formula,)
    out: tuple[ir.Formula, ...] = ()
    for child in ir.children(regex):
        out += atoms(child)
    return out


def shape(regex: ir.Regex, offset: int = 0) -> Shape:
    """nullable, first and last of ``regex``, its positions numbered from
    ``offset``."""
    return _walk(regex, offset, None)


def follow(regex: ir.Regex) -> tuple[frozenset[int], ...]:
    """The follow set of every position of ``regex`` (numbered from 0)."""
    pairs: list[set[int]] = [set() for _ in atoms(regex)]
    _walk(regex, 0, pairs)
    return tuple(frozenset(s) for s in pairs)


def _walk_items(items, offset: int, follow):
    """Walk items laid out one after another from ``offset``; (shapes, end)."""
    parts = []
    at = offset
    for item in items:
        part = _walk(item, at, follow)
        parts.append(part)
        at += part.size
    return parts, at


def _walk(regex: ir.Regex, offset: int, follow: list[set[int]] | _PairCount | None) -> Shape:
    """Shape of ``regex``; when ``follow`` is given, add its follow pairs."""

    def link(sources, targets):
        if isinstance(follow, _PairCount):
            follow.pairs += len(sources) * len(targets)
        elif follow is not None:
            for q in sources:
                follow[q].update(targets)

    match regex:
        case ir.ReAtom():
            p = frozenset((offset,))
            return Shape(offset, 1, False, p, p)
        case ir.ReSeq(items=items):
            parts, at = _walk_items(items, offset, follow)
            # Whatever can end the prefix so far is followed by the next item's first.
            ends: frozenset[int] = frozenset()
            for part in parts:
                link(ends, part.first)
                ends = (part.last | ends) if part.nullable else part.last
            first: frozenset[int] = frozenset()
            for part in parts:
                first |= part.first
                if not part.nullable:
                    break
            return Shape(offset, at - offset, all(p.nullable for p in parts), first, ends)
        case ir.ReAlt(items=items):
            parts, at = _walk_items(items, offset, follow)
            return Shape(offset, at - offset, any(p.nullable for p in parts),
                         frozenset().union(*(p.first for p in parts)),
                         frozenset().union(*(p.last for p in parts)))
        case ir.ReStar(item=item):
            inner = _walk(item, offset, follow)
            link(inner.last, inner.first)
            return Shape(offset, inner.size, True, inner.first, inner.last)
        case ir.RePlus(item=item):
            # r+ is r; r* sharing r's positions: the loop edge, not a second copy.
            inner = _walk(item, offset, follow)
            link(inner.last, inner.first)
            return Shape(offset, inner.size, inner.nullable, inner.first, inner.last)
        case ir.ReOpt(item=item):
            # Unlike r*, r? adds no edge from last(r) back to first(r).
            inner = _walk(item, offset, follow)
            return Shape(offset, inner.size, True, inner.first, inner.last)
    raise TypeError(f"not a regular expression: {type(regex).__name__}")


def outer_repetition(regex: ir.Regex) -> tuple[ir.Regex, int] | None:
    """The body of the mission's outermost ``*``/``+`` and the number of its
    first position, or None: the top-level repetition, or the repetition that
    is the last item of the top-level sequence (nested sequences flattened)."""
    items = _flatten_seq(regex)
    last = items[-1]
    if not isinstance(last, (ir.ReStar, ir.RePlus)):
        return None
    offset = sum(len(atoms(item)) for item in items[:-1])
    return last.item, offset


def _flatten_seq(regex: ir.Regex) -> list[ir.Regex]:
    if isinstance(regex, ir.ReSeq):
        return [x for item in regex.items for x in _flatten_seq(item)]
    return [regex]


def automaton(regex: ir.Regex) -> Automaton:
    """The full position analysis of ``regex``."""
    whole = shape(regex)
    repetition = None
    found = outer_repetition(regex)
    if found is not None:
        body, offset = found
        b = shape(body, offset)
        repetition = Repetition(frozenset(range(offset, offset + b.size)), b.first, b.last)
    return Automaton(atoms(regex), whole.nullable, whole.first, whole.last, follow(regex),
                     repetition)
