"""``rvspec lint``: warnings about specs that compile but are probably wrong.

Two families of findings, each placed at ``file:line:col``:

- names: an input or constant within one edit (or a letter's case) of another
  name, the rarer one reported (``eastwya`` next to ``eastway``); in a spec
  that declares no inputs, an input read only once. (Goals never read and
  reserved words as names are compile errors, reported with exit status 2.)
- properties, decided by exploring their finite state space: a property that
  can never hold, one that holds on every trace, an implication whose
  antecedent can never hold, and one that fails whenever its antecedent holds
  (the paper's printed ``forall X. visit(X) -> not once visit(X)``).

How properties are decided. Each property is evaluated step by step over an
abstract state: one entry per temporal operator (the previous value for
``previously``; one Boolean for unbounded ``once``/``historically``/``since``;
the last ``hi`` steps for a step-bounded window, the last ``lo`` steps and one
Boolean for ``[lo:]``). From the initial state, every valuation of the atoms
is tried at every reachable state (breadth-first, each state once), which
visits exactly the (state, valuation) pairs some trace reaches. The atoms are
the Boolean signals, the predicate atoms (each ``p(c)`` present or not) and the
numeric signals, each at the constants it is compared with, between them and
beyond them: exact for comparisons of one signal with a constant. Quantifiers
over a finite domain are expanded; those over every value range over the
spec's constants plus one fresh value per quantifier (the small universe the
reference semantics uses): a witness found is a real trace, while "on every
trace" is then decided over that universe. Not decided (and said so): time
intervals (``[1s:2s]``), comparisons with arithmetic or between two signals,
missions, and properties with more than MAX_VALUATIONS valuations or
MAX_STATES states.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from rvspec.lang import ir
from rvspec.lang.build import build
from rvspec.lang.passes import desugar
from rvspec.lang.passes.resolve import resolve

MAX_VALUATIONS = 4096  # atom valuations tried per state
MAX_STATES = 20_000  # abstract states explored per property
MAX_WORK = 200_000  # (state, valuation) evaluations per property


@dataclass(frozen=True)
class Finding:
    """One warning, at a place in a spec."""

    file: str
    line: int | None
    column: int | None
    message: str

    def format(self) -> str:
        where = ":".join(str(p) for p in (self.file, self.line, self.column) if p is not None)
        return f"{where}: warning: {self.message}"


def lint_text(text: str, path: str = "<spec>") -> tuple[list[Finding], list[str]]:
    """(findings, notes) for a spec's text; notes say what was not decided.
    A spec that does not compile raises its SpecError."""
    spec_file = build(text, path)
    spec = resolve(spec_file, text)
    desugar.optimize(spec)  # the errors the later passes find (division by zero)
    findings = _name_findings(spec_file, spec)
    notes: list[str] = []
    for prop in spec.properties:
        found, note = _property_findings(prop, text)
        findings.extend(found)
        if note:
            notes.append(f"{prop.span}: note: {prop.name}: not decided: {note}")
    findings.sort(key=lambda f: (f.line or 0, f.column or 0, f.message))
    return findings, notes


# ------------------------------------------------------------------ names


def _osa_distance(a: str, b: str) -> int:
    """Edit distance with adjacent transpositions (optimal string alignment)."""
    prev2, prev = None, list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i] + [0] * len(b)
        for j, cb in enumerate(b, 1):
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb))
            if i > 1 and j > 1 and ca == b[j - 2] and a[i - 2] == cb:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        prev2, prev = prev, cur
    return prev[-1]


def _near(a: str, b: str) -> bool:
    if min(len(a), len(b)) < 3:  # A/B, R1/R2, x/y: short names are near by nature
        return False
    return a.casefold() == b.casefold() or _osa_distance(a, b) <= 1


def _uses(spec: ir.Spec) -> tuple[dict[str, list], dict[str, list]]:
    """Occurrences (spans) of each input name and each constant, in the
    resolved properties and missions."""
    inputs: dict[str, list] = {}
    constants: dict[str, list] = {}
    roots = [p.formula for p in spec.properties] + [m.regex for m in spec.missions]
    for node in _distinct_nodes(roots):
        match node:
            case ir.BoolSignal(name=n) | ir.NumSignal(name=n):
                inputs.setdefault(n, []).append(node.span)
            case ir.Pred(name=n, args=args):
                inputs.setdefault(n, []).append(node.span)
                for a in args:
                    if isinstance(a, ir.Value) and isinstance(a.value, str):
                        constants.setdefault(a.value, []).append(a.span or node.span)
            case ir.TermCompare(left=l, right=r):
                for a in (l, r):
                    if isinstance(a, ir.Value) and isinstance(a.value, str):
                        constants.setdefault(a.value, []).append(a.span or node.span)
            case ir.Quantifier(domain=domain):
                for v in domain if isinstance(domain, tuple) else ():
                    if isinstance(v.value, str):
                        constants.setdefault(v.value, []).append(v.span)
    return inputs, constants


def _distinct_nodes(roots):
    """Each node object under ``roots`` once (an iterative walk: no recursion)."""
    seen: set[int] = set()
    stack = list(roots)
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        yield node
        stack.extend(ir.children(node))


def _name_findings(spec_file: ir.SpecFile, spec: ir.Spec) -> list[Finding]:
    inputs, constants = _uses(spec)
    declared_inputs = {d.name: d for d in spec.declared or ()}
    declared_values = {str(v.value) for item in spec_file.items
                       if isinstance(item, ir.DomainDecl) for v in item.values}
    out: list[Finding] = []

    def at(span, message):
        out.append(Finding(span.file, span.line, span.column, message) if span
                   else Finding(spec.path, None, None, message))

    for kind, uses, declared in (("input", inputs, set(declared_inputs)),
                                 ("constant", constants, declared_values)):
        for a, b in _near_pairs(uses, declared):
            # Report the rarer one (the later one on a tie): the likely typo.
            rare, common = sorted((a, b), key=lambda n: (len(uses[n]), _latest(uses[n])))
            if rare in declared and common not in declared:
                rare, common = common, rare
            times = len(uses[common])
            at(min(uses[rare], key=_order),
               f"{kind} '{rare}' is close to '{common}' (used {times} time"
               f"{'' if times == 1 else 's'}): a typo?")
    if spec.declared is None:  # with declarations, a misspelt name is already an error
        for name in sorted(inputs):
            if len(inputs[name]) == 1:
                at(inputs[name][0], f"input '{name}' is read only once: a typo? (declare the "
                   "spec's inputs, e.g. 'input x: number', to have every name checked)")
    return out


def _near_pairs(names, declared) -> list[tuple[str, str]]:
    """The pairs of near names, one of them at least not declared. Names one
    edit apart share a variant with one letter deleted (a transposition too),
    so only names sharing a variant are compared: no n*n over a large domain."""
    variants: dict[str, set[str]] = {}
    for name in names:
        folded = name.casefold()
        for v in {folded} | {folded[:i] + folded[i + 1:] for i in range(len(folded))}:
            variants.setdefault(v, set()).add(name)
    pairs = set()
    for name in names:
        if name in declared:
            continue
        folded = name.casefold()
        for v in {folded} | {folded[:i] + folded[i + 1:] for i in range(len(folded))}:
            for other in variants.get(v, ()):
                if other != name and _near(name, other):
                    pairs.add(tuple(sorted((name, other))))
    return sorted(pairs)


def _latest(spans) -> tuple[int, int]:
    """Sorts the latest occurrence first."""
    line, col = max(_order(s) for s in spans)
    return (-line, -col)


def _order(span):
    return (span.line, span.column) if span else (0, 0)


# ------------------------------------------------------------------ properties


class Undecided(Exception):
    """The property is outside what the exploration decides exactly."""


def _property_findings(prop: ir.Property, text: str) -> tuple[list[Finding], str | None]:
    formula = desugar.fold_constants(desugar.expand_domains(prop.formula, limit=math.inf))
    try:
        universe = _universe(formula)
        formula = _expand_all(formula, universe)
        pairs = _implications(prop.formula, universe)
        roots = [formula] + [x for pair in pairs for x in pair] + [ir.And(pair) for pair in pairs]
        ever_true, ever_false = _explore(roots)
    except Undecided as e:
        return [], str(e)
    span = prop.span
    here = (span.file, span.line, span.column) if span else (prop.name, None, None)
    found: list[Finding] = []
    n = len(pairs)
    for k, (a, _) in enumerate(pairs):
        a_src = _source(a, text)
        if not ever_true[1 + 2 * k]:
            found.append(Finding(*_place(a, here), f"property {prop.name}: its antecedent "
                                 f"{a_src} can never hold, so the property holds vacuously"))
        elif not ever_true[1 + 2 * n + k]:
            found.append(Finding(*_place(a, here), f"property {prop.name} fails at every step "
                                 f"where its antecedent {a_src} holds: it can hold only on "
                                 "traces where the antecedent never does"))
    if found:
        return found[:1], None
    if not ever_true[0]:
        found.append(Finding(*here, f"property {prop.name} can never hold: every trace "
                             "violates it at its first step"))
    elif not ever_false[0]:
        found.append(Finding(*here, f"property {prop.name} holds on every trace: it checks "
                             "nothing"))
    return found, None


def _place(node, default):
    s = node.span
    return (s.file, s.line, s.column) if s else default


def _source(node, text: str) -> str:
    s = node.span
    lines = text.splitlines()
    if s is None or s.line != s.end_line or s.line > len(lines):
        return "(the left side of '->')"
    return "'" + lines[s.line - 1][s.column - 1: s.end_column - 1] + "'"


def _universe(formula) -> list[ir.Value]:
    """The spec's constants and one fresh value per quantifier over every value."""
    constants: dict = {}
    depth = 0
    for node in _distinct_nodes([formula]):
        match node:
            case ir.Pred(args=args):
                for a in args:
                    if isinstance(a, ir.Value):
                        constants[a.value] = None
            case ir.TermCompare(left=l, right=r):
                for a in (l, r):
                    if isinstance(a, ir.Value):
                        constants[a.value] = None
            case ir.Quantifier(domain=None):
                depth += 1
    # A fresh value is a name no spec can write (it holds a space).
    fresh = [ir.Value(f"fresh value {k + 1}") for k in range(depth)]
    return [ir.Value(v) for v in sorted(constants, key=repr)] + fresh


