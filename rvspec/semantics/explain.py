"""The proof rules of the language: a checker for explanations of verdicts.

A proof node claims "formula f has value v at step i (under a binding)"; it
is valid when its children are valid and make the claim follow by one of the
rules below, each read off the reference semantics (rvspec/semantics/reference.py):

  atom        the atom, evaluated on step i of the trace, has value v; the
              node's ``values`` are what the trace holds there
  not f       f at i with the other value
  and         true: every operand true at i; false: one operand false at i
  or          true: one operand true at i; false: every operand false at i
  implies     true: the left false or the right true at i; false: both, left
              true and right false
  iff         both sides at i, equal (true) or different (false)
  previously  true: f true at i-1; false: i = 0 (no children) or f false at i-1
  once[I]     true: f true at one j of the window of i; false: f false at
              every j of the window
  historically[I]  dual of once
  a since[I] b     true: b true at one j of the window and a true at every
              step of (j, i]; false: b false at every step j of the window
              with j >= k, and (if the window has steps before k) a false at
              k, for one k <= i
  forall X    true: the body true for every value of the universe; false:
              the body false for one value (the witness)
  exists X    dual of forall
where the window of i holds the steps j <= i with lo <= d(i, j) <= hi, and the
universe of a quantifier without a domain is every value in the trace up to
step i or in the formula, plus one fresh value per nesting level.

``check(proof, formula, trace)`` raises ProofError at the first node that is
not valid. The producer of proofs (rvspec/codegen/explain.py) shares none of
this code.
"""

from __future__ import annotations

import math

from rvspec.lang import ir
from rvspec.semantics import reference


class ProofError(Exception):
    """A proof that does not prove what it claims."""


class _Other:
    def __init__(self, k):
        self.k = k

    def __eq__(self, other):
        return isinstance(other, _Other) and other.k == self.k

    def __hash__(self):
        return hash(("other", self.k))


def check(proof: dict, formula: ir.Formula, trace: list[dict], time_key: str = "time") -> None:
    """Verify ``proof`` (as produced with its ``_node`` links) of ``formula`` on
    ``trace`` (the steps from 0); its root's value must be the reference verdict."""
    if proof.get("_node") is not formula:
        raise ProofError("the root does not prove the formula")
    step = proof["step"]
    verdict = reference.evaluate(formula, trace[:step + 1])[step]
    if proof["value"] != verdict:
        raise ProofError(f"the root claims {proof['value']} at step {step}; the verdict is "
                         f"{verdict}")
    _Checker(formula, trace, time_key).node(proof, formula, step, {})


def check_mission(proof: dict, regex: ir.Regex, trace: list[dict]) -> None:
    """Verify a proof that a mission dies at its step: alive before it and dead after it
    by the reference semantics (rvspec/semantics/regex_reference.py), and a valid proof
    that the atom of every letter the runs alive before the step could read next is
    false at the step (the derivatives' letters, not the position automaton's)."""
    from rvspec.semantics import regex_reference as rr

    step = proof["step"]
    if proof.get("_node") is not regex or proof["value"] is not False:
        raise ProofError("the root does not prove that this mission dies")
    initial, after = rr.statuses(regex, trace[:step + 1])
    if after[step].alive or not (initial if step == 0 else after[step - 1]).alive:
        raise ProofError(f"the mission does not die at step {step}")
    lin = rr._Linearise()
    terms = frozenset((lin.mission(regex),))
    ev = reference.Evaluator(trace[:step + 1])
    for i in range(step):
        holding = [p for p in range(len(lin.atoms)) if ev.holds(lin.atoms[p], i)]
        terms = frozenset(d for t in terms for p in holding for d in rr._derive(t, p))
    nexts = {p for p in range(len(lin.atoms)) if any(rr._derive(t, p) for t in terms)}
    kids = proof.get("children", [])
    for p in nexts:
        if not any(c.get("_node") is lin.atoms[p] for c in kids):
            raise ProofError(f"atom {p} of the mission could come next: its proof is missing")
    for c in kids:
        if c["step"] != step or c["value"] is not False:
            raise ProofError("a child is not an atom false at the step")
        check(c, c["_node"], trace)


