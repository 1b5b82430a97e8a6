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

The rules themselves are runtime code (``_xp_*`` in rvspec/codegen/runtime.py), so
that a generated module's ``Monitor.explain`` runs them standalone; this module
encodes a formula as the tuples they read (``encode``) and links the proofs back
to the IR. Nothing here is used while checking: only once a violation is
reported, over the steps read again. The rules that verify these proofs are in
rvspec/semantics/explain.py and share no code with these.
"""

from __future__ import annotations

from rvspec.codegen import runtime
from rvspec.lang import ir

RULES = {"not": runtime._xp_not, "and": runtime._xp_and, "or": runtime._xp_or,
         "implies": runtime._xp_implies, "iff": runtime._xp_iff, "prev": runtime._xp_prev,
         "once": runtime._xp_once, "hist": runtime._xp_hist, "since": runtime._xp_since,
         "forall": runtime._xp_quantifier, "exists": runtime._xp_quantifier}

_KIND = {ir.Not: "not", ir.And: "and", ir.Or: "or", ir.Implies: "implies", ir.Iff: "iff",
         ir.Previously: "prev", ir.Once: "once", ir.Historically: "hist", ir.Since: "since"}


def encode(formula, spec_text: str | None = None) -> tuple[tuple, list]:
    """The formula as the runtime's tuples (kind, index, text, location, a, b, c), and
    the IR node of each index."""
    lines = spec_text.splitlines() if spec_text is not None else None
    nodes: list = []

    def text(node) -> str:
        span = node.span
        if span is None or lines is None or span.end_line > len(lines):
            return _show(node)
        if span.line == span.end_line:
            return lines[span.line - 1][span.column - 1:span.end_column - 1]
        parts = [lines[span.line - 1][span.column - 1:], *lines[span.line:span.end_line - 1],
                 lines[span.end_line - 1][:span.end_column - 1]]
        return " ".join(x.strip() for x in parts)

    def interval(iv):
        return None if iv is None else (iv.lo, iv.hi, iv.unit)

    def term(t):
        return ("v", t.name) if isinstance(t, ir.Var) else ("c", t.value)

    def num(x):
        match x:
            case ir.Number(value=v):
                return ("num", v)
            case ir.NumSignal(name=n):
                return ("sig", n)
            case ir.Arith(op=op, left=a, right=b):
                return ("arith", op, num(a), num(b))
            case ir.Neg(arg=a):
                return ("neg", num(a))
            case ir.Abs(arg=a):
                return ("abs", num(a))
        raise TypeError(f"not a number: {type(x).__name__}")

    def enc(node):
        k = len(nodes)
        nodes.append(node)
        head = (k, text(node), str(node.span) if node.span else None)
        match node:
            case ir.BoolConst(value=v):
                return ("const", *head, v)
            case ir.BoolSignal(name=n):
                return ("signal", *head, n)
            case ir.Pred(name=n, args=args):
                return ("pred", *head, n, tuple(term(a) for a in args))
            case ir.TermCompare(op=op, left=a, right=b):
                return ("tcmp", *head, op, term(a), term(b))
            case ir.Compare(op=op, left=a, right=b):
                return ("cmp", *head, op, num(a), num(b))
            case ir.And(args=xs) | ir.Or(args=xs):
                return (_KIND[type(node)], *head, tuple(enc(x) for x in xs))
            case ir.Not(arg=a) | ir.Previously(arg=a):
                return (_KIND[type(node)], *head, enc(a))
            case ir.Once(arg=a, interval=iv) | ir.Historically(arg=a, interval=iv):
                return (_KIND[type(node)], *head, enc(a), interval(iv))
            case ir.Implies(left=a, right=b) | ir.Iff(left=a, right=b):
                return (_KIND[type(node)], *head, enc(a), enc(b))
            case ir.Since(left=a, right=b, interval=iv):
                return ("since", *head, enc(a), enc(b), interval(iv))
            case ir.Quantifier(kind=kind, var=var, domain=domain, body=b):
                values = None if domain is None else tuple(d.value for d in domain)
                return (kind, *head, var, values, enc(b))
        raise TypeError(f"no explanation for {type(node).__name__}")

    return enc(formula), nodes


def lookback(formula) -> float:
    """How many steps before i the value of ``formula`` at i depends on (math.inf: all)."""
    return runtime._xp_lookback(encode(formula)[0])


class Explainer:
    """Proofs of one formula's values over ``states`` (step ``base + k`` at index k,
    ``lines[k]`` its trace line); right when the stretch starts at step 0 or at least
    ``lookback(formula)`` steps before the step proven, and ends there."""

    def __init__(self, formula, states, lines=None, base: int = 0, spec_text: str | None = None,
                 time_key: str = "time"):
        tree, self.nodes = encode(formula, spec_text)
        self.runtime = runtime._Explainer(tree, states, lines, base, RULES, time_key)

    def prove(self, step: int) -> dict:
        """A proof of the formula's value at ``step``, each node linked to its IR node
        (``_node``) and its binding (``_env``)."""
        proof = self.runtime.prove(step)
        todo = [proof]
        while todo:
            node = todo.pop()
            node["_node"] = self.nodes[node.pop("_index")]
            todo.extend(node.get("children", ()))
        return proof


def public(proof: dict) -> dict:
    """The proof without its links to the IR (for JSON and text output)."""
    return runtime._xp_public(proof)


def prove_mission_death(regex, states, lines, step: int, spec_text: str | None = None,
                        name: str = "mission") -> dict:
    """A proof that a mission dies at ``step`` (``states`` are steps 0..step): the runs
    alive after step-1 can go on only with the atoms of the positions that follow them
    (at step 0: the first positions), and each of those is false at ``step``. The
    children are the proofs of those atoms, linked to the IR (``_node``)."""
    from rvspec.semantics.glushkov import automaton

    aut = automaton(regex)
    explainers = [Explainer(f, states, lines, spec_text=spec_text) for f in aut.atoms]
    values = [ex.runtime.values(ex.runtime.formula) for ex in explainers]
    died, nexts = runtime._xp_mission_runs(aut.first, aut.follow, values, step)
    if died != step:
        raise ValueError(f"mission {name} does not die at step {step}")
    proof = runtime._xp_mission_proof(
        name, str(regex.span) if regex.span else None, step,
        None if lines is None else lines[step], [explainers[p].prove(step) for p in sorted(nexts)])
    proof["_node"] = regex
    return proof


def explain_at(formula, states, step: int, lines=None, spec_text: str | None = None,
               base: int = 0) -> dict:
    """The public proof of ``formula``'s value at ``step``, over ``states`` (step
    ``base + k`` at index k, ending at ``step``)."""
    return public(Explainer(formula, states, lines, base, spec_text).prove(step))


def _show(node) -> str:
    """A formula as text, for nodes without a span."""
    match node:
        case ir.BoolConst(value=v):
            return "true" if v else "false"
        case ir.BoolSignal(name=n):
            return n
        case ir.Pred(name=n, args=args):
            inner = ", ".join(a.name if isinstance(a, ir.Var) else str(a.value) for a in args)
            return f"{n}({inner})"
        case ir.Not(arg=a):
            return f"not {_show(a)}"
        case ir.And(args=xs):
            return "(" + " and ".join(_show(x) for x in xs) + ")"
        case ir.Or(args=xs):
            return "(" + " or ".join(_show(x) for x in xs) + ")"
    return type(node).__name__.lower()
