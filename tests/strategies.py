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
