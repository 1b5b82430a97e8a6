"""Hypothesis strategies for rvspec spec text and traces, shared by the tests.

Formulas are produced as *text in the spec language*, so that every test goes
through the parser, the builder, resolution and the passes exactly as a user's
spec does. The pieces compose: build leaf strategies for the atoms you want
(``bool_atoms``, ``pred_atoms``, ``comparisons`` or any strategy of formula
text, e.g. atoms mentioning quantified variables), join them with
``st.one_of``, and hand them to ``formula_text``::

    leaves = st.one_of(bool_atoms(["p", "q"]), pred_atoms({"at": 1}, ["a", "b"]))
    spec = spec_text(formula_text(leaves, seconds=False))

A ``Signature`` says what a trace must carry for those atoms; ``traces`` and
``batch_futures`` draw traces for it. Times increase strictly by multiples of
0.25 so that interval bounds like ``0.5s`` are hit exactly (quarters add up
exactly in binary floating point).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from hypothesis import strategies as st

# ---------------------------------------------------------------- spellings

NOT = ("not ", "!")
AND = (" and ", " && ")
OR = (" or ", " || ")
IMPLIES = (" implies ", " -> ")
IFF = (" iff ", " <-> ")
PREVIOUSLY = ("previously ", "pre ", "@")
HISTORICALLY = ("historically", "always")
CMP = ("<", "<=", ">", ">=", "==", "!=")


def _pick(options):
    return st.sampled_from(options)


def _quote(s: str) -> str:
    """A spec-language string literal for ``s`` (double quotes, escaped)."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def constant_text(value) -> str:
    """How a constant is written as a predicate argument: identifiers bare,
    integers as digits, anything else as a string literal."""
    if isinstance(value, int):
        return str(value)
    if value.isidentifier() and value not in _RESERVED:
        return value
    return _quote(value)


_RESERVED = {"forall", "exists", "not", "previously", "pre", "once", "historically",
             "always", "never", "since", "and", "or", "implies", "iff", "true", "false",
             "abs", "in", "def", "property", "mission", "domain", "goal", "s", "ms"}


# ---------------------------------------------------------------- leaves


def bool_atoms(signals) -> st.SearchStrategy[str]:
    """Boolean signals, and now and then a constant."""
    signals = list(signals)
    base = st.sampled_from(signals) if signals else st.nothing()
    return st.one_of(base, base, base, _pick(("true", "false")))


def pred_atoms(preds: dict[str, int], constants) -> st.SearchStrategy[str]:
    """``name(c1, ..., ck)`` for each predicate name -> arity, over ``constants``
    (Python values: str or int), written with ``constant_text``."""
    constants = list(constants)

    @st.composite
    def one(draw):
        name = draw(st.sampled_from(sorted(preds)))
        args = [constant_text(draw(st.sampled_from(constants))) for _ in range(preds[name])]
        return f"{name}({', '.join(args)})"

    return one()


def numbers_text() -> st.SearchStrategy[str]:
    """Numeric literals in their different spellings (all exact in binary)."""
    return st.one_of(
        st.integers(0, 5).map(str),
        st.sampled_from(["0.5", "1.5", "2.25", ".5", "1e0", "2.5E0", "0.0"]),
    )


def num_expr_text(num_signals, max_leaves: int = 4) -> st.SearchStrategy[str]:
    """Arithmetic over numeric signals and literals: + - * /, unary minus,
    abs(), parentheses. Division is only by non-zero literals, so neither the
    reference nor the monitor ever divides by zero."""
    signals = list(num_signals)
    leaf = st.one_of(st.sampled_from(signals), st.sampled_from(signals), numbers_text())

    def extend(inner):
        return st.one_of(
            st.tuples(inner, _pick(("+", "-", "*")), inner).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
            st.tuples(inner, _pick(("2", "0.5", "4", "-2"))).map(lambda t: f"({t[0]} / {t[1]})"),
            inner.map(lambda a: f"-{a}" if not a.startswith("-") else f"-({a})"),
            inner.map(lambda a: f"abs({a})"),
        )

    return st.recursive(leaf, extend, max_leaves=max_leaves)


