"""The stateless operators, spelled for each kind of generated code."""

from __future__ import annotations

from dataclasses import dataclass

from rvspec.lang import ir

STATELESS = (ir.Compare, ir.Arith, ir.Neg, ir.Abs, ir.Not, ir.And, ir.Or, ir.Implies, ir.Iff)


@dataclass(frozen=True)
class Dialect:
    """How the stateless operators are spelled: on Python values one step at a
    time, or on numpy arrays of candidate futures."""

    not_: str
    and_: str
    or_: str
    abs_: str
    compare: str  # format with a, op, b
    div: str  # format with a, b, where


SCALAR = Dialect("not {}", " and ", " or ", "abs({})", "{a} {op} {b}", "_div({a}, {b}, {where}, n)")
# Batch inputs are broadcast to (N, T) when read and constant comparisons are
# folded, so every comparison already has the batch's shape.
BATCH = Dialect("~{}", " & ", " | ", "_np.abs({})", "{a} {op} {b}",
                "_batch_div({a}, {b}, {where})")


def stateless_expr(node, ref, d: Dialect) -> str:
    """The expression of a stateless node, its operands named by ``ref``."""
    match node:
        case ir.Compare(op=op, left=a, right=b):
            return d.compare.format(a=ref(a), op=op, b=ref(b))
        case ir.Arith(op="/", left=a, right=b):
            where = repr(f"{node.span}" if node.span else "a division")
            return d.div.format(a=ref(a), b=ref(b), where=where)
        case ir.Arith(op=op, left=a, right=b):
            return f"{ref(a)} {op} {ref(b)}"
        case ir.Neg(arg=a):
            return f"-{ref(a)}"
        case ir.Abs(arg=a):
            return d.abs_.format(ref(a))
        case ir.Not(arg=a):
            return d.not_.format(ref(a))
        case ir.And(args=xs):
            return d.and_.join(ref(x) for x in xs)
        case ir.Or(args=xs):
            return d.or_.join(ref(x) for x in xs)
        case ir.Implies(left=a, right=b):
            return f"{d.not_.format(ref(a))}{d.or_}{ref(b)}"
        case ir.Iff(left=a, right=b):
            return f"{ref(a)} == {ref(b)}"
    raise AssertionError(f"not a stateless node: {type(node).__name__}")
