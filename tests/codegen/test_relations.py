"""Closed quantifiers evaluated as relations (``first_order.rel_plan``, the
runtime's ``_RelQuant``): the generated step against the interpreted one, the
binding-by-binding runtime with nothing skipped (``_Quant.exhaustive``) and the
reference semantics, at every step, with witnesses, on formulas with three
and four nested quantifiers of DejaVu's shapes (guards, ``previously once`` of
joins, ``exists`` of ``historically (A -> B)`` pairs, negations and exists
under forall) and random sparse traces."""

from __future__ import annotations

import re

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from strategies import fo_traces

from rvspec.codegen.compile import analyse, compile_source, load_source
from rvspec.semantics.reference import evaluate

VARS = ("X", "Y", "Z", "W")


def _module(text: str, **switches):
    module = load_source(compile_source(text, "rel.rv"))
    for name, value in switches.items():
        cls, attr = name.split("__")
        target = getattr(module, cls, None)
        if target is not None:
            setattr(target, attr, value)
    return module


def relational(text: str) -> bool:
    """Whether the property's quantifier is a ``_RelQuant`` (generated)."""
    mon = _module(text).Monitor()
    return any(type(getattr(mon, s)).__name__.startswith("_QR")
               for s in mon.__slots__ if s.startswith("_s"))


@st.composite
def atom(draw, names) -> str:
    name = draw(st.sampled_from(["p", "q", "q", "r"]))
    arity = {"p": 1, "q": 2, "r": 3}[name]
    terms = list(names) + (["c"] if draw(st.integers(0, 5)) == 0 else [])
    return f"{name}({', '.join(draw(st.sampled_from(terms)) for _ in range(arity))})"


@st.composite
def past(draw, names, depth=0) -> str:
    """Boolean and unbounded past formulas over atoms of ``names``."""
    if depth >= 2 or draw(st.integers(0, 2)) == 0:
        return draw(atom(names)) if draw(st.integers(0, 9)) else "s"
    a = draw(past(names, depth + 1))
    kind = draw(st.sampled_from(["not", "and", "or", "pre", "once", "hist", "since", "held"]))
    if kind == "not":
        return f"not ({a})"
    if kind in ("pre", "once", "hist"):
        return {"pre": "previously", "once": "once", "hist": "historically"}[kind] + f" ({a})"
    if kind == "held":  # DejaVu's holds(t, l): not released since acquired
        b = draw(atom(names))
        return f"(not {b}) since ({a})"
    b = draw(past(names, depth + 1))
    return f"({a}) {kind} ({b})"


@st.composite
def fo_relational(draw) -> str:
    """A closed formula: 3-4 quantifiers (mostly forall) over a body of
    DejaVu's shapes."""
    k = draw(st.integers(3, 4))
    names = list(draw(st.permutations(VARS)))[:k]
    outer, inner = names[:k - 1], names[k - 1]
    shape = draw(st.integers(0, 4))
    guard = " and ".join(draw(st.lists(past(outer + [inner]), min_size=1, max_size=2)))
    if shape == 0:  # deadlocks: a guard -> not previously once (join)
        body = f"({guard}) -> not previously once (({draw(past(names))}) and " \
               f"{draw(atom(names))})"
    elif shape == 1:  # data races: a guard -> exists v. historically (A -> B) and ...
        a1, b1 = draw(atom(outer)), draw(atom(outer[:1] + [inner]))
        a2, b2 = draw(atom(outer)), draw(atom(outer[1:] + [inner]))
        rest = f"exists {inner}. (historically ({a1} -> {b1}) and historically ({a2} -> {b2}))"
        body = f"({draw(past(outer))}) -> ({rest})"
        names = outer  # the inner variable is bound by its exists
    elif shape == 2:  # unsafe iterator: not (event and once (... and once ...))
        body = f"not ({draw(atom(names))} and once ({draw(atom(names))} and once " \
               f"({draw(past(names))})))"
    elif shape == 3:  # guarded historically read directly
        body = f"({guard}) -> historically ({draw(atom(names))} -> {draw(atom(names))})"
    else:
        body = f"({guard}) -> ({draw(past(names))})"
    quants = [draw(st.sampled_from(["forall", "forall", "forall", "exists"])) for _ in names]
    text = body
    for q, v in reversed(list(zip(quants, names, strict=True))):
        text = f"{q} {v}. ({text})"
    return text


def _steps(module, trace, copy_at, suffix):
    mon = module.Monitor()
    out, other = [], None
    for i, step in enumerate(trace):
        if i == copy_at:
            other = mon.copy()
        out.append((mon.step(step)["P"], mon.witness("P")))
    if other is not None:
        out.append([(other.step(s)["P"], other.witness("P")) for s in suffix])
    return out