def comparisons(num_signals, max_leaves: int = 3) -> st.SearchStrategy[str]:
    """A comparison, sometimes chained (``1 < x <= 3``)."""
    e = num_expr_text(num_signals, max_leaves)
    single = st.tuples(e, _pick(CMP), e).map(lambda t: f"{t[0]} {t[1]} {t[2]}")
    chained = st.tuples(e, _pick(CMP), e, _pick(CMP), e).map(
        lambda t: f"{t[0]} {t[1]} {t[2]} {t[3]} {t[4]}")
    return st.one_of(single, single, chained)


# ---------------------------------------------------------------- intervals


def step_interval(max_bound: int = 4, open_ok: bool = True) -> st.SearchStrategy[str]:
    """``[a:b]`` or ``[a:]`` (if ``open_ok``) counting steps, a <= b."""
    @st.composite
    def one(draw):
        lo = draw(st.integers(0, max_bound))
        if open_ok and draw(st.booleans()) and draw(st.booleans()):
            return f"[{lo}:]"
        hi = draw(st.integers(lo, max_bound + 1))
        return f"[{lo}:{hi}]"
    return one()


def time_interval() -> st.SearchStrategy[str]:
    """``[a s:b s]`` (or ms, or open ``[a s:]``) measuring the trace's time."""
    quarters = st.integers(0, 8)

    def unit(q: int) -> str:
        return f"{q * 250}ms" if q % 2 else (f"{q / 4:g}s")

    @st.composite
    def one(draw):
        lo = draw(quarters)
        if draw(st.booleans()) and draw(st.booleans()):
            return f"[{unit(lo)}:]"
        hi = draw(st.integers(lo, 9))
        return f"[{unit(lo)}:{unit(hi)}]"
    return one()


# ---------------------------------------------------------------- formulas


def formula_text(leaves: st.SearchStrategy[str], steps: bool = True, seconds: bool = True,
                 max_leaves: int = 8, unbounded: bool = True,
                 extra=None, previously: bool = True,
                 open_intervals: bool = True) -> st.SearchStrategy[str]:
    """Random formula text over ``leaves`` with every Boolean and temporal
    operator in every spelling. Composite subformulas are parenthesised, so
    the structure is the one drawn (precedence is tested separately).

    ``steps``/``seconds`` allow bounded operators with step/time intervals;
    ``unbounded`` allows the interval-free temporal operators, ``previously``
    the previous-step operator, ``open_intervals`` intervals ``[a:]``
    (these switches carve out fragments for peer tools). ``extra`` is an
    optional function from the inner strategy to more constructors (the lead's
    quantifiers, for instance), so that callers can add operators."""
    intervals = []
    if steps:
        intervals.append(step_interval(open_ok=open_intervals))
    if seconds:
        intervals.append(time_interval())
    ivl = st.one_of(*intervals) if intervals else None

    def p(s: str) -> str:
        return f"({s})"

    def extend(inner):
        options = [
            st.tuples(_pick(NOT), inner).map(lambda t: t[0] + p(t[1])),
            st.tuples(inner, _pick(AND), inner).map(lambda t: p(t[0]) + t[1] + p(t[2])),
            st.tuples(inner, _pick(OR), inner).map(lambda t: p(t[0]) + t[1] + p(t[2])),
            st.tuples(inner, _pick(IMPLIES), inner).map(lambda t: p(t[0]) + t[1] + p(t[2])),
            st.tuples(inner, _pick(IFF), inner).map(lambda t: p(t[0]) + t[1] + p(t[2])),
        ]
        if previously:
            options.append(st.tuples(_pick(PREVIOUSLY), inner).map(lambda t: t[0] + p(t[1])))
        if unbounded:
            options += [
                inner.map(lambda a: "once " + p(a)),
                st.tuples(_pick(HISTORICALLY), inner).map(lambda t: t[0] + " " + p(t[1])),
                inner.map(lambda a: "never " + p(a)),
                st.tuples(inner, inner).map(lambda t: p(t[0]) + " since " + p(t[1])),
            ]
        if ivl is not None:
            options += [
                st.tuples(ivl, inner).map(lambda t: f"once{t[0]} " + p(t[1])),
                st.tuples(_pick(HISTORICALLY), ivl, inner).map(
                    lambda t: f"{t[0]}{t[1]} " + p(t[2])),
                st.tuples(ivl, inner).map(lambda t: f"never{t[0]} " + p(t[1])),
                st.tuples(inner, ivl, inner).map(
                    lambda t: p(t[0]) + f" since{t[1]} " + p(t[2])),
            ]
        if extra is not None:
            options += list(extra(inner))
        return st.one_of(*options)

    return st.recursive(leaves, extend, max_leaves=max_leaves)


