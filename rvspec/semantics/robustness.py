"""Reference robustness: the quantitative semantics, a plain recursion over a whole trace.

The oracle the generated ``Monitor.robustness`` and ``batch_robustness`` are tested
against, so it follows the definitions literally. ``rho(f, i)`` is a signed number: positive
when ``f`` holds at step ``i``, negative when it fails, its size how far the numeric signals
are from changing the verdict (docs/robustness.md has the table and the reasons):

- ``e1 > e2`` and ``e1 >= e2``: e1 - e2; ``e1 < e2`` and ``e1 <= e2``: e2 - e1;
  ``e1 == e2``: -|e1 - e2|; ``e1 != e2``: |e1 - e2|. A chain ``a < b < c`` is the ``and``
  of its links. A comparison of constants only is a Boolean constant (the compiler folds it).
- Boolean constants, Boolean signals, predicates and ``X == c`` between terms: +inf when
  true, -inf when false.
- ``not f``: -rho(f); ``and``: min; ``or``: max; ``f implies g``: max(-rho(f), rho(g));
  ``f iff g``: min(max(-rho(f), rho(g)), max(rho(f), -rho(g))).
- ``previously f`` at i: rho(f, i - 1), and -inf at step 0.
- ``once[lo:hi] f`` at i: the max of rho(f, j) over the j <= i in the window (-inf if none);
  ``historically[lo:hi] f``: the min (+inf if none).
- ``f since[lo:hi] g`` at i: the max over the j <= i in the window of
  min(rho(g, j), min over j < k <= i of rho(f, k)), -inf if none.
- ``forall X. f``: the min over the values ``X`` ranges over, ``exists``: the max (the
  same universe as the Boolean reference; a quantifier over a finite domain is the ``and``
  or ``or`` of its cases). The generated monitors refuse robustness of quantifiers over
  every value (a compile-time error); this defines what it would be.

Wherever the robustness is not 0 its sign is the Boolean verdict (``reference.evaluate``).
"""

from __future__ import annotations

import math

from rvspec.lang import ir
from rvspec.semantics.reference import Evaluator

INF = math.inf


def comparison(op: str, a: float, b: float) -> float:
    """The robustness of ``a op b``."""
    if op in (">", ">="):
        return a - b
    if op in ("<", "<="):
        return b - a
    if op == "==":
        return -abs(a - b)
    if op == "!=":
        return abs(a - b)
    raise ValueError(f"not a comparison: {op}")


def _boolean(value: bool) -> float:
    return INF if value else -INF


class RobustnessEvaluator(Evaluator):
    """The Boolean reference's trace, clocks, windows and universe, with numbers."""

    def rho(self, f: ir.Formula, i: int, env: tuple = ()) -> float:
        key = ("rho", id(f), i, env)
        known = self.memo.get(key)
        if known is None:
            known = self.memo[key] = self._rho(f, i, env)
        return known

    def _rho(self, f, i, env) -> float:
        match f:
            case ir.BoolConst() | ir.BoolSignal() | ir.Pred() | ir.TermCompare():
                return _boolean(self.holds(f, i, env))
            case ir.Compare(left=ir.Number(), right=ir.Number()):
                return _boolean(self.holds(f, i, env))
            case ir.Compare(op=op, left=a, right=b):
                return comparison(op, self.number(a, i), self.number(b, i))
            case ir.Not(arg=a):
                return -self.rho(a, i, env)
            case ir.And(args=xs):
                return min(self.rho(x, i, env) for x in xs)
            case ir.Or(args=xs):
                return max(self.rho(x, i, env) for x in xs)
            case ir.Implies(left=a, right=b):
                return max(-self.rho(a, i, env), self.rho(b, i, env))
            case ir.Iff(left=a, right=b):
                ra, rb = self.rho(a, i, env), self.rho(b, i, env)
                return min(max(-ra, rb), max(ra, -rb))
            case ir.Previously(arg=a):
                return self.rho(a, i - 1, env) if i > 0 else -INF
            case ir.Once(arg=a, interval=iv):
                return max((self.rho(a, j, env) for j in range(i + 1)
                            if self.in_window(iv, i, j)), default=-INF)
            case ir.Historically(arg=a, interval=iv):
                return min((self.rho(a, j, env) for j in range(i + 1)
                            if self.in_window(iv, i, j)), default=INF)
            case ir.Since(left=a, right=b, interval=iv):
                return max((min([self.rho(b, j, env)]
                                + [self.rho(a, k, env) for k in range(j + 1, i + 1)])
                            for j in range(i + 1) if self.in_window(iv, i, j)), default=-INF)
            case ir.Quantifier(kind=kind, var=var, domain=domain, body=body):
                universe = ([d.value for d in domain] if domain is not None
                            else self.values(self.root))
                values = [self.rho(body, i, tuple(sorted({**dict(env), var: v}.items(),
                                                         key=lambda kv: kv[0])))
                          for v in universe]
                return (min if kind == "forall" else max)(values, default=INF if kind == "forall" else -INF)
        raise TypeError(f"no robustness semantics for {type(f).__name__}")


def robustness(formula: ir.Formula, trace) -> list[float]:
    """The formula's robustness at every position of the trace."""
    ev = RobustnessEvaluator(trace)
    ev.root = formula
    return [ev.rho(formula, i) for i in range(len(ev.trace))]