class _Checker:
    def __init__(self, formula, trace, time_key):
        self.root, self.trace, self.time_key = formula, trace, time_key

    def fail(self, node, why):
        raise ProofError(f"{node.get('formula')!r} at step {node.get('step')}: {why}")

    def node(self, p: dict, f, i: int, env: dict) -> None:
        if p.get("_node") is not f:
            self.fail(p, "cites a subformula the rule does not use here")
        if p.get("step") != i:
            self.fail(p, f"cites step {p.get('step')} where the rule needs step {i}")
        if not 0 <= i < len(self.trace):
            self.fail(p, "cites a step outside the trace")
        v = p["value"]
        kids = p.get("children", [])
        match f:
            case ir.BoolConst() | ir.BoolSignal() | ir.Pred() | ir.Compare() | ir.TermCompare():
                self.atom(p, f, i, env)
            case ir.Not(arg=a):
                self.expect(p, kids, [(a, i, not v)], env)
            case ir.And(args=xs) | ir.Or(args=xs):
                all_of = v == isinstance(f, ir.And)  # and true / or false: every operand
                if all_of:
                    self.expect(p, kids, [(x, i, v) for x in xs], env)
                else:
                    self.one_of(p, kids, [(x, i, v) for x in xs], env)
            case ir.Implies(left=a, right=b):
                if v:
                    self.one_of(p, kids, [(a, i, False), (b, i, True)], env)
                else:
                    self.expect(p, kids, [(a, i, True), (b, i, False)], env)
            case ir.Iff(left=a, right=b):
                if len(kids) != 2:
                    self.fail(p, "iff needs both sides")
                self.node(kids[0], a, i, env)
                self.node(kids[1], b, i, env)
                if (kids[0]["value"] == kids[1]["value"]) != v:
                    self.fail(p, "the sides' values do not give this value")
            case ir.Previously(arg=a):
                if i == 0 and not v:
                    if kids:
                        self.fail(p, "at step 0 previously is false without children")
                elif i == 0:
                    self.fail(p, "previously cannot be true at step 0")
                else:
                    self.expect(p, kids, [(a, i - 1, v)], env)
            case ir.Once(arg=a, interval=iv) | ir.Historically(arg=a, interval=iv):
                window = self.window(iv, i)
                every = v == isinstance(f, ir.Historically)
                if every:
                    self.expect(p, kids, [(a, j, v) for j in sorted(window)], env)
                else:
                    self.one_of(p, kids, [(a, j, v) for j in window], env)
            case ir.Since(left=a, right=b, interval=iv):
                self.since(p, f, i, env, kids, a, b, iv)
            case ir.Quantifier():
                self.quantifier(p, f, i, env, kids)
            case _:
                self.fail(p, f"no proof rule for {type(f).__name__}")

    # ---------------------------------------------------------------- rules

    def expect(self, p, kids, claims, env):
        """The children are exactly these (subformula, step, value) claims, in order."""
        if len(kids) != len(claims):
            self.fail(p, f"the rule needs {len(claims)} children, the proof has {len(kids)}")
        for c, (g, j, val) in zip(kids, claims, strict=True):
            if c["value"] != val:
                self.fail(c, f"the rule needs the value {val}")
            self.node(c, g, j, env)

    def one_of(self, p, kids, claims, env):
        """One child, proving one of these claims."""
        if len(kids) != 1:
            self.fail(p, "the rule needs one child")
        c = kids[0]
        for g, j, val in claims:
            if c.get("_node") is g and c.get("step") == j and c["value"] == val:
                self.node(c, g, j, env)
                return
        self.fail(c, "does not prove what the rule needs")

    def since(self, p, f, i, env, kids, a, b, iv):
        window = self.window(iv, i)
        if p["value"]:
            if not kids:
                self.fail(p, "since true needs children")
            j = kids[0]["step"]
            if j not in window:
                self.fail(kids[0], "lies outside the window")
            self.expect(p, kids, [(b, j, True)] + [(a, m, True) for m in range(j + 1, i + 1)],
                        env)
            return
        lefts = [c for c in kids if c.get("_node") is a]
        if len(lefts) > 1:
            self.fail(p, "since false cites the left operand at most once")
        k = lefts[0]["step"] if lefts else -1
        if lefts:
            if not k <= i:
                self.fail(lefts[0], "lies after the step")
            if not any(j < k for j in window):
                self.fail(lefts[0], "is not needed: no step of the window lies before it")
        claims = ([(a, k, False)] if lefts else []) + [
            (b, j, False) for j in sorted(window) if j >= k]
        self.expect(p, kids, claims, env)

    def quantifier(self, p, f, i, env, kids):
        values = ([d.value for d in f.domain] if f.domain is not None
                  else self.universe(i))
        v = p["value"]
        every = (f.kind == "forall") == v
        bound = []
        for c in kids:
            if set(c.get("binding", {})) != {f.var}:
                self.fail(c, f"a child of {f.kind} binds {f.var}, and nothing else")
            x = c["binding"][f.var]
            bound.append(_Other(x["fresh"]) if isinstance(x, dict) else x)
        if every:
            if len(bound) != len(values) or set(map(_hashable, bound)) != set(
                    map(_hashable, values)):
                self.fail(p, f"{f.kind} {'true' if v else 'false'} needs the body for every "
                          "value of the universe")
        elif len(kids) != 1 or (f.domain is not None and bound[0] not in values):
            self.fail(p, f"{f.kind} needs one binding")
        elif f.domain is None and isinstance(bound[0], _Other) and bound[0] not in values:
            self.fail(p, "binds a fresh value the universe does not have")
        for c, x in zip(kids, bound, strict=True):
            if c["value"] != v:
                self.fail(c, f"the rule needs the value {v}")
            self.node(c, f.body, i, {**env, f.var: x})

    def universe(self, i) -> list:
        seen = set()
        for state in self.trace[:i + 1]:
            for v in state.values():
                if isinstance(v, (set, frozenset, list, tuple)):
                    for x in v:
                        seen.update(x if isinstance(x, tuple) else (x,))
        seen |= _spec_constants(self.root)
        return list(seen) + [_Other(k) for k in range(_nesting(self.root))]

    def window(self, iv, i) -> list[int]:
        if iv is None:
            return list(range(i + 1))
        hi = math.inf if iv.hi is None else iv.hi

        def clock(j):
            return float(self.trace[j][self.time_key]) if iv.unit == "seconds" else float(j)

        return [j for j in range(i + 1) if iv.lo <= clock(i) - clock(j) <= hi]

    # ---------------------------------------------------------------- leaves

    def atom(self, p, f, i, env):
        if not p.get("atom") or p.get("children"):
            self.fail(p, "an atom is a leaf marked atom")
        state = self.trace[i]

        def term(t):
            return env[t.name] if isinstance(t, ir.Var) else t.value

        shown = p.get("values", {})
        match f:
            case ir.BoolConst(value=c):
                truth = c
            case ir.BoolSignal(name=n):
                truth = bool(state[n])
                if shown.get(n) != state[n]:
                    self.fail(p, f"reports {n} = {shown.get(n)!r}; the trace has {state[n]!r}")
            case ir.Pred(name=n, args=args):
                vals = tuple(term(a) for a in args)
                have = set(state.get(n, ()))
                truth = (vals[0] if len(vals) == 1 else vals) in have
                listed = {tuple(x) if isinstance(x, list) else x for x in shown.get(n, ())}
                if listed != have:
                    self.fail(p, f"reports the tuples of {n} the trace does not have")
            case ir.TermCompare(op=op, left=a, right=b):
                truth = (term(a) == term(b)) == (op == "==")
            case ir.Compare(op=op, left=a, right=b):
                for name in _signals(f):
                    if shown.get(name) != state[name]:
                        self.fail(p, f"reports {name} = {shown.get(name)!r}; the trace has "
                                  f"{state[name]!r}")
                ev = reference.Evaluator([state])
                truth = ev.holds(f, 0)
        if truth != p["value"]:
            self.fail(p, f"the atom is {truth} on the trace")


def _hashable(v):
    return v


def _signals(node) -> set:
    if isinstance(node, ir.NumSignal):
        return {node.name}
    out = set()
    for c in ir.children(node):
        out |= _signals(c)
    return out


def _spec_constants(node) -> set:
    out = set()
    if isinstance(node, ir.Pred):
        out.update(a.value for a in node.args if isinstance(a, ir.Value))
    elif isinstance(node, ir.TermCompare):
        out.update(t.value for t in (node.left, node.right) if isinstance(t, ir.Value))
    elif isinstance(node, ir.Quantifier) and node.domain is not None:
        out.update(d.value for d in node.domain)
    for c in ir.children(node):
        out |= _spec_constants(c)
    return out


def _nesting(node) -> int:
    below = max((_nesting(c) for c in ir.children(node)), default=0)
    return below + (isinstance(node, ir.Quantifier) and node.domain is None)