@st.composite
def spec_text(draw, formulas: st.SearchStrategy[str], max_properties: int = 3,
              prelude: str = "") -> str:
    """A spec: ``prelude`` (definitions, domains) then properties P0, P1, ...
    Several properties in one spec exercise subformula sharing."""
    n = draw(st.integers(1, max_properties))
    body = "\n".join(f"property P{i} = {draw(formulas)}" for i in range(n))
    return (prelude + "\n" if prelude else "") + body + "\n"


# ---------------------------------------------------------------- traces


@dataclass(frozen=True)
class Signature:
    """What the steps of a trace carry: Boolean signals, numeric signals and
    predicates (name -> (arity, the argument values to draw from))."""

    booleans: tuple[str, ...] = ()
    numbers: tuple[str, ...] = ()
    predicates: dict[str, tuple[int, tuple]] = field(default_factory=dict)
    time: bool = True

    def pred_values(self, name: str) -> list:
        arity, values = self.predicates[name]
        if arity == 1:
            return list(values)
        import itertools
        return list(itertools.product(values, repeat=arity))


# Numbers drawn for numeric signals: halves, so that == and boundaries happen.
NUMBER_VALUES = [x / 2 for x in range(-8, 9)]


@st.composite
def states(draw, sig: Signature) -> dict:
    """One step's state (without time)."""
    s: dict = {}
    for b in sig.booleans:
        s[b] = draw(st.booleans())
    for x in sig.numbers:
        s[x] = draw(st.sampled_from(NUMBER_VALUES))
    for name in sig.predicates:
        vals = sig.pred_values(name)
        s[name] = frozenset(v for v in vals if draw(st.integers(0, 2)) == 0)
    return s


def time_steps() -> st.SearchStrategy[float]:
    return st.sampled_from([0.25, 0.25, 0.5, 0.5, 0.75, 1.0, 1.5, 2.0])


@st.composite
def traces(draw, sig: Signature, min_size: int = 1, max_size: int = 12,
           start: float | None = None) -> list[dict]:
    """A trace: a list of states with strictly increasing ``time`` (when
    ``sig.time``), starting at ``start`` or a random quarter."""
    n = draw(st.integers(min_size, max_size))
    out = [draw(states(sig)) for _ in range(n)]
    if sig.time:
        t = draw(st.integers(0, 8)) / 4 if start is None else start
        for s in out:
            s["time"] = t
            t += draw(time_steps())
    return out


@st.composite
def batch_futures(draw, sig: Signature, after_time: float | None, max_n: int = 4,
                  max_t: int = 7):
    """N futures of T steps: (list of N traces, the batch ``inputs`` dict,
    the ``time`` array or None). Times start after ``after_time``."""
    n = draw(st.integers(1, max_n))
    t = draw(st.integers(1, max_t))
    futures = []
    for _ in range(n):
        start = None if after_time is None else after_time + draw(time_steps())
        futures.append(draw(traces(sig, t, t, start=start)))
    return (futures,) + futures_to_batch(futures, sig)