def _expand_all(node, universe):
    """Quantifiers over every value, expanded over ``universe``."""
    node = desugar.map_children(node, lambda c: _expand_all(c, universe))
    if isinstance(node, ir.Quantifier):
        cases = tuple(desugar.substitute(node.body, node.var, v) for v in universe)
        node = (ir.And if node.kind == "forall" else ir.Or)(cases, span=node.span)
    return desugar.fold_constants(node)


def _implications(formula, universe) -> list[tuple]:
    """The (antecedent, consequent) pairs of a property that is an implication,
    possibly under ``forall`` (one pair per value)."""
    match formula:
        case ir.Implies(left=a, right=b):
            return [(_expand_all(a, universe), _expand_all(b, universe))]
        case ir.Quantifier(kind="forall", var=var, domain=domain, body=body):
            values = universe if domain is None else domain
            out = []
            for v in values:
                out.extend(_implications(desugar.substitute(body, var, v), universe))
            return out
    return []


# -- the exploration


def _atoms_and_temporals(roots):
    atoms: dict = {}  # atom node -> None, in order
    numeric: dict[str, set[float]] = {}
    temporals: list = []
    index: dict[int, int] = {}
    for node in _distinct_nodes(roots):
        match node:
            case ir.BoolSignal() | ir.Pred():
                atoms[node] = None
            case ir.Compare(left=ir.NumSignal(name=n), right=ir.Number(value=c)) | \
                    ir.Compare(left=ir.Number(value=c), right=ir.NumSignal(name=n)):
                numeric.setdefault(n, set()).add(c)
            case ir.Compare():
                raise Undecided("a comparison with arithmetic or between two signals")
            case ir.TermCompare():
                raise Undecided("a comparison of values left after expansion")
            case ir.Once(interval=i) | ir.Historically(interval=i) | ir.Since(interval=i) \
                    if i is not None and i.unit == "seconds":
                raise Undecided("a time interval (the trace's clock is not explored)")
            case ir.Previously() | ir.Once() | ir.Historically() | ir.Since():
                index[id(node)] = len(temporals)
                temporals.append(node)
    return list(atoms), numeric, temporals, index


