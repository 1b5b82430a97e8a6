"""Rewrites that shrink the language code generation has to know.

Each pass is one function from a formula (or regex) to an equivalent one:
- ``expand_domains``: quantifiers over a finite domain of at most
  ``DOMAIN_EXPANSION_LIMIT`` values become conjunctions and disjunctions of
  the body with the variable replaced by each value (larger ones stay
  quantifiers, with a state per value seen, like those over every value: an
  expansion is as long as the domain times the body, and Python compiles a
  10,000-value one in minutes and gigabytes);
- ``lower_implies``: ``a -> b`` becomes ``not a or b``;
- ``fold_constants``: constant comparisons and Boolean identities fold, and/or
  flatten, double negations cancel.
"""

from __future__ import annotations

import dataclasses
import operator

from rvspec.errors import SpecError
from rvspec.lang import ir

_CMP = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
        "==": operator.eq, "!=": operator.ne}
_ARITH = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}


def map_children(node: ir.Node, fn) -> ir.Node:
    """Rebuild ``node`` with ``fn`` applied to each sub-node (formulas, numbers,
    regexes); leaves, terms and intervals are left alone."""
    changes = {}
    for f in dataclasses.fields(node):
        if f.name == "span":
            continue
        value = getattr(node, f.name)
        if isinstance(value, tuple) and value and all(_is_expr(v) for v in value):
            changes[f.name] = tuple(fn(v) for v in value)
        elif _is_expr(value):
            changes[f.name] = fn(value)
    return dataclasses.replace(node, **changes) if changes else node


def _is_expr(value) -> bool:
    return isinstance(value, ir.Node) and not isinstance(value, (ir.Var, ir.Value, ir.Interval))


def substitute(node: ir.Node, var: str, value: ir.Value) -> ir.Node:
    """Replace the free variable ``var`` by ``value``."""
    match node:
        case ir.Quantifier(var=v) if v == var:
            return node  # shadowed
        case ir.Pred(args=args):
            return dataclasses.replace(node, args=tuple(
                value if isinstance(a, ir.Var) and a.name == var else a for a in args))
        case ir.TermCompare(left=left, right=right):
            def sub(t):
                return value if isinstance(t, ir.Var) and t.name == var else t
            return dataclasses.replace(node, left=sub(left), right=sub(right))
    return map_children(node, lambda c: substitute(c, var, value))


DOMAIN_EXPANSION_LIMIT = 64


def expand_domains(node: ir.Node, limit: int | None = None) -> ir.Node:
    """Expand the domain quantifiers of at most ``limit`` values (by default
    ``DOMAIN_EXPANSION_LIMIT``, read at call time so that tests can move it)."""
    limit = DOMAIN_EXPANSION_LIMIT if limit is None else limit
    node = map_children(node, lambda c: expand_domains(c, limit))
    if isinstance(node, ir.Quantifier) and node.domain is not None and len(node.domain) <= limit:
        cases = tuple(substitute(node.body, node.var, v) for v in node.domain)
        if not cases:
            return ir.BoolConst(node.kind == "forall", span=node.span)
        return (ir.And if node.kind == "forall" else ir.Or)(cases, span=node.span)
    return node


def lower_implies(node: ir.Node) -> ir.Node:
    node = map_children(node, lower_implies)
    if isinstance(node, ir.Implies):
        return ir.Or((ir.Not(node.left, span=node.span), node.right), span=node.span)
    return node


def fold_constants(node: ir.Node) -> ir.Node:
    node = map_children(node, fold_constants)
    match node:
        case ir.Arith(op="/", right=ir.Number(value=0)):
            # Every step would fail: that is the spec's error, not the traces'.
            raise SpecError.at(node.span, "division by zero")
        case ir.Arith(op=op, left=ir.Number(value=a), right=ir.Number(value=b)):
            return ir.Number(_ARITH[op](a, b), span=node.span)
        case ir.Neg(arg=ir.Number(value=a)):
            return ir.Number(-a, span=node.span)
        case ir.Abs(arg=ir.Number(value=a)):
            return ir.Number(abs(a), span=node.span)
        case ir.Compare(op=op, left=ir.Number(value=a), right=ir.Number(value=b)):
            return ir.BoolConst(_CMP[op](a, b), span=node.span)
        case ir.TermCompare(op=op, left=ir.Value(value=a), right=ir.Value(value=b)):
            return ir.BoolConst((a == b) == (op == "=="), span=node.span)
        case ir.TermCompare(op=op, left=ir.Var(name=a), right=ir.Var(name=b)) if a == b:
            return ir.BoolConst(op == "==", span=node.span)
        case ir.Not(arg=ir.BoolConst(value=v)):
            return ir.BoolConst(not v, span=node.span)
        case ir.Not(arg=ir.Not(arg=inner)):
            return inner
        case ir.And() | ir.Or():
            return _fold_junction(node)
        case ir.Iff(left=ir.BoolConst(value=a), right=ir.BoolConst(value=b)):
            return ir.BoolConst(a == b, span=node.span)
        case ir.Previously(arg=ir.BoolConst(value=False)):
            return ir.BoolConst(False, span=node.span)
        case ir.Once(arg=ir.BoolConst(value=False)):
            return ir.BoolConst(False, span=node.span)
        case ir.Historically(arg=ir.BoolConst(value=True)):
            return ir.BoolConst(True, span=node.span)
        case ir.Once(arg=ir.BoolConst(value=True), interval=None):
            return ir.BoolConst(True, span=node.span)
        case ir.Since(right=ir.BoolConst(value=False)):
            return ir.BoolConst(False, span=node.span)
        case ir.Since(right=ir.BoolConst(value=True), interval=None):
            return ir.BoolConst(True, span=node.span)
        case ir.Since(left=ir.BoolConst(value=True), right=r, interval=i):
            return fold_constants(ir.Once(r, i, span=node.span))
        case ir.Quantifier(body=ir.BoolConst() as b):
            return b
    return node


def _fold_junction(node):
    is_and = isinstance(node, ir.And)
    unit, absorbing = (True, False) if is_and else (False, True)
    flat: dict[ir.Formula, None] = {}
    for arg in node.args:
        parts = arg.args if type(arg) is type(node) else (arg,)
        for p in parts:
            if isinstance(p, ir.BoolConst):
                if p.value == absorbing:
                    return ir.BoolConst(absorbing, span=node.span)
                continue
            flat[p] = None  # a dict: first occurrences in order, duplicates dropped in O(1)
    if not flat:
        return ir.BoolConst(unit, span=node.span)
    if len(flat) == 1:
        return next(iter(flat))
    return type(node)(tuple(flat), span=node.span)


FORMULA_PASSES = (expand_domains, lower_implies, fold_constants)


def optimize_formula(f: ir.Formula) -> ir.Formula:
    for p in FORMULA_PASSES:
        f = p(f)
    return f


def optimize_regex(r: ir.Regex) -> ir.Regex:
    """Apply the formula passes to every atom of a regex."""
    if isinstance(r, ir.ReAtom):
        return dataclasses.replace(r, formula=optimize_formula(r.formula))
    return map_children(r, optimize_regex)


def optimize(spec: ir.Spec) -> ir.Spec:
    """Run every pass over every property and mission of a spec."""
    props = tuple(dataclasses.replace(p, formula=optimize_formula(p.formula))
                  for p in spec.properties)
    missions = tuple(dataclasses.replace(m, regex=optimize_regex(m.regex))
                     for m in spec.missions)
    return dataclasses.replace(spec, properties=props, missions=missions)
