"""Reference semantics: a plain recursive evaluator over a whole trace.

This is the oracle the generated monitors are tested against, so it follows
the definitions literally and is not built for speed. A trace is a list of
steps, each a mapping as ``Monitor.step`` takes it. Step ``i`` of the result
is whether the formula holds at position ``i`` (which depends only on steps
``0..i``: every operator looks into the past).

- ``previously f`` at i: i > 0 and f at i-1.
- ``once[lo:hi] f`` at i: some j <= i with lo <= d(i, j) <= hi and f at j.
- ``historically[lo:hi] f`` at i: every j <= i with lo <= d(i, j) <= hi has f.
- ``f since[lo:hi] g`` at i: some j <= i with lo <= d(i, j) <= hi, g at j,
  and f at every k with j < k <= i.
where d(i, j) is i - j counting steps, or time_i - time_j measuring seconds;
no interval means [0:infinity).
- ``forall X. f`` ranges over every value, seen or not: the values of the
  trace and the spec, plus fresh ones standing for the values never seen.
"""

from __future__ import annotations

import math

from rvspec.lang import ir


class _Fresh:
    """A value that occurs nowhere in the trace or the spec."""

    def __init__(self, k: int):
        self.k = k

    def __repr__(self) -> str:
        return f"<fresh {self.k}>"


class Evaluator:
    def __init__(self, trace, time_key: str = "time"):
        self.trace = list(trace)
        self.time_key = time_key
        self.memo: dict = {}
        self.free: dict = {}

    # -- helpers

    def clock(self, interval: ir.Interval, i: int) -> float:
        if interval.unit == "seconds":
            return float(self.trace[i][self.time_key])
        return float(i)

    def in_window(self, interval: ir.Interval | None, i: int, j: int) -> bool:
        if interval is None:
            return True
        d = self.clock(interval, i) - self.clock(interval, j)
        hi = math.inf if interval.hi is None else interval.hi
        return interval.lo <= d <= hi

    def values(self, formula) -> list:
        """Every value the quantifiers range over, seen or fresh (the same
        objects on every call, so that fresh values compare equal to
        themselves across nested quantifiers)."""
        known = self.memo.get(("universe", id(formula)))
        if known is not None:
            return known
        seen = set()
        for state in self.trace:
            for v in state.values():
                if isinstance(v, (set, frozenset, list, tuple)):
                    for x in v:
                        seen.update(x if isinstance(x, tuple) else (x,))
        seen.update(_constants(formula))
        depth = _quantifier_depth(formula)
        ordered = sorted(seen, key=repr)
        universe = self.memo[("universe", id(formula))] = ordered + [_Fresh(k) for k in range(depth)]
        return universe

    # -- evaluation

    def holds(self, f: ir.Formula, i: int, env: tuple = ()) -> bool:
        # A formula's value depends only on its free variables: the memo is
        # keyed by those alone, so that nested quantifiers share the values
        # of subformulas that do not mention every bound variable. Nodes are
        # keyed by identity (they live as long as the root formula): hashing
        # an IR tree is recursive, and slow.
        free = self.free.get(id(f))
        if free is None:
            free = self.free[id(f)] = _free_vars(f)
        key = (id(f), i, tuple(kv for kv in env if kv[0] in free))
        known = self.memo.get(key)
        if known is None:
            known = self.memo[key] = self._holds(f, i, dict(key[2]))
        return known

    def _holds(self, f, i, env) -> bool:
        state = self.trace[i]
        e = tuple(sorted(env.items(), key=lambda kv: kv[0]))
        match f:
            case ir.BoolConst(value=v):
                return v
            case ir.BoolSignal(name=n):
                return bool(state[n])
            case ir.Pred(name=n, args=args):
                vals = tuple(env[a.name] if isinstance(a, ir.Var) else a.value for a in args)
                key = vals[0] if len(vals) == 1 else vals
                return key in set(state.get(n, ()))
            case ir.TermCompare(op=op, left=a, right=b):
                va = env[a.name] if isinstance(a, ir.Var) else a.value
                vb = env[b.name] if isinstance(b, ir.Var) else b.value
                return (va == vb) == (op == "==")
            case ir.Compare(op=op, left=a, right=b):
                x, y = self.number(a, i), self.number(b, i)
                return {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y,
                        "==": x == y, "!=": x != y}[op]
            case ir.Not(arg=a):
                return not self.holds(a, i, e)
            case ir.And(args=xs):
                return all(self.holds(x, i, e) for x in xs)
            case ir.Or(args=xs):
                return any(self.holds(x, i, e) for x in xs)
            case ir.Implies(left=a, right=b):
                return (not self.holds(a, i, e)) or self.holds(b, i, e)
            case ir.Iff(left=a, right=b):
                return self.holds(a, i, e) == self.holds(b, i, e)
            case ir.Previously(arg=a):
                return i > 0 and self.holds(a, i - 1, e)
            case ir.Once(arg=a, interval=iv):
                return any(self.in_window(iv, i, j) and self.holds(a, j, e)
                           for j in range(i + 1))
            case ir.Historically(arg=a, interval=iv):
                return all(self.holds(a, j, e) for j in range(i + 1)
                           if self.in_window(iv, i, j))
            case ir.Since(left=a, right=b, interval=iv):
                return any(
                    self.in_window(iv, i, j) and self.holds(b, j, e)
                    and all(self.holds(a, k, e) for k in range(j + 1, i + 1))
                    for j in range(i + 1))
            case ir.Quantifier(kind=kind, var=var, domain=domain, body=body):
                universe = ([d.value for d in domain] if domain is not None
                            else self.values(self.root))
                results = (self.holds(body, i, tuple(sorted({**env, var: v}.items(),
                                                            key=lambda kv: kv[0])))
                           for v in universe)
                return all(results) if kind == "forall" else any(results)
        raise TypeError(f"no reference semantics for {type(f).__name__}")

    def number(self, x: ir.NumExpr, i: int) -> float:
        match x:
            case ir.Number(value=v):
                return v
            case ir.NumSignal(name=n):
                return float(self.trace[i][n])
            case ir.Arith(op=op, left=a, right=b):
                u, v = self.number(a, i), self.number(b, i)
                return {"+": u + v, "-": u - v, "*": u * v}[op] if op != "/" else u / v
            case ir.Neg(arg=a):
                return -self.number(a, i)
            case ir.Abs(arg=a):
                return abs(self.number(a, i))
        raise TypeError(f"no reference semantics for {type(x).__name__}")