def _sample_points(constants: set[float]) -> list[float]:
    cs = sorted(constants)
    points = [cs[0] - 1.0] + cs + [cs[-1] + 1.0]
    points += [(a + b) / 2 for a, b in itertools.pairwise(cs)]
    return sorted(set(points))


def _initial(node):
    match node:
        case ir.Previously():
            return None
        case _ if node.interval is None:
            return False if not isinstance(node, ir.Historically) else True
        case _ if node.interval.hi is None:
            return (False, ())  # H at the step leaving the window, the last lo steps
    return ()  # the last hi steps


def _explore(roots) -> tuple[list[bool], list[bool]]:
    """For each root: whether some reachable step makes it true, and false."""
    atoms, numeric, temporals, index = _atoms_and_temporals(roots)
    names = sorted(numeric)
    choices = [(False, True)] * len(atoms) + [_sample_points(numeric[n]) for n in names]
    count = 1
    for c in choices:
        count *= len(c)
        if count > MAX_VALUATIONS:
            raise Undecided(f"more than {MAX_VALUATIONS} valuations of its atoms")
    valuations = list(itertools.product(*choices))
    atom_ids = {a: k for k, a in enumerate(atoms)}  # by value: equal atoms are one atom
    num_ids = {n: len(atoms) + k for k, n in enumerate(names)}
    ever_true = [False] * len(roots)
    ever_false = [False] * len(roots)
    start = (True, tuple(_initial(t) for t in temporals))
    seen = {start}
    frontier = [start]
    work = 0
    while frontier:
        nxt = []
        for first, state in frontier:
            for val in valuations:
                work += 1
                if work > MAX_WORK:
                    raise Undecided(f"more than {MAX_WORK} steps to explore")
                step = _Step(first, state, val, atom_ids, num_ids, index)
                for k, r in enumerate(roots):
                    if step.value(r):
                        ever_true[k] = True
                    else:
                        ever_false[k] = True
                for t in temporals:  # every operator's next state, read or not
                    step.value(t)
                new = (False, tuple(step.new[i] for i in range(len(temporals))))
                if new not in seen:
                    if len(seen) >= MAX_STATES:
                        raise Undecided(f"more than {MAX_STATES} states")
                    seen.add(new)
                    nxt.append(new)
        frontier = nxt
    return ever_true, ever_false