@st.composite
def prefix_and_futures(draw, sig: Signature | None = None):
    """A trace prefix of ``sig`` (DEFAULT_SIGNATURE if None) and candidate futures after it:
    (prefix, futures, the futures as batch inputs, their time array or None)."""
    sig = DEFAULT_SIGNATURE if sig is None else sig
    prefix = draw(traces(sig, min_size=0, max_size=6))
    last = prefix[-1]["time"] if prefix else None
    futures, inputs, time = draw(batch_futures(sig, last))
    return prefix, futures, inputs, time


def futures_to_batch(futures: list[list[dict]], sig: Signature):
    """The ``batch`` arguments equivalent to a list of equally long traces."""
    inputs: dict = {}
    for b in sig.booleans:
        inputs[b] = np.array([[s[b] for s in f] for f in futures], dtype=bool)
    for x in sig.numbers:
        inputs[x] = np.array([[s[x] for s in f] for f in futures], dtype=float)
    for name in sig.predicates:
        inputs[name] = {v: np.array([[v in s[name] for s in f] for f in futures], dtype=bool)
                        for v in sig.pred_values(name)}
    time = None
    if sig.time:
        time = np.array([[s["time"] for s in f] for f in futures], dtype=float)
    return inputs, time


# ---------------------------------------------------------------- the default language


#: The signature the default formulas below read.
DEFAULT_SIGNATURE = Signature(
    booleans=("p", "q", "r"),
    numbers=("x", "y"),
    predicates={"at": (1, ("a", "b", 3, "two words")), "link": (2, ("a", 3))},
)


def default_leaves(sig: Signature = DEFAULT_SIGNATURE) -> st.SearchStrategy[str]:
    """Every kind of atom of ``sig``: signals, predicates over its constants,
    numeric comparisons with arithmetic."""
    parts = [bool_atoms(sig.booleans)]
    if sig.predicates:
        for name, (arity, values) in sig.predicates.items():
            parts.append(pred_atoms({name: arity}, values))
    if sig.numbers:
        parts.append(comparisons(sig.numbers))
    return st.one_of(*parts)


def default_specs(sig: Signature = DEFAULT_SIGNATURE, max_leaves: int = 8,
                  **kw) -> st.SearchStrategy[str]:
    return spec_text(formula_text(default_leaves(sig), max_leaves=max_leaves, **kw))


# ---------------------------------------------------------------- first order

#: What the first-order formulas below read: a signal, predicates of one to
#: three arguments over the values a, b, c (c is also the spec's constant).
FO_SIGNATURE = Signature(
    booleans=("s",),
    predicates={"p": (1, ("a", "b", "c")), "q": (2, ("a", "b", "c")),
                "r": (3, ("a", "b", "c"))},
)
FO_VARIABLES = ("X", "Y", "Z", "W")
FO_CONSTANTS = ("c",)


@st.composite
def fo_atom(draw, bound: tuple[str, ...]) -> str:
    """An atom over the bound variables and constants: a predicate of 1-3
    arguments mentioning some of them (often not all), ``==``/``!=``, or the
    signal."""
    terms = list(bound) + list(FO_CONSTANTS)
    kind = draw(st.integers(0, 9))
    if kind == 0:
        return "s"
    if kind == 1 and bound:
        return (f"{draw(st.sampled_from(bound))} {draw(_pick(('==', '!=')))} "
                f"{draw(st.sampled_from(terms))}")
    name = draw(st.sampled_from(sorted(FO_SIGNATURE.predicates)))
    arity = FO_SIGNATURE.predicates[name][0]
    args = [draw(st.sampled_from(terms)) for _ in range(arity)]
    return f"{name}({', '.join(args)})"


def _fo_interval(draw, seconds: bool) -> str:
    if seconds and draw(st.integers(0, 3)) == 0:
        return draw(time_interval())
    lo = draw(st.integers(0, 2))
    return f"[{lo}:]" if draw(st.integers(0, 4)) == 0 else f"[{lo}:{lo + draw(st.integers(0, 2))}]"


