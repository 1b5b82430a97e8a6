"""The intermediate representation: frozen dataclasses that keep source spans.

Spans never take part in equality or hashing, so two occurrences of the same
subformula compare equal wherever they stand; the sharing pass relies on it.

Three families of nodes:
- formulas (Boolean-valued at each step),
- numeric expressions (real-valued at each step),
- regular expressions over formulas (missions).
Nodes named ``Name``, ``Apply`` and ``Ident`` exist only between parsing and
name resolution.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Span:
    """A region of a spec file, 1-based lines and columns, end exclusive."""

    file: str
    line: int
    column: int
    end_line: int
    end_column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


def _span():
    return field(default=None, compare=False, repr=False, kw_only=True)


@dataclass(frozen=True)
class Node:
    span: Span | None = _span()


# ---------------------------------------------------------------- terms


@dataclass(frozen=True)
class Var(Node):
    """A variable bound by a quantifier."""

    name: str


@dataclass(frozen=True)
class Value(Node):
    """A constant: an identifier (kept as its text), a string or an integer."""

    value: str | int


Term = Var | Value


@dataclass(frozen=True)
class Ident(Node):
    """An argument identifier before resolution: a variable or a constant."""

    name: str


# ---------------------------------------------------------------- intervals


@dataclass(frozen=True)
class Interval(Node):
    """Distance bounds ``[lo:hi]`` into the past; ``hi`` None is unbounded.

    ``unit`` is "steps" (integers count steps) or "seconds" (measured with the
    trace's ``time`` field).
    """

    lo: float
    hi: float | None
    unit: str


# ---------------------------------------------------------------- numeric


@dataclass(frozen=True)
class Number(Node):
    value: float


@dataclass(frozen=True)
class NumSignal(Node):
    name: str


@dataclass(frozen=True)
class Arith(Node):
    op: str  # one of + - * /
    left: NumExpr
    right: NumExpr


@dataclass(frozen=True)
class Neg(Node):
    arg: NumExpr


@dataclass(frozen=True)
class Abs(Node):
    arg: NumExpr


NumExpr = Number | NumSignal | Arith | Neg | Abs


# ---------------------------------------------------------------- formulas


@dataclass(frozen=True)
class BoolConst(Node):
    value: bool


@dataclass(frozen=True)
class BoolSignal(Node):
    name: str


@dataclass(frozen=True)
class Pred(Node):
    """A parametric predicate applied to terms: true when the tuple of argument
    values is in the collection the step gives for ``name``."""

    name: str
    args: tuple[Term, ...]


@dataclass(frozen=True)
class Compare(Node):
    op: str  # one of < <= > >= == !=
    left: NumExpr
    right: NumExpr


@dataclass(frozen=True)
class TermCompare(Node):
    """``X == c`` or ``X != Y`` between variables and constants."""

    op: str  # == or !=
    left: Term
    right: Term


@dataclass(frozen=True)
class Not(Node):
    arg: Formula


@dataclass(frozen=True)
class And(Node):
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class Or(Node):
    args: tuple[Formula, ...]


@dataclass(frozen=True)
class Implies(Node):
    left: Formula
    right: Formula


@dataclass(frozen=True)
class Iff(Node):
    left: Formula
    right: Formula


@dataclass(frozen=True)
class Previously(Node):
    arg: Formula


@dataclass(frozen=True)
class Once(Node):
    arg: Formula
    interval: Interval | None = None


@dataclass(frozen=True)
class Historically(Node):
    arg: Formula
    interval: Interval | None = None


@dataclass(frozen=True)
class Since(Node):
    left: Formula
    right: Formula
    interval: Interval | None = None


@dataclass(frozen=True)
class Quantifier(Node):
    """``forall``/``exists`` ``var``; ``domain`` None ranges over every value,
    seen or not yet seen."""

    kind: str  # "forall" or "exists"
    var: str
    domain: tuple[Value, ...] | DomainRef | None
    body: Formula


Formula = (
    BoolConst | BoolSignal | Pred | Compare | TermCompare | Not | And | Or | Implies | Iff | Previously | Once | Historically | Since | Quantifier
)


# ---------------------------------------------------------------- regexes


@dataclass(frozen=True)
class ReAtom(Node):
    """One step of the trace satisfying a formula."""

    formula: Formula


@dataclass(frozen=True)
class ReSeq(Node):
    items: tuple[Regex, ...]


@dataclass(frozen=True)
class ReAlt(Node):
    items: tuple[Regex, ...]


@dataclass(frozen=True)
class ReStar(Node):
    item: Regex


@dataclass(frozen=True)
class RePlus(Node):
    item: Regex


@dataclass(frozen=True)
class ReOpt(Node):
    item: Regex


Regex = ReAtom | ReSeq | ReAlt | ReStar | RePlus | ReOpt

REGEX_NODES = (ReSeq, ReAlt, ReStar, RePlus, ReOpt)


# ---------------------------------------------------------------- unresolved


@dataclass(frozen=True)
class Name(Node):
    """A bare identifier before resolution: definition, signal or variable."""

    name: str


@dataclass(frozen=True)
class DomainRef(Node):
    """A quantifier's ``in NAME`` before resolution."""

    name: str


@dataclass(frozen=True)
class RawCompare(Node):
    """A comparison before resolution decides numeric versus term equality."""

    op: str
    left: Node
    right: Node


@dataclass(frozen=True)
class Apply(Node):
    """``name(args)`` before resolution: definition call or predicate."""

    name: str
    args: tuple[Ident | Value, ...]


# ---------------------------------------------------------------- spec items


@dataclass(frozen=True)
class Definition(Node):
    """``def name(params) = body``: inlined where used, parameters replaced by
    the call's arguments (constants or variables)."""

    name: str
    params: tuple[str, ...]
    body: Node


@dataclass(frozen=True)
class PropertyDecl(Node):
    name: str
    body: Node


@dataclass(frozen=True)
class MissionDecl(Node):
    name: str
    body: Node


@dataclass(frozen=True)
class DomainDecl(Node):
    name: str
    values: tuple[Value, ...]


@dataclass(frozen=True)
class GoalDecl(Node):
    predicates: tuple[str, ...]


@dataclass(frozen=True)
class InputDecl(Node):
    """``input name: number``, ``input name: bool`` or ``input name(d1, ..)``:
    ``kind`` is "bool", "number" or "predicate"; ``arg_types`` names a domain
    (or "any") per predicate argument."""

    name: str
    kind: str
    arg_types: tuple[str, ...] = ()


@dataclass(frozen=True)
class SpecFile(Node):
    """A parsed spec file: its items in source order."""

    path: str
    items: tuple[Node, ...]


# ---------------------------------------------------------------- resolved


@dataclass(frozen=True)
class Property(Node):
    name: str
    formula: Formula


@dataclass(frozen=True)
class Mission(Node):
    name: str
    regex: Regex


@dataclass(frozen=True)
class Spec(Node):
    """A resolved, checked spec: what code generation consumes."""

    path: str
    properties: tuple[Property, ...]
    missions: tuple[Mission, ...]
    goal_predicates: frozenset[str] = frozenset()
    # The declared inputs (None: the spec declares none and any name is an
    # input) and the values of the domains that type predicate arguments.
    declared: tuple[InputDecl, ...] | None = None
    domains: tuple[tuple[str, tuple[str | int, ...]], ...] = ()


def children(node: Node) -> tuple[Node, ...]:
    """The direct sub-nodes of a formula, numeric expression or regex."""
    match node:
        case Not(arg=a) | Previously(arg=a) | Neg(arg=a) | Abs(arg=a):
            return (a,)
        case Once(arg=a) | Historically(arg=a):
            return (a,)
        case And(args=xs) | Or(args=xs):
            return xs
        case Implies(left=l, right=r) | Iff(left=l, right=r) | Since(left=l, right=r):
            return (l, r)
        case Compare(left=l, right=r) | Arith(left=l, right=r):
            return (l, r)
        case Quantifier(body=b):
            return (b,)
        case ReAtom(formula=f):
            return (f,)
        case ReSeq(items=xs) | ReAlt(items=xs):
            return xs
        case ReStar(item=x) | RePlus(item=x) | ReOpt(item=x):
            return (x,)
    return ()