class _Step:
    """One step from an abstract state under one valuation of the atoms."""

    def __init__(self, first, state, val, atom_ids, num_ids, index):
        self.first, self.state, self.val = first, state, val
        self.atom_ids, self.num_ids, self.index = atom_ids, num_ids, index
        self.memo: dict[int, bool] = {}
        self.new: dict[int, object] = {}

    def value(self, node) -> bool:
        known = self.memo.get(id(node))
        if known is None:
            known = self.memo[id(node)] = self._value(node)
        return known

    def _value(self, node) -> bool:
        match node:
            case ir.BoolConst(value=v):
                return v
            case ir.BoolSignal() | ir.Pred():
                return self.val[self.atom_ids[node]]
            case ir.Compare(op=op, left=a, right=b):
                x = self.val[self.num_ids[a.name]] if isinstance(a, ir.NumSignal) else a.value
                y = self.val[self.num_ids[b.name]] if isinstance(b, ir.NumSignal) else b.value
                return desugar._CMP[op](x, y)
            case ir.Not(arg=a):
                return not self.value(a)
            case ir.And(args=xs):
                return all([self.value(x) for x in xs])  # all evaluated: their states advance
            case ir.Or(args=xs):
                return any([self.value(x) for x in xs])
            case ir.Implies(left=a, right=b):
                va, vb = self.value(a), self.value(b)
                return (not va) or vb
            case ir.Iff(left=a, right=b):
                return self.value(a) == self.value(b)
            case ir.Previously(arg=a):
                k = self.index[id(node)]
                self.new[k] = self.value(a)
                old = self.state[k]
                return False if self.first else bool(old)
            case ir.Once(arg=a, interval=i):
                return self._since(node, True, self.value(a), i)
            case ir.Historically(arg=a, interval=i):
                # historically a = not (true since not a), over the same window
                return not self._since(node, True, not self.value(a), i, negated=True)
            case ir.Since(left=a, right=b, interval=i):
                return self._since(node, self.value(a), self.value(b), i)
        raise Undecided(f"{type(node).__name__} is not explored")

    def _since(self, node, a: bool, b: bool, interval, negated: bool = False) -> bool:
        k = self.index[id(node)]
        old = self.state[k]
        if interval is None:
            if negated:  # the slot holds historically's value; since's is its negation
                old = not old
            v = b or (a and bool(old))
            self.new[k] = (not v) if negated else v
            return v
        lo, hi = int(interval.lo), interval.hi
        if hi is None:
            # a since[lo:] b = H(n - lo) and a at every step after it, where H
            # is the plain since: the state keeps H at the step just before the
            # window and the window's (a, b) pairs (distances lo .. 1).
            h_before, window = old
            if lo == 0:
                v = b or (a and h_before)
                self.new[k] = (v, ())
            elif len(window) < lo:  # no step lies lo steps back yet
                v = False
                self.new[k] = (h_before, window + ((a, b),))
            else:
                a0, b0 = window[0]
                h = b0 or (a0 and h_before)
                v = h and a and all(x for x, _ in window[1:])
                self.new[k] = (h, window[1:] + ((a, b),))
            return v
        hi = int(hi)
        pairs = old + ((a, b),)  # distances len(old) .. 0
        n = len(pairs)
        v = False
        for d in range(lo, min(hi, n - 1) + 1):
            j = n - 1 - d
            if pairs[j][1] and all(x for x, _ in pairs[j + 1:]):
                v = True
                break
        self.new[k] = pairs[-hi:] if hi > 0 else ()
        return v


__all__ = ["Finding", "lint_text"]