_FO_PLAIN_UNARY = {0: "not ({})", 4: "previously ({})", 5: "once ({})", 6: "historically ({})"}


@st.composite
def fo_plain(draw, bound: tuple[str, ...], depth: int = 0, seconds: bool = True,
             bounded: bool = True) -> str:
    """A quantifier-free formula over ``fo_atom``s with every temporal
    operator, bounded (unless not ``bounded``) and not."""
    if depth >= 2 or draw(st.integers(0, 5)) < 1 + 3 * depth:
        return draw(fo_atom(bound))
    sub = fo_plain(bound, depth + 1, seconds, bounded)
    kinds = [0, 1, 1, 2, 2, 3, 4, 5, 6, 7] + ([8, 8, 9, 10, 11, 11] if bounded else [])
    kind = draw(st.sampled_from(kinds))
    if kind in _FO_PLAIN_UNARY:
        return _FO_PLAIN_UNARY[kind].format(draw(sub))
    if kind <= 3:
        op = (draw(_pick((" and ", " or "))), " implies ", " iff ")[kind - 1]
        return f"({draw(sub)}){op}({draw(sub)})"
    if kind == 7:
        return f"({draw(sub)}) since ({draw(sub)})"
    if kind in (8, 9):
        interval = _fo_interval(draw, seconds)  # drawn before the operand
        return f"{('once', 'historically')[kind - 8]}{interval} ({draw(sub)})"
    return f"({draw(sub)}) since{_fo_interval(draw, seconds)} ({draw(sub)})"


@st.composite
def fo_wrap(draw, inner: str, bound: tuple[str, ...], seconds: bool) -> str:
    """``inner`` (a quantified formula) as it is (often), under a random
    operator, or beside a sibling formula over the enclosing variables."""
    if draw(st.integers(0, 2)) == 0:
        return inner
    kind = draw(st.integers(0, 8))
    sib = fo_plain(bound, 1, seconds)
    if kind < 3:  # not, previously, once
        return _FO_PLAIN_UNARY[(0, 4, 5)[kind]].format(inner)
    if kind in (3, 4):
        interval = _fo_interval(draw, seconds)
        return f"{('once', 'historically')[kind - 3]}{interval} ({inner})"
    if kind == 5:
        left = draw(sib)
        return f"({left}) since{_fo_interval(draw, seconds)} ({inner})"
    if kind == 6:
        return f"({inner}) since ({draw(sib)})"
    op = (" and ", " or ", " implies ", " iff ")[draw(st.integers(0, 3))]
    return f"({draw(sib)}){op}({inner})" if draw(st.booleans()) else f"({inner}){op}({draw(sib)})"


@st.composite
def fo_nested(draw, min_quantifiers: int = 2, max_quantifiers: int = 4,
              seconds: bool = True) -> str:
    """A formula with a chain of 2-4 nested quantifiers (over every value or
    over a finite domain, forall or exists), each under, above or beside
    temporal and Boolean operators, with atoms that mention only some of the
    bound variables."""
    k = draw(st.integers(min_quantifiers, max_quantifiers))
    variables = FO_VARIABLES[:k]

    def level(i: int) -> str:
        bound = variables[:i]
        if i == k:
            return draw(fo_plain(bound, 0, seconds))
        q = draw(_pick(("forall", "exists")))
        # {a, d}: d occurs in no trace, so a domain value stays unseen for ever
        domain = draw(st.sampled_from(["", "", "", "", "", " in {a, c}", " in {b}",
                                       " in {a, d}"]))
        body = level(i + 1)
        return draw(fo_wrap(f"{q} {variables[i]}{domain}. ({body})", bound, seconds))

    return level(0)


