"""Explanations of verdicts: proof trees that follow a formula (the producer).

``Explainer(formula, states, lines, base)`` evaluates every subformula over a
stretch of the trace (``states[k]`` is step ``base + k``) and ``prove(step)``
builds a proof that the formula has its value at that step: one node per
subformula used, each with its spec text, location, the step it is evaluated
at, its value, and its children; leaves are atoms with the values they read
from the trace. The proofs are minimal in the steps they cite:

- ``not f``: f at the same step, with the other value;
- ``a and b`` false / ``a or b`` true: the first operand that decides it;
  otherwise every operand;
- ``a implies b``: true by ``a`` false or by ``b`` true; false by both;
- ``previously f`` at i: f at i-1 (false at step 0: no children);
- ``once[I] f``: true by the latest step of the window where f holds; false by
  f false at every step of the window (``once[0:3]``: exactly 4 steps);
- ``historically[I] f``: false by the latest step of the window where f
  fails; true by every step of the window;
- ``a since[I] b`` true: the latest step j of the window where b holds with a
  at every step after it; false: the latest step k <= i where a fails (cited
  only when some step of the window lies before it) and b false at every
  step of the window from k on: unbounded and with a false at i, that is i
  alone;
- ``forall X. f`` false: f false for one binding (the witness); ``exists``
  false / ``forall`` true: f for every value seen so far and one standing for
  any other value ("fresh").

Nothing here is used while checking: only once a violation is reported, over
the steps the checker reads again. The rules that verify these proofs are in
rvspec/semantics/explain.py and share no code with this module.
"""

from __future__ import annotations

import math

from rvspec.lang import ir


class Fresh:
    """A value seen nowhere in the trace or the spec (one per nesting level)."""

    def __init__(self, k: int):
        self.k = k

    def __repr__(self) -> str:
        return f"<any other value {self.k}>" if self.k else "<any other value>"


def lookback(node) -> float:
    """How many steps before i the value of ``node`` at i depends on
    (math.inf: all of them)."""
    match node:
        case ir.Previously(arg=a):
            return 1 + lookback(a)
        case ir.Once(arg=a, interval=iv) | ir.Historically(arg=a, interval=iv):
            return _reach(iv) + lookback(a)
        case ir.Since(left=a, right=b, interval=iv):
            return _reach(iv) + max(lookback(a), lookback(b))
        case ir.Quantifier(domain=None):
            return math.inf  # its values are those of the whole history
    return max((lookback(c) for c in ir.children(node)), default=0)


def _reach(iv) -> float:
    if iv is None or iv.hi is None or iv.unit != "steps":
        return math.inf
    return iv.hi


