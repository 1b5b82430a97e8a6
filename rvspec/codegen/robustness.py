"""Code generation of robustness (the quantitative semantics of rvspec/semantics/robustness.py).

A module compiled with ``robustness=True`` computes, beside every verdict, its robustness:
the step code gains one line per formula node of the DAG (locals ``r{k}``, state in slots
``_q{k}``) after the Boolean code, which is left as it is; ``batch_robustness`` is the same
DAG once more over (N, T) float arrays. A module compiled without it has neither, so the
Boolean monitors pay nothing; its ``robustness`` and ``batch_robustness`` say how to get them.
"""

from __future__ import annotations

from rvspec.codegen.writer import float_literal
from rvspec.errors import SpecError
from rvspec.lang import ir
from rvspec.lang.passes import desugar

_NUMERIC = (ir.Number, ir.NumSignal, ir.Arith, ir.Neg, ir.Abs)
_BOOLEAN_LEAVES = (ir.BoolSignal, ir.Pred, ir.TermCompare)


def refuse_unsupported(g) -> None:
    """A compile-time error for what has no generated robustness: quantifiers over every
    value or over a domain too large to expand (a smaller domain is expanded to and/or,
    which has)."""
    for node in g.dag.nodes:
        if isinstance(node, ir.Quantifier) and node.domain is not None:
            raise SpecError.at(node.span, f"robustness is not generated for a quantifier over "
                               f"a domain of more than {desugar.DOMAIN_EXPANSION_LIMIT} values "
                               f"(this one has {len(node.domain)}); check this property "
                               "without robustness", g.source_text)
        if isinstance(node, ir.Quantifier):
            raise SpecError.at(node.span, "robustness is not generated for quantifiers over "
                               "every value (quantify over a finite domain, `forall X in D`, "
                               "or check this property without robustness)", g.source_text)


def plan_slots(g) -> None:
    """The robustness state: one slot per temporal node, and ``_rob`` (the values at the
    last step, in PROPERTIES order)."""
    for k, node in enumerate(g.dag.nodes):
        match node:
            case ir.Previously() | ir.Once(interval=None) | ir.Since(interval=None):
                g.slots.append((f"_q{k}", "_NINF"))
            case ir.Historically(interval=None):
                g.slots.append((f"_q{k}", "_INF"))
            case ir.Once(interval=i) | ir.Historically(interval=i) | ir.Since(interval=i):
                hi = "None" if i.hi is None else float_literal(i.hi)
                g.slots.append((f"_q{k}", f"_RWindow({float_literal(i.lo)}, {hi})"))
                g.windows.add(f"_q{k}")
    g.slots.append(("_rob", "None"))


def _min(a: str, b: str) -> str:
    return f"{a} if {a} < {b} else {b}"


def _max(a: str, b: str) -> str:
    return f"{a} if {a} > {b} else {b}"


def _comparison(op: str, a: str, b: str, abs_: str) -> str:
    if op in (">", ">="):
        return f"{a} - ({b})"
    if op in ("<", "<="):
        return f"{b} - ({a})"
    if op == "==":
        return f"-{abs_}({a} - ({b}))"
    return f"{abs_}({a} - ({b}))"


def emit_step(g) -> dict[str, str]:
    """The robustness lines of one step (after its Boolean code, whose values and numeric
    locals they read); returns {property: local holding its robustness}."""
    w = g.w

    def r(node) -> str:
        return f"r{g.dag.ids[node]}"

    for k, node in enumerate(g.dag.nodes):
        v, q = f"r{k}", g._slot(f"_q{k}")
        match node:
            case _ if isinstance(node, _NUMERIC):
                continue
            case ir.BoolConst(value=b):
                w.line(f"{v} = {'_INF' if b else '_NINF'}")
            case _ if isinstance(node, _BOOLEAN_LEAVES):
                w.line(f"{v} = _INF if {g._v(node)} else _NINF")
            case ir.Compare(left=ir.Number(), right=ir.Number()):
                w.line(f"{v} = _INF if {g._v(node)} else _NINF")
            case ir.Compare(op=op, left=a, right=b):
                w.line(f"{v} = {_comparison(op, g._v(a), g._v(b), 'abs')}")
            case ir.Not(arg=a):
                w.line(f"{v} = -{r(a)}")
            case ir.And(args=(a, b)):
                w.line(f"{v} = {_min(r(a), r(b))}")
            case ir.Or(args=(a, b)):
                w.line(f"{v} = {_max(r(a), r(b))}")
            case ir.And(args=xs):
                w.line(f"{v} = min({', '.join(r(x) for x in xs)})")
            case ir.Or(args=xs):
                w.line(f"{v} = max({', '.join(r(x) for x in xs)})")
            case ir.Implies(left=a, right=b):
                w.line(f"{v} = max(-{r(a)}, {r(b)})")
            case ir.Iff(left=a, right=b):
                w.line(f"{v} = min(max(-{r(a)}, {r(b)}), max({r(a)}, -{r(b)}))")
            case ir.Previously(arg=a):
                w.line(f"{v} = {q}")
                w.line(f"{q} = {r(a)}")
            case ir.Once(arg=a, interval=None):
                w.line(f"{v} = {q} = {_max(r(a), q)}")
            case ir.Historically(arg=a, interval=None):
                w.line(f"{v} = {q} = {_min(r(a), q)}")
            case ir.Since(left=a, right=b, interval=None):
                w.line(f"{v} = {_min(r(a), q)}")
                w.line(f"{v} = {q} = {_max(r(b), v)}")
            case ir.Once(arg=a, interval=i):
                w.line(f"{v} = {q}.update({g._clock(i)}, _INF, {r(a)})")
            case ir.Historically(arg=a, interval=i):
                w.line(f"{v} = -{q}.update({g._clock(i)}, _INF, -{r(a)})")
            case ir.Since(left=a, right=b, interval=i):
                w.line(f"{v} = {q}.update({g._clock(i)}, {r(a)}, {r(b)})")
            case _:
                raise SpecError.at(node.span, f"cannot generate robustness for "
                                   f"{type(node).__name__}", g.source_text)
    return {name: f"r{k}" for name, k in g.roots.items()}