def evaluate(formula: ir.Formula, trace) -> list[bool]:
    """The formula's verdict at every position of the trace."""
    ev = Evaluator(trace)
    ev.root = formula
    return [ev.holds(formula, i) for i in range(len(ev.trace))]


def _constants(node) -> set:
    out = set()
    match node:
        case ir.Pred(args=args):
            out.update(a.value for a in args if isinstance(a, ir.Value))
        case ir.TermCompare(left=a, right=b):
            out.update(t.value for t in (a, b) if isinstance(t, ir.Value))
        case ir.Quantifier(domain=tuple() as domain):  # values of the spec, as written
            out.update(d.value for d in domain)
    for c in ir.children(node):
        out |= _constants(c)
    return out


def _free_vars(node) -> frozenset:
    match node:
        case ir.Pred(args=args):
            return frozenset(a.name for a in args if isinstance(a, ir.Var))
        case ir.TermCompare(left=a, right=b):
            return frozenset(t.name for t in (a, b) if isinstance(t, ir.Var))
        case ir.Quantifier(var=v, body=b):
            return _free_vars(b) - {v}
    out: frozenset = frozenset()
    for c in ir.children(node):
        out |= _free_vars(c)
    return out


def _quantifier_depth(node) -> int:
    inner = max((_quantifier_depth(c) for c in ir.children(node)), default=0)
    return inner + (1 if isinstance(node, ir.Quantifier) and node.domain is None else 0)