class Explainer:
    """Values and proofs of one formula over ``states`` (step ``base + k`` at
    index k; ``lines[k]`` its trace line). Values at a step are right when the
    stretch starts at step 0 or at least ``lookback(formula)`` steps before."""

    def __init__(self, formula, states, lines=None, base: int = 0, spec_text: str | None = None,
                 time_key: str = "time"):
        self.formula, self.states, self.base = formula, list(states), base
        self.lines = list(lines) if lines is not None else [None] * len(self.states)
        self.spec_lines = spec_text.splitlines() if spec_text is not None else None
        self.time_key = time_key
        self.memo: dict = {}
        self.frees: dict = {}
        self.universe = self._universe()

    # ------------------------------------------------------------ values

    def _universe(self) -> list:
        """Every value quantifiers range over at the stretch's last step; ``first_seen``
        keeps the index each was first seen at (-1: a constant of the spec)."""
        first: dict = dict.fromkeys(_constants(self.formula), -1)
        for k, state in enumerate(self.states):
            for v in state.values():
                if isinstance(v, (set, frozenset, list, tuple)):
                    for x in v:
                        for y in (x if isinstance(x, tuple) else (x,)):
                            first.setdefault(y, k)
        self.first_seen = first
        depth = _depth(self.formula)
        return sorted(first, key=lambda v: (not isinstance(v, int), repr(v))) + [
            Fresh(k) for k in range(depth)]

    def universe_at(self, k: int) -> list:
        """The values seen up to index k, the spec's constants, and the fresh ones."""
        return [v for v in self.universe if isinstance(v, Fresh) or self.first_seen[v] <= k]

    def _key(self, node, env):
        free = self.frees.get(id(node))
        if free is None:
            free = self.frees[id(node)] = _free(node)
        return id(node), tuple((k, v) for k, v in env if k in free)

    def values(self, node, env: tuple = ()) -> list[bool]:
        """``node``'s value at every step of the stretch, under ``env``."""
        key = self._key(node, env)
        known = self.memo.get(key)
        if known is None:
            known = self.memo[key] = self._values(node, dict(key[1]), key[1])
        return known

    def _values(self, node, env: dict, e: tuple) -> list[bool]:
        n = len(self.states)
        match node:
            case ir.BoolConst(value=v):
                return [v] * n
            case ir.Pred() | ir.BoolSignal() | ir.Compare() | ir.TermCompare():
                return [_atom(node, s, env)[0] for s in self.states]
            case ir.Not(arg=a):
                return [not x for x in self.values(a, e)]
            case ir.And(args=xs):
                cols = [self.values(x, e) for x in xs]
                return [all(c[k] for c in cols) for k in range(n)]
            case ir.Or(args=xs):
                cols = [self.values(x, e) for x in xs]
                return [any(c[k] for c in cols) for k in range(n)]
            case ir.Implies(left=a, right=b):
                return [not x or y for x, y in zip(self.values(a, e), self.values(b, e),
                                                   strict=True)]
            case ir.Iff(left=a, right=b):
                return [x == y for x, y in zip(self.values(a, e), self.values(b, e),
                                               strict=True)]
            case ir.Previously(arg=a):
                return [False] + self.values(a, e)[:-1]
            case ir.Once(arg=a, interval=None) | ir.Historically(arg=a, interval=None):
                out, acc, once = [], not isinstance(node, ir.Once), isinstance(node, ir.Once)
                for x in self.values(a, e):
                    acc = (acc or x) if once else (acc and x)
                    out.append(acc)
                return out
            case ir.Since(left=a, right=b, interval=None):
                out, acc = [], False
                for x, y in zip(self.values(a, e), self.values(b, e), strict=True):
                    acc = y or (x and acc)
                    out.append(acc)
                return out
            case ir.Once(arg=a, interval=iv):
                va = self.values(a, e)
                return [any(va[j] for j in self.window(iv, k)) for k in range(n)]
            case ir.Historically(arg=a, interval=iv):
                va = self.values(a, e)
                return [all(va[j] for j in self.window(iv, k)) for k in range(n)]
            case ir.Since(left=a, right=b, interval=iv):
                va, vb = self.values(a, e), self.values(b, e)
                out, last_fail = [], -1
                for k in range(n):
                    if not va[k]:
                        last_fail = k
                    out.append(any(vb[j] for j in self.window(iv, k) if j >= last_fail))
                return out
            case ir.Quantifier(kind=kind, var=var, domain=domain, body=body):
                cols = [self.values(body, _bind(e, var, v)) for v in self.domain(domain)]
                join = all if kind == "forall" else any
                return [join(c[k] for c in cols) for k in range(n)]
        raise TypeError(f"no explanation for {type(node).__name__}")

    def domain(self, domain) -> list:
        return [d.value for d in domain] if domain is not None else self.universe

    def window(self, iv, k: int) -> list[int]:
        """The indices j <= k inside ``iv`` seen from k, latest first."""
        if iv is None:
            return list(range(k, -1, -1))
        hi = math.inf if iv.hi is None else iv.hi
        out = []
        for j in range(k, -1, -1):
            if iv.unit == "steps":
                d = k - j
            else:
                d = float(self.states[k][self.time_key]) - float(self.states[j][self.time_key])
            if d > hi:
                break
            if d >= iv.lo:
                out.append(j)
        return out

    # ------------------------------------------------------------ proofs

    def prove(self, step: int) -> dict:
        """A proof of the formula's value at ``step`` (counted from the trace's start)."""
        return self.proof(self.formula, step - self.base, ())

    def proof(self, node, k: int, env: tuple) -> dict:
        value = self.values(node, env)[k]
        out = {"formula": self.text(node), "location": str(node.span) if node.span else None,
               "step": self.base + k, "value": value, "line": self.lines[k],
               "_node": node, "_env": env}
        rule = RULES.get(type(node))
        if rule is None:
            ok, values = _atom(node, self.states[k], dict(env))
            out.update(atom=True, values=values)
        else:
            rule(self, node, k, env, value, out)
        return out

    def text(self, node) -> str:
        span = node.span
        if span is None or self.spec_lines is None or span.line > len(self.spec_lines):
            return _show(node)
        if span.line == span.end_line:
            return self.spec_lines[span.line - 1][span.column - 1:span.end_column - 1]
        first = self.spec_lines[span.line - 1][span.column - 1:]
        rest = self.spec_lines[span.line:span.end_line - 1]
        last = self.spec_lines[span.end_line - 1][:span.end_column - 1]
        return " ".join(x.strip() for x in [first, *rest, last])