def emit_store(g, results: dict[str, str]) -> None:
    """The step's robustness values kept for ``robustness(name)``."""
    values = "".join(results[p.name] + ", " for p in g.spec.properties)
    g.w.line(f"{g._slot('_rob')} = ({values})")


def emit_methods(g) -> None:
    """``robustness(name)`` and ``batch_robustness``; without robustness, the same names
    raising an error that says how to compile for them."""
    w = g.w
    w.line()
    w.line("def robustness(self, name):")
    with w.indent():
        w.line('"""Property ``name``\'s robustness at the last step: positive where it holds,')
        w.line("negative where it fails, its size how far the numeric signals are from changing")
        w.line('the verdict (+inf/-inf for what no number decides; docs/robustness.md)."""')
        if g.robust:
            w.line("return _monitor_robustness(self._rob, PROPERTIES, MISSIONS, name)")
        else:
            w.line("raise _no_robustness()")
    w.line()
    w.line("def batch_robustness(self, inputs, time=None):")
    with w.indent():
        w.line('"""Robustness of every property over N candidate futures of T steps from the')
        w.line("current state, which is left as it is: {property: float array (N, T)}; the")
        w.line("same inputs as ``batch``. ``.min(axis=1)`` is the robustness of a property")
        w.line('holding at every step of a future."""')
        if not g.robust:
            w.line("raise _no_robustness()")
            return
        w.line("if not isinstance(inputs, dict):")
        with w.indent():
            w.line("raise MonitorInputError('batch inputs must be a dict of arrays')")
        w.line("shape = _batch_shape(inputs, _BATCH_NAMES, time)")
        g._batch_inputs("self._n", "batch_robustness")
        g.bleaf = {}

        def r(node) -> str:
            return f"r{g.dag.ids[node]}"

        for k, node in enumerate(g.dag.nodes):
            v, q = f"r{k}", f"self._q{k}"
            match node:
                case _ if isinstance(node, _NUMERIC):
                    g._batch_node(k, node)
                case ir.BoolConst(value=b):
                    w.line(f"{v} = _np.full(shape, {'_INF' if b else '_NINF'})")
                case ir.BoolSignal() | ir.Pred():
                    g._batch_node(k, node)
                    w.line(f"{v} = _rb_bool({g._bv(node)}, shape)")
                case ir.Compare(left=ir.Number(), right=ir.Number()):
                    g._batch_node(k, node)
                    w.line(f"{v} = _rb_bool(v{k}, shape)")
                case ir.Compare(op=op, left=a, right=b):
                    expr = _comparison(op, g._bv(a), g._bv(b), "_np.abs")
                    w.line(f"{v} = _np.broadcast_to({expr}, shape)")
                case ir.Not(arg=a):
                    w.line(f"{v} = -{r(a)}")
                case ir.And(args=xs):
                    w.line(f"{v} = " + _reduce("_np.minimum", [r(x) for x in xs]))
                case ir.Or(args=xs):
                    w.line(f"{v} = " + _reduce("_np.maximum", [r(x) for x in xs]))
                case ir.Implies(left=a, right=b):
                    w.line(f"{v} = _np.maximum(-{r(a)}, {r(b)})")
                case ir.Iff(left=a, right=b):
                    w.line(f"{v} = _np.minimum(_np.maximum(-{r(a)}, {r(b)}), "
                           f"_np.maximum({r(a)}, -{r(b)}))")
                case ir.Previously(arg=a):
                    w.line(f"{v} = _rb_prev({r(a)}, {q})")
                case ir.Once(arg=a, interval=None):
                    w.line(f"{v} = _rb_once({r(a)}, {q})")
                case ir.Historically(arg=a, interval=None):
                    w.line(f"{v} = _rb_hist({r(a)}, {q})")
                case ir.Since(left=a, right=b, interval=None):
                    w.line(f"{v} = _rb_since({r(a)}, {r(b)}, {q})")
                case ir.Once(arg=a, interval=i):
                    w.line(f"{v} = _rb_window(None, {r(a)}, {g._bclock(i)}, {g._bounds(i)}, "
                           f"{q}.cands{g._steps_arg(i)})")
                case ir.Historically(arg=a, interval=i):
                    w.line(f"{v} = -_rb_window(None, -{r(a)}, {g._bclock(i)}, {g._bounds(i)}, "
                           f"{q}.cands{g._steps_arg(i)})")
                case ir.Since(left=a, right=b, interval=i):
                    w.line(f"{v} = _rb_window({r(a)}, {r(b)}, {g._bclock(i)}, {g._bounds(i)}, "
                           f"{q}.cands{g._steps_arg(i)})")
                case _:
                    raise SpecError.at(node.span, f"cannot generate batch robustness for "
                                       f"{type(node).__name__}", g.source_text)
        items = ", ".join(f"{name!r}: {r(g.dag.nodes[k])}" for name, k in g.roots.items())
        w.line(f"return {{{items}}}")


def _reduce(fn: str, terms: list[str]) -> str:
    """``fn`` (a binary ufunc) over ``terms``, nested as a balanced tree."""
    while len(terms) > 1:
        terms = [f"{fn}({terms[i]}, {terms[i + 1]})" if i + 1 < len(terms) else terms[i]
                 for i in range(0, len(terms), 2)]
    return terms[0]