@st.composite
def fo_traces(draw, min_size: int = 1, max_size: int = 8, time: bool = True,
              repeat: bool = False) -> list[dict]:
    """Sparse event traces for ``FO_SIGNATURE``: most steps carry no event
    (or only one), and the signal changes rarely, so that bindings sit at
    fixed points and the monitor's skipping is exercised. With ``repeat``, a
    step often carries the previous step's events again (a value first seen
    under a nested quantifier's history: the cases ``_rebind`` is for)."""
    n = draw(st.integers(min_size, max_size))
    out = []
    values = ("a", "b", "c")
    signal = draw(st.booleans())
    quiet = draw(st.sampled_from([0.3, 0.6, 0.8]))  # the share of steps with no events
    for _ in range(n):
        if draw(st.integers(0, 9)) == 0:
            signal = not signal
        step: dict = {"s": signal}
        if repeat and out and draw(st.integers(0, 2)) == 0:
            step.update({k: v for k, v in out[-1].items() if k != "s"})
        elif draw(st.floats(0, 1)) >= quiet:
            for name, (arity, _) in FO_SIGNATURE.predicates.items():
                one = (st.sampled_from(values) if arity == 1
                       else st.tuples(*[st.sampled_from(values)] * arity))
                size = draw(st.sampled_from([0, 0, 1, 1, 2]))
                step[name] = set(draw(st.lists(one, max_size=size, min_size=size)))
        out.append(step)
    if time:
        t = draw(st.integers(0, 8)) / 4
        for s in out:
            s["time"] = t
            t += draw(time_steps())
    return out


def _fo_guard(draw) -> tuple[str, str]:
    """The outer quantifier of the guarded shapes and its guard: atoms of X."""
    top = draw(_pick(("forall", "exists")))
    guard_atoms = ["p(X)", "q(X, c)", "q(c, X)", "q(X, X)", "r(X, a, X)"]
    guard = " and ".join(draw(st.lists(st.sampled_from(guard_atoms), min_size=1, max_size=2)))
    return top, guard


def _fo_guarded_text(top: str, guard: str, rest: str) -> str:
    """``A -> R`` under forall, ``A and R`` under exists."""
    if top == "forall":
        return f"forall X. ({guard}) implies ({rest})"
    return f"exists X. ({guard}) and ({rest})"


@st.composite
def fo_guarded(draw) -> str:
    """The shape of DejaVu's FILE property, ``forall X. close(X) -> exists Y.
    ...``: a quantifier whose body is decided by atoms of its variable when no
    event mentions it (``A -> R`` under forall, ``A and R`` under exists),
    with 1-2 quantifiers nested in ``R`` over unbounded temporal formulas.
    These reach the monitor's lazy path (``first_order.lazy_ok``) often, and
    its fallbacks (a comparison, a temporal node of the outer scope) now and
    then."""
    top, guard = _fo_guard(draw)
    parts = []
    for y in ("Y", "Z")[:draw(st.integers(1, 2))]:
        q = draw(_pick(("forall", "exists")))
        if draw(st.booleans()):
            body = draw(fo_plain(("X", y), 0, seconds=False, bounded=False))
        else:  # one temporal operator over atoms with and without X: the FILE body's shape
            atoms = [f"q(X, {y})", f"q({y}, X)", f"r(X, {y}, c)", f"p({y})", f"q({y}, c)", "s"]
            a, b = (draw(st.sampled_from(atoms)) for _ in range(2))
            body = draw(st.sampled_from([f"previously ({a} or {b})", f"once ({a} and not {b})",
                                         f"(not {a}) since ({b})", f"historically ({a} or {b})",
                                         f"previously ((not {a}) since {b})"]))
        parts.append(f"{q} {y}. ({body})")
    if draw(st.integers(0, 2)) == 0:
        parts.append(draw(fo_atom(("X",))))
    rest = draw(_pick((" and ", " or "))).join(f"({x})" for x in parts)
    return _fo_guarded_text(top, guard, rest)


#: The text of the unary Boolean and unbounded past operators, by the names
#: the formula generators draw.
UNARY_TEXT = {"not": "not ({})", "pre": "previously ({})", "once": "once ({})",
              "hist": "historically ({})"}