@settings(max_examples=max(20, settings.default.max_examples // 2), deadline=None)
@given(fo_relational(), fo_traces(max_size=10, time=False), st.integers(0, 10),
       fo_traces(max_size=4, time=False))
def test_relations_match_reference_exhaustive_and_interpreted(formula, trace, copy_at,
                                                              suffix):
    text = f"property P = {formula}\n"
    assume(relational(text))
    (prop,) = analyse(text, "rel.rv").properties
    got = _steps(_module(text), trace, copy_at, suffix)
    assert [v for v, _ in got[:len(trace)]] == evaluate(prop.formula, trace), text
    if copy_at < len(trace):
        branch = trace[:copy_at] + suffix
        assert [v for v, _ in got[-1]] == evaluate(prop.formula, branch)[copy_at:], text
    # the interpreted step (the plan read node by node) takes the same steps
    assert _steps(_module(text, _RelQuant__generated=False), trace, copy_at, suffix) == got
    # the binding-by-binding runtime, nothing skipped: the same verdicts; with its
    # skipping on, the same witnesses
    slow = _steps(_module(text, _Quant__exhaustive=True), trace, copy_at, suffix)
    assert [v for v, _ in slow[:len(trace)]] == [v for v, _ in got[:len(trace)]], text
    generic = _steps(_module(text, _RelQuant__enabled=False), trace, copy_at, suffix)
    assert generic == got, text


def test_generator_reaches_every_node_kind():
    """The formulas above reach joins, unions, projections, the temporal
    nodes, guarded historically, pointwise filters, joins kept by their once
    alone and the once of an atom and a growing node (``RelStepWriter``'s
    ``fused`` and ``seminaive``)."""
    from hypothesis import find

    kinds = set()

    def plan_kinds(formula):
        text = f"property P = {formula}\n"
        source = compile_source(text, "rel.rv")
        if "_qrel0 = " in source:
            line = source.split("_qrel0 = ", 1)[1].split("\n", 1)[0]
            kinds.update(node[0] for node in eval(line)[0])  # noqa: S307 - our own repr
            if "read by node" in source:
                kinds.add("fused")
            if re.search(r"\n    dicts = \(\d", source):
                kinds.add("seminaive")
        return {"join", "count", "once", "prev", "since", "ghist", "pw", "hist", "fused",
                "seminaive"} <= kinds

    find(fo_relational(), plan_kinds,
         settings=settings(max_examples=3000, database=None, deadline=None))


DEJAVU_SHAPES = [
    ("forall t1. forall t2. forall l1. forall l2. (previously ((not rel(t1, l1)) since "
     "acq(t1, l1)) and acq(t1, l2)) -> not previously once (previously ((not rel(t2, l2)) "
     "since acq(t2, l2)) and acq(t2, l1))"),
    ("forall t1. forall t2. forall x. (once (read(t1, x) or write(t1, x)) and once write(t2, x))"
     " -> exists l. (historically ((read(t1, x) or write(t1, x)) -> ((not rel(t1, l)) since "
     "acq(t1, l))) and historically ((read(t2, x) or write(t2, x)) -> ((not rel(t2, l)) since "
     "acq(t2, l))))"),
    ("forall m. forall c. forall i. not (next(i) and once (update(m) and once (iterator(c, i) "
     "and once create(m, c))))"),
]


@pytest.mark.parametrize("formula", DEJAVU_SHAPES)
def test_dejavu_shapes_are_relations(formula):
    assert relational(f"property P = {formula}\n")


def test_a_data_race_is_found_and_named():
    """Two threads write x, the second holding no lock: the property fails
    at that write, on both paths, and the witness names the threads."""
    text = f"property P = {DEJAVU_SHAPES[1]}\n"
    log = [{"acq": {("t1", "l")}}, {"write": {("t1", "x")}}, {"rel": {("t1", "l")}},
           {"write": {("t2", "x")}}, {}]
    fast, slow = _module(text).Monitor(), _module(text, _RelQuant__enabled=False).Monitor()
    got = [(fast.step(s)["P"], fast.witness("P")) for s in log]
    assert got == [(slow.step(s)["P"], slow.witness("P")) for s in log]
    assert [v for v, _ in got] == [True, True, True, False, False]
    assert got[3][1]["x"] == "x" and {got[3][1]["t1"], got[3][1]["t2"]} <= {"t1", "t2"}


@pytest.mark.deep
@settings(max_examples=1500, deadline=None)
@given(fo_relational(), fo_traces(max_size=14, time=False), st.integers(0, 14),
       fo_traces(max_size=5, time=False))
def test_relations_deep(formula, trace, copy_at, suffix):
    """The same on many more formulas and longer traces (deep: minutes)."""
    test_relations_match_reference_exhaustive_and_interpreted.hypothesis.inner_test(
        formula, trace, copy_at, suffix)


def test_a_copy_keeps_the_generated_step_and_its_indexes():
    """A copy is of the generated class (its step keeps the indexes it reads,
    the ordered ones of ``seminaive`` included) and goes on apart from the
    original."""
    text = f"property P = {DEJAVU_SHAPES[2]}\n"
    log = [{"create": {("m", f"c{k}")}, "iterator": {(f"c{k}", f"i{k}")}} for k in range(3)]
    log += [{"update": {"m"}}, {"create": {("m", "c9")}}, {"iterator": {("c9", "i9")}},
            {"update": {"m"}}, {"next": {"i9"}}]
    mon = _module(text).Monitor()
    for step in log[:4]:
        mon.step(step)
    other = mon.copy()
    assert type(other._s0) is type(mon._s0) and type(mon._s0).__name__ == "_QR0"
    assert [other.step(s)["P"] for s in log[4:]] == [True, True, True, False]
    assert [mon.step(s)["P"] for s in [{"next": {"i1"}}]] == [False]
    slow = _module(text, _Quant__exhaustive=True).Monitor()
    assert [slow.step(s)["P"] for s in log] == [True] * 7 + [False]