def _not(ex, node, k, env, value, out):
    out["children"] = [ex.proof(node.arg, k, env)]


def _and(ex, node, k, env, value, out):
    if value:
        out["children"] = [ex.proof(x, k, env) for x in node.args]
    else:
        x = next(x for x in node.args if not ex.values(x, env)[k])
        out["children"] = [ex.proof(x, k, env)]


def _or(ex, node, k, env, value, out):
    if value:
        x = next(x for x in node.args if ex.values(x, env)[k])
        out["children"] = [ex.proof(x, k, env)]
    else:
        out["children"] = [ex.proof(x, k, env) for x in node.args]


def _implies(ex, node, k, env, value, out):
    left_false = not ex.values(node.left, env)[k]
    if value:
        out["children"] = [ex.proof(node.left if left_false else node.right, k, env)]
    else:
        out["children"] = [ex.proof(node.left, k, env), ex.proof(node.right, k, env)]


def _iff(ex, node, k, env, value, out):
    out["children"] = [ex.proof(node.left, k, env), ex.proof(node.right, k, env)]


def _previously(ex, node, k, env, value, out):
    if k + ex.base == 0:
        out["children"], out["note"] = [], "step 0 has no previous step"
    else:
        out["children"] = [ex.proof(node.arg, k - 1, env)]


def _once(ex, node, k, env, value, out):
    va = ex.values(node.arg, env)
    window = ex.window(node.interval, k)
    if value:
        out["children"] = [ex.proof(node.arg, next(j for j in window if va[j]), env)]
    else:
        out["children"] = [ex.proof(node.arg, j, env) for j in reversed(window)]
        if not window:
            out["note"] = "no step lies in the window"


def _historically(ex, node, k, env, value, out):
    va = ex.values(node.arg, env)
    window = ex.window(node.interval, k)
    if value:
        out["children"] = [ex.proof(node.arg, j, env) for j in reversed(window)]
        if not window:
            out["note"] = "no step lies in the window"
    else:
        out["children"] = [ex.proof(node.arg, next(j for j in window if not va[j]), env)]


def _since(ex, node, k, env, value, out):
    va, vb = ex.values(node.left, env), ex.values(node.right, env)
    window = ex.window(node.interval, k)
    fail = next((m for m in range(k, -1, -1) if not va[m]), None)
    if value:
        # the latest j with b, and a on (j, k]: no failure of a after j
        j = next(j for j in window if vb[j] and (fail is None or j >= fail))
        out["children"] = [ex.proof(node.right, j, env)] + [
            ex.proof(node.left, m, env) for m in range(j + 1, k + 1)]
        return
    children = []
    if fail is not None and any(j < fail for j in window):
        children.append(ex.proof(node.left, fail, env))
    children += [ex.proof(node.right, j, env) for j in reversed(window)
                 if fail is None or j >= fail]
    out["children"] = children
    if not window:
        out["note"] = "no step lies in the window"


def _quantifier(ex, node, k, env, value, out):
    values = ex.universe_at(k) if node.domain is None else ex.domain(node.domain)
    body = node.body
    decisive = (node.kind == "forall") != value  # forall false / exists true: one binding

    def child(v):
        c = ex.proof(body, k, _bind(env, node.var, v))
        c["binding"] = {node.var: _binding_value(v)}
        return c

    if decisive:
        v = next(v for v in values if ex.values(body, _bind(env, node.var, v))[k] == value)
        out["children"] = [child(v)]
    else:
        out["children"] = [child(v) for v in values]
        if node.domain is None:
            out["note"] = (f"{'true' if value else 'false'} for every value seen so far "
                           "and for any other value")


RULES = {ir.Not: _not, ir.And: _and, ir.Or: _or, ir.Implies: _implies, ir.Iff: _iff,
         ir.Previously: _previously, ir.Once: _once, ir.Historically: _historically,
         ir.Since: _since, ir.Quantifier: _quantifier}


