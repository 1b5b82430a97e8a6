"""Reference semantics of missions, the oracle the mission monitors are tested against.

Two definitions, both independent of the position (Glushkov) construction:

- ``matches``: a plain recursive matcher. ``_ends(r, j)`` is the set of ``k``
  such that steps ``j..k-1`` match ``r``; the prefix ``0..i`` is in the
  language iff ``i + 1`` is in ``_ends(regex, 0)``.
- ``statuses``: Antimirov partial derivatives of the *linearised* expression
  (each atom occurrence a distinct letter). A step reads every letter whose
  atom holds; the state is the set of derivatives. After a step:
  ``matched`` = some derivative is nullable; ``alive`` = the set is not empty;
  ``goals`` = the goals of the letters that have a derivative from some state
  (the letters the trace can enter next); ``rounds`` = the most completed
  iterations of the outermost repetition over the derivatives, which count
  the iterations they have started.

Atoms are evaluated with ``rvspec.semantics.reference.Evaluator``, so past operators in
atoms have their reference meaning too.
"""

from __future__ import annotations

from dataclasses import dataclass

from rvspec.lang import ir
from rvspec.semantics.reference import Evaluator


@dataclass(frozen=True)
class Status:
    """A mission's status after a prefix of the trace (or before any step)."""

    matched: bool
    alive: bool
    goals: frozenset
    rounds: int


# ------------------------------------------------------------ recursive matcher


def matches(regex: ir.Regex, trace) -> list[bool]:
    """For each step i, whether steps 0..i are in the language of ``regex``."""
    ev = Evaluator(trace)
    ends = _Matcher(ev, len(ev.trace)).ends(regex, 0)
    return [i + 1 in ends for i in range(len(ev.trace))]


def nullable(regex: ir.Regex) -> bool:
    """Whether the empty trace is in the language."""
    return 0 in _Matcher(Evaluator([]), 0).ends(regex, 0)


class _Matcher:
    def __init__(self, ev: Evaluator, length: int):
        self.ev = ev
        self.length = length

    def ends(self, r: ir.Regex, j: int) -> frozenset[int]:
        match r:
            case ir.ReAtom(formula=f):
                return frozenset((j + 1,)) if j < self.length and self.ev.holds(f, j) else frozenset()
            case ir.ReSeq(items=items):
                at = frozenset((j,))
                for item in items:
                    at = frozenset(k for s in at for k in self.ends(item, s))
                return at
            case ir.ReAlt(items=items):
                return frozenset(k for item in items for k in self.ends(item, j))
            case ir.ReOpt(item=item):
                return frozenset((j,)) | self.ends(item, j)
            case ir.ReStar(item=item):
                return self.closure(item, frozenset((j,)))
            case ir.RePlus(item=item):
                return self.closure(item, self.ends(item, j))
        raise TypeError(f"not a regular expression: {type(r).__name__}")

    def closure(self, item: ir.Regex, start: frozenset[int]) -> frozenset[int]:
        """Every end reachable from ``start`` by zero or more matches of ``item``."""
        seen = set(start)
        todo = list(start)
        while todo:
            s = todo.pop()
            for k in self.ends(item, s):
                if k not in seen:
                    seen.add(k)
                    todo.append(k)
        return frozenset(seen)


# ------------------------------------------------------------ derivatives

# Terms of the linearised expression: letters are position numbers.


@dataclass(frozen=True)
class _Eps:
    pass


@dataclass(frozen=True)
class _Sym:
    letter: int


@dataclass(frozen=True)
class _Cat:
    left: object
    right: object


@dataclass(frozen=True)
class _Alt:
    items: tuple


@dataclass(frozen=True)
class _Star:
    item: object


@dataclass(frozen=True)
class _Counted:
    """The outermost repetition: ``current`` is what is left of the iteration
    in progress (None before the first), ``started`` how many have begun."""

    body: object
    current: object | None
    started: int
    at_least_once: bool


EPS = _Eps()


def _cat(left, right):
    return right if left == EPS else _Cat(left, right)


def _nullable(t) -> bool:
    match t:
        case _Eps():
            return True
        case _Sym():
            return False
        case _Cat(left=a, right=b):
            return _nullable(a) and _nullable(b)
        case _Alt(items=xs):
            return any(_nullable(x) for x in xs)
        case _Star():
            return True
        case _Counted(body=body, current=cur, at_least_once=once):
            if cur is None:
                return not once or _nullable(body)
            return _nullable(cur)
    raise TypeError(t)