@st.composite
def _fo_unbounded(draw, atoms: list[str], depth: int = 0) -> str:
    """A formula over ``atoms`` with Boolean and unbounded past operators."""
    if depth >= 3 or draw(st.integers(0, 2)) == 0:
        return draw(st.sampled_from(atoms))
    kind = draw(st.sampled_from(["not", "and", "or", "pre", "once", "hist", "since"]))
    a = draw(_fo_unbounded(atoms, depth + 1))
    if kind in UNARY_TEXT:
        return UNARY_TEXT[kind].format(a)
    b = draw(_fo_unbounded(atoms, depth + 1))
    return f"({a}) {kind} ({b})"


@st.composite
def fo_fast(draw) -> str:
    """Formulas in the generated fast path's fragment (``first_order.fast_ok``):
    a quantifier guarded by atoms of its variable (``A -> R`` under forall,
    ``A and R`` under exists) whose ``R`` holds 1-2 nested quantifiers over
    Boolean and unbounded past formulas of atoms that all mention the outer
    variable, read next to atoms of the outer variable alone and the signal
    (the nested quantifiers' context, and the outer one's)."""
    top, guard = _fo_guard(draw)
    parts = []
    for y in ("Y", "Z")[:draw(st.integers(1, 2))]:
        q = draw(_pick(("forall", "exists")))
        atoms = [f"q(X, {y})", f"q({y}, X)", f"r(X, {y}, c)", f"r({y}, X, {y})", f"r(X, {y}, X)",
                 "p(X)", "s"]
        parts.append(f"{q} {y}. ({draw(_fo_unbounded(atoms))})")
    if draw(st.integers(0, 2)) == 0:
        parts.append(draw(st.sampled_from(["p(X)", "s", "q(X, b)"])))
    rest = draw(_pick((" and ", " or "))).join(f"({x})" for x in parts)
    return _fo_guarded_text(top, guard, rest)


@st.composite
def fo_formula(draw, bound: tuple[str, ...] = (), depth: int = 0):
    """Formula text over p/1, q/1, r/2, signal s, the variables in ``bound``
    and the constant c."""
    terms = list(bound) + ["c"]
    names = ["X", "Y", "Z"]
    leaf_choices = ["s"]
    leaf = st.one_of(
        st.sampled_from(["p", "q"]).flatmap(
            lambda n: st.sampled_from(terms).map(lambda t: f"{n}({t})")),
        st.tuples(st.sampled_from(terms), st.sampled_from(terms)).map(
            lambda t: f"r({t[0]}, {t[1]})"),
        st.sampled_from(leaf_choices),
    )
    if bound:
        leaf = st.one_of(leaf, st.tuples(st.sampled_from(bound), st.sampled_from(["==", "!="]),
                                         st.sampled_from(terms)).map(
            lambda t: f"{t[0]} {t[1]} {t[2]}"))
    if depth >= 4 or draw(st.integers(0, 3)) == 0:
        return draw(leaf)
    kind = draw(st.sampled_from(["not", "and", "or", "implies", "pre", "once", "hist", "since",
                                 "once_b", "quant", "quant", "quant"]))
    sub = fo_formula(bound, depth + 1)
    if kind in UNARY_TEXT:
        return UNARY_TEXT[kind].format(draw(sub))
    if kind in ("and", "or", "implies"):
        return f"({draw(sub)}) {kind} ({draw(sub)})"
    if kind == "since":
        return f"({draw(sub)}) since ({draw(sub)})"
    if kind == "once_b":
        lo = draw(st.integers(0, 2))
        return f"once[{lo}:{lo + draw(st.integers(0, 2))}] ({draw(sub)})"
    free = [n for n in names if n not in bound]
    if not free:
        return draw(leaf)
    var = draw(st.sampled_from(free))
    q = draw(st.sampled_from(["forall", "exists"]))
    domain = draw(st.sampled_from(["", "", "", " in {a, c}", " in {b, d}"]))
    return f"{q} {var}{domain}. ({draw(fo_formula(bound + (var,), depth + 1))})"