def _binding_value(v):
    return {"fresh": v.k} if isinstance(v, Fresh) else v


def _bind(env: tuple, var: str, v) -> tuple:
    return tuple(sorted({**dict(env), var: v}.items(), key=lambda kv: kv[0]))


def _term(t, env):
    return env[t.name] if isinstance(t, ir.Var) else t.value


def _atom(node, state: dict, env: dict) -> tuple[bool, dict]:
    """An atom's value in one step and the values it read."""
    match node:
        case ir.BoolConst(value=v):
            return v, {}
        case ir.BoolSignal(name=n):
            return bool(state[n]), {n: state[n]}
        case ir.Pred(name=n, args=args):
            vals = tuple(_term(a, env) for a in args)
            have = state.get(n, ())
            key = vals[0] if len(vals) == 1 else vals
            shown = sorted((list(x) if isinstance(x, tuple) else x for x in have), key=repr)
            return key in set(have), {n: shown, "args": [_binding_value(v) for v in vals]}
        case ir.TermCompare(op=op, left=a, right=b):
            va, vb = _term(a, env), _term(b, env)
            return (va == vb) == (op == "=="), {"left": _binding_value(va),
                                                "right": _binding_value(vb)}
        case ir.Compare(op=op, left=a, right=b):
            read: dict = {}
            x, y = _number(a, state, read), _number(b, state, read)
            ok = {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y, "==": x == y,
                  "!=": x != y}[op]
            return ok, read
    raise TypeError(f"not an atom: {type(node).__name__}")


def _number(x, state, read) -> float:
    match x:
        case ir.Number(value=v):
            return v
        case ir.NumSignal(name=n):
            read[n] = state[n]
            return float(state[n])
        case ir.Arith(op=op, left=a, right=b):
            u, v = _number(a, state, read), _number(b, state, read)
            if op == "/":
                return u / v if v else (math.inf if u > 0 else -math.inf if u < 0 else math.nan)
            return {"+": u + v, "-": u - v, "*": u * v}[op]
        case ir.Neg(arg=a):
            return -_number(a, state, read)
        case ir.Abs(arg=a):
            return abs(_number(a, state, read))
    raise TypeError(f"not a number: {type(x).__name__}")


def _constants(node) -> set:
    out = set()
    match node:
        case ir.Pred(args=args):
            out.update(a.value for a in args if isinstance(a, ir.Value))
        case ir.TermCompare(left=a, right=b):
            out.update(t.value for t in (a, b) if isinstance(t, ir.Value))
    for c in ir.children(node):
        out |= _constants(c)
    return out


def _free(node) -> frozenset:
    match node:
        case ir.Pred(args=args):
            return frozenset(a.name for a in args if isinstance(a, ir.Var))
        case ir.TermCompare(left=a, right=b):
            return frozenset(t.name for t in (a, b) if isinstance(t, ir.Var))
        case ir.Quantifier(var=v, body=b):
            return _free(b) - {v}
    out: frozenset = frozenset()
    for c in ir.children(node):
        out |= _free(c)
    return out


def _depth(node) -> int:
    inner = max((_depth(c) for c in ir.children(node)), default=0)
    return inner + (1 if isinstance(node, ir.Quantifier) and node.domain is None else 0)


def _show(node) -> str:
    """A formula as text, for nodes without a span."""
    match node:
        case ir.BoolConst(value=v):
            return "true" if v else "false"
        case ir.BoolSignal(name=n):
            return n
        case ir.Pred(name=n, args=args):
            return f"{n}({', '.join(a.name if isinstance(a, ir.Var) else str(a.value) for a in args)})"
        case ir.Not(arg=a):
            return f"not {_show(a)}"
        case ir.And(args=xs):
            return "(" + " and ".join(_show(x) for x in xs) + ")"
        case ir.Or(args=xs):
            return "(" + " or ".join(_show(x) for x in xs) + ")"
    return type(node).__name__.lower()


def public(proof: dict) -> dict:
    """The proof without its links to the IR (for JSON and text output)."""
    out = {k: v for k, v in proof.items() if not k.startswith("_") and k != "children"}
    if "children" in proof:
        out["children"] = [public(c) for c in proof["children"]]
    return out