def _derive(t, letter: int) -> frozenset:
    """Antimirov partial derivatives of ``t`` by ``letter``."""
    match t:
        case _Eps():
            return frozenset()
        case _Sym(letter=x):
            return frozenset((EPS,)) if x == letter else frozenset()
        case _Cat(left=a, right=b):
            out = {_cat(d, b) for d in _derive(a, letter)}
            if _nullable(a):
                out |= _derive(b, letter)
            return frozenset(out)
        case _Alt(items=xs):
            return frozenset(d for x in xs for d in _derive(x, letter))
        case _Star(item=x):
            return frozenset(_cat(d, t) for d in _derive(x, letter))
        case _Counted(body=body, current=cur, started=n, at_least_once=once):
            out = set()
            if cur is not None:
                out |= {_Counted(body, d, n, once) for d in _derive(cur, letter)}
            if cur is None or _nullable(cur):
                out |= {_Counted(body, d, n + 1, once) for d in _derive(body, letter)}
            return frozenset(out)
    raise TypeError(t)


def _rounds(t) -> int:
    """Completed iterations of the outermost repetition along derivative ``t``
    (0 while the trace is still before the repetition)."""
    if isinstance(t, _Counted):
        if t.current is None:
            return t.started
        return t.started - 1 + _nullable(t.current)
    return 0


class _Linearise:
    """ir.Regex -> term, numbering atom occurrences left to right."""

    def __init__(self):
        self.atoms: list[ir.Formula] = []

    def term(self, r: ir.Regex):
        match r:
            case ir.ReAtom(formula=f):
                self.atoms.append(f)
                return _Sym(len(self.atoms) - 1)
            case ir.ReSeq(items=items):
                parts = [self.term(x) for x in items]
                out = parts[-1]
                for p in reversed(parts[:-1]):
                    out = _Cat(p, out)
                return out
            case ir.ReAlt(items=items):
                return _Alt(tuple(self.term(x) for x in items))
            case ir.ReStar(item=x):
                return _Star(self.term(x))
            case ir.RePlus(item=x):
                body = self.term(x)
                return _Cat(body, _Star(body))  # the same letters twice: r+ = r; r*
            case ir.ReOpt(item=x):
                return _Alt((EPS, self.term(x)))
        raise TypeError(f"not a regular expression: {type(r).__name__}")

    def mission(self, r: ir.Regex):
        """The whole mission, its outermost repetition counted."""
        items = _top_items(r)
        last = items[-1]
        if not isinstance(last, (ir.ReStar, ir.RePlus)):
            return self.term(r)
        before = [self.term(x) for x in items[:-1]]
        out = _Counted(self.term(last.item), None, 0, isinstance(last, ir.RePlus))
        for p in reversed(before):
            out = _Cat(p, out)
        return out


def _top_items(r: ir.Regex) -> list[ir.Regex]:
    if isinstance(r, ir.ReSeq):
        return [x for item in r.items for x in _top_items(item)]
    return [r]


def _goal(formula: ir.Formula, goal_predicates):
    if (isinstance(formula, ir.Pred) and formula.name in goal_predicates
            and len(formula.args) == 1 and isinstance(formula.args[0], ir.Value)):
        return formula.args[0].value
    return None


def statuses(regex: ir.Regex, trace, goal_predicates=frozenset()) -> tuple[Status, list[Status]]:
    """The status before the first step and after each step of ``trace``."""
    lin = _Linearise()
    start = lin.mission(regex)
    letters = range(len(lin.atoms))
    goal = [_goal(f, goal_predicates) for f in lin.atoms]
    ev = Evaluator(trace)

    def status(terms, is_start=False) -> Status:
        nexts = {p for p in letters if any(_derive(t, p) for t in terms)}
        return Status(any(_nullable(t) for t in terms), bool(terms) or is_start,
                      frozenset(goal[p] for p in nexts if goal[p] is not None),
                      max((_rounds(t) for t in terms), default=0))

    terms = frozenset((start,))
    initial = status(terms, is_start=True)
    out = []
    for i in range(len(ev.trace)):
        holding = [p for p in letters if ev.holds(lin.atoms[p], i)]
        terms = frozenset(d for t in terms for p in holding for d in _derive(t, p))
        out.append(status(terms))
    return initial, out
