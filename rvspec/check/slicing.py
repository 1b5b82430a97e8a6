"""``rvspec check --jobs N``: a trace checked in N slices, in parallel, by the value of a
top-level ``forall`` variable; the merged report equals the unsliced one.

Slicing plan (static, from the spec). Every checked item must be a property whose formula
starts with ``forall X`` over every value (a block ``forall X, Y.`` may be sliced by any of its
variables). For the chosen variable X:
- an *X-atom* is a predicate atom with X (not shadowed by an inner quantifier) among its
  arguments; ``positions[p]`` are the argument positions where X stands in some X-atom of p;
- every other predicate atom is a *shared pattern*: its constants, with a wildcard for each
  variable;
- ``constants`` are all the constants of the properties;
- a comparison of X with another variable (``X == Y``, ``X != Y``) is refused, and so is a
  predicate read with X and also with any value at all (a pattern of wildcards only).

Routing (per event ``p(t)`` of a step, in every worker alike): the event's *keys* are
``t[i]`` for i in ``positions[p]``; it is *shared* if it matches a shared pattern of p.
- no keys other than constants: to every slice if shared or keyed (by constants only); an
  event read by no atom at all goes to slice 0 only (so that the monitor still validates it);
- keys not constants, all hashing to one slice k, not shared and no constant key: to slice k;
- anything else (a shared event with a non-constant key, keys of two slices, or a constant
  and a non-constant key) cannot be sliced: the check falls back to the unsliced one and says so.
Every step is kept in every slice (with its Boolean and numeric signals and its time), so
step indices, trace lines, ``previously`` and bounded operators count the same steps.

Why this is sound. Write the property as ``forall X. phi(X)``; over every value it is the
conjunction over all values w of phi(w), including values that never occur (fresh). phi(w) at
a step reads only (a) events with w as a key (X-atoms under X = w match only tuples with w at
X's positions, whatever the inner variables are bound to), (b) shared events, and (c) signals,
time, and comparisons of w with constants. Let S_k be slice k.
1. w hashes to k (and is no constant): every event of (a) goes to k (its non-constant keys all
   hash to k, else the check falls back), every shared event goes to every slice, and signals
   are kept: phi(w) on S_k equals phi(w) on the whole trace, at every step.
2. w is a constant of the spec: events keyed by w go to every slice (a key that is a constant
   never travels with a non-constant key), so phi(w) on every S_k equals phi(w) on the trace.
3. w hashes elsewhere (and is no constant): no event in S_k has w as a key (events in S_k with
   non-constant keys have all of them in k). So under X = w every X-atom is false on S_k at
   every step, as it is on the whole trace under X = u for a fresh value u; shared events and
   signals are the same in S_k and in the trace; and w, u are both unequal to every constant,
   while X is compared with no other variable. By induction on phi, phi(w) on S_k equals
   phi(u) on the trace.
So the verdict on S_k at step i is a conjunction of conjuncts of the unsliced verdict at i (the
phi(w) of 1 and 2, and phi(u) for 3), and over all k they include every conjunct (every value
hashes somewhere). Hence the unsliced property fails at step i iff some slice fails at i: the
earliest violation over the slices is the unsliced one, at the same step, time and line.
Several properties are sliced by one routing: the union of their positions, patterns and
constants; each argument above holds for each property with these larger sets (more constants
and more shared events only move values from case 3 to case 2 and events to more slices).
A witness (the value that falsifies the property) from a slice is a value of case 1 or 2, or a
value of case 3 standing for a fresh one: merging takes the earliest step's result and, among
slices failing at that step, the witness first in the unsliced monitor's order (a seen value,
smallest first, before "any value not seen so far"). A value given as quoted text that reads as
a number would be ordered as a number here: the one case where the two may name different
(equally falsifying) values.
"""

from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass, field

from rvspec.errors import SpecError, TraceError
from rvspec.lang import ir


class SliceRefused(Exception):
    """The spec (or, found while reading, the trace) cannot be sliced soundly."""


@dataclass(frozen=True)
class SlicePlan:
    """What routing needs to know of the spec (see the module docstring)."""

    variables: dict[str, str]  # property -> the variable it is sliced by
    positions: dict[str, frozenset[int]] = field(default_factory=dict)
    shared: dict[str, tuple[tuple, ...]] = field(default_factory=dict)  # None: any value
    constants: frozenset = frozenset()
    arities: dict[str, int] = field(default_factory=dict)


# ---------------------------------------------------------------- the plan


def _where(node: ir.Node) -> str:
    return f" (at {node.span})" if node.span else ""


def _leading_foralls(formula: ir.Node) -> tuple[list[str], ir.Node]:
    names = []
    while isinstance(formula, ir.Quantifier) and formula.kind == "forall" \
            and formula.domain is None:
        names.append(formula.var)
        formula = formula.body
    return names, formula


def _analyse(formula: ir.Node, var: str):
    """(positions, shared patterns, constants, atoms with var) of ``formula`` for slicing by
    ``var``; raises SliceRefused for a comparison of var with another variable."""
    positions: dict[str, set[int]] = {}
    shared: dict[str, set[tuple]] = {}
    constants: set = set()
    first_atom: dict[str, ir.Node] = {}

    def term_is_var(t, bound_inner):
        return isinstance(t, ir.Var) and t.name == var and not bound_inner

    def walk(node, shadowed: bool):
        match node:
            case ir.Quantifier(var=v, body=body, domain=domain):
                if isinstance(domain, tuple):
                    constants.update(d.value for d in domain)
                walk(body, shadowed or v == var)
            case ir.Pred(name=name, args=args):
                for a in args:
                    if isinstance(a, ir.Value):
                        constants.add(a.value)
                at = [i for i, a in enumerate(args) if term_is_var(a, shadowed)]
                if at:
                    positions.setdefault(name, set()).update(at)
                    first_atom.setdefault(name, node)
                else:
                    shared.setdefault(name, set()).add(
                        tuple(a.value if isinstance(a, ir.Value) else None for a in args))
            case ir.TermCompare(left=left, right=right):
                for a, b in ((left, right), (right, left)):
                    if isinstance(a, ir.Value):
                        constants.add(a.value)
                    if term_is_var(a, shadowed) and isinstance(b, ir.Var) and b.name != var:
                        raise SliceRefused(
                            f"it compares {var} with the variable {b.name}{_where(node)}: "
                            f"which values of {b.name} matter would then depend on {var}")
            case _:
                for child in ir.children(node):
                    walk(child, shadowed)

    names, body = _leading_foralls(formula)
    # the leading foralls commute; the innermost of a name binds it in the body
    walk(body, False)
    if not positions:
        raise SliceRefused(f"no predicate takes {var}, so there is nothing to slice by")
    for name, patterns in shared.items():
        arity = len(next(iter(patterns)))
        if name in positions and (None,) * arity in patterns:
            raise SliceRefused(
                f"the predicate {name} is read with {var}{_where(first_atom[name])} and also "
                f"for any value, so each of its events would belong to every slice")
    return positions, shared, constants


def plan_slicing(spec: ir.Spec) -> SlicePlan:
    """The slicing plan for the properties of ``spec``; raises SpecError (with the place in
    the spec) when slicing them would be unsound."""
    if spec.missions:
        m = spec.missions[0]
        raise SpecError.at(m.span, f"--jobs cannot slice the mission {m.name}: a mission is not "
                           "a forall property (select properties with --property)")
    if not spec.properties:
        raise SpecError("--jobs: the spec has no properties to check", spec.path)
    variables: dict[str, str] = {}
    positions: dict[str, set[int]] = {}
    shared: dict[str, set[tuple]] = {}
    constants: set = set()
    arities: dict[str, int] = {}
    for prop in spec.properties:
        names, _ = _leading_foralls(prop.formula)
        if not names:
            raise SpecError.at(prop.span or prop.formula.span,
                               f"--jobs cannot slice the property {prop.name}: it is not of the "
                               "form 'forall X. ...' over every value")
        reasons = []
        for var in names:  # a block of foralls commutes: any of its variables will do
            try:
                pos, sh, const = _analyse(prop.formula, var)
            except SliceRefused as e:
                reasons.append(str(e))
                continue
            break
        else:
            raise SpecError.at(prop.span or prop.formula.span,
                               f"--jobs cannot slice the property {prop.name} by "
                               f"{' or '.join(names)}: {'; '.join(reasons)}")
        variables[prop.name] = var
        for name, p in pos.items():
            positions.setdefault(name, set()).update(p)
        for name, patterns in sh.items():
            shared.setdefault(name, set()).update(patterns)
        constants |= const
        _arities(prop.formula, arities)
    for name, patterns in shared.items():  # across properties, too
        if name in positions and (None,) * arities[name] in patterns:
            raise SpecError(f"--jobs cannot slice: the predicate {name} is read with a sliced "
                            "variable in one property and for any value in another", spec.path)
    return SlicePlan(variables, {k: frozenset(v) for k, v in positions.items()},
                     {k: tuple(sorted(v, key=repr)) for k, v in shared.items()},
                     frozenset(constants), arities)


def _arities(node: ir.Node, out: dict[str, int]) -> None:
    if isinstance(node, ir.Pred):
        out[node.name] = len(node.args)
    for child in ir.children(node):
        _arities(child, out)


# ---------------------------------------------------------------- routing


def stable_key(value) -> bytes:
    """Equal values (as the monitor's sets compare them: 1 == 1.0 == True) give equal keys, the
    same in every process (Python's own str hash differs between processes)."""
    if isinstance(value, bool):
        value = int(value)
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, int):
        return b"i%d" % value
    if isinstance(value, str):
        return b"s" + value.encode("utf-8", "surrogatepass")
    if isinstance(value, tuple):
        return b"t(" + b",".join(stable_key(v) for v in value) + b")"
    return b"o" + repr(value).encode()


def slice_of(value, n: int) -> int:
    return zlib.crc32(stable_key(value)) % n


class Router:
    """Decides, per event, the slices it goes to (see the module docstring)."""

    ALL = -1  # every slice

    def __init__(self, plan: SlicePlan, n: int):
        self.plan, self.n = plan, n
        # (predicate, value) -> slice: values recur (a file is opened and closed), and the
        # target depends on nothing else; a value that cannot be sliced is never cached
        self._targets: dict[tuple, int] = {}
        self._slices: dict = {}  # key value -> its slice
        self._info = {name: (plan.arities[name], tuple(sorted(plan.positions.get(name, ()))),
                             plan.shared.get(name, ()))
                      for name in set(plan.positions) | set(plan.shared)}

    def target(self, pred: str, value, line: int) -> int:
        """The slice of one event (``Router.ALL`` for every slice)."""
        info = self._info.get(pred)
        if info is None:
            return 0  # read by no atom: harmless anywhere, validated by the monitor of slice 0
        arity, pos, patterns = info
        t = (value,) if arity == 1 else value
        if not isinstance(t, tuple) or len(t) != arity:
            return 0  # a malformed event: the monitor of slice 0 reports it
        shared = False
        for pattern in patterns:
            if all(c is None or c == v for c, v in zip(pattern, t, strict=True)):
                shared = True
                break
        constants, free = self.plan.constants, []
        for i in pos:
            if t[i] not in constants:
                free.append(t[i])
        if not free:
            return self.ALL if shared or pos else 0
        cache = self._slices
        slices = set()
        for key in free:
            k = cache.get(key)
            if k is None:
                k = cache[key] = slice_of(key, self.n)
            slices.add(k)
        if shared or len(free) != len(pos) or len(slices) > 1:
            why = ("it is also read for any value" if shared else
                   "it mixes a constant of the spec with other values" if len(free) != len(pos)
                   else "its values at the sliced positions belong to different slices")
            raise SliceRefused(f"line {line}: the event {pred}{_show(t)} cannot be sliced: {why}")
        return slices.pop()

    def slice_state(self, state: dict, k: int, line: int) -> dict:
        """The part of a step's state that slice k sees: every signal, and the events routed
        to k."""
        out = {}
        targets, everywhere = self._targets, self.ALL
        for name, value in state.items():
            if isinstance(value, (set, frozenset)):  # a predicate's events
                kept = []
                for v in value:
                    t = targets.get((name, v))
                    if t is None:
                        t = targets[(name, v)] = self.target(name, v, line)
                    if t == k or t == everywhere:
                        kept.append(v)
                if len(kept) == len(value):
                    out[name] = value
                elif kept:
                    out[name] = frozenset(kept)
            else:
                out[name] = value
        return out


def _show(t: tuple) -> str:
    return "(" + ", ".join(map(str, t)) + ")"


# ---------------------------------------------------------------- checking


def selected_spec(path: str, properties: tuple[str, ...]) -> ir.Spec:
    """The analysed spec, restricted to ``properties`` when some are named."""
    from rvspec.codegen.compile import _select, analyse, read_spec_text

    spec = analyse(read_spec_text(path), path)
    return _select(spec, tuple(properties)) if properties else spec


@dataclass(frozen=True)
class SliceTask:
    spec: str
    properties: tuple[str, ...]
    trace: str
    input_format: str | None
    index: int
    n: int


def check_slice(task: SliceTask):
    """Check one slice (in a worker): ``("ok", steps, [PropertyResult])``, ``("refused",
    message)`` or ``("error", line, formatted message)``."""
    from rvspec.check.run import run_check
    from rvspec.check.traces import Schema, read_trace
    from rvspec.codegen.compile import load_spec

    router = Router(plan_slicing(selected_spec(task.spec, task.properties)), task.n)
    module = load_spec(task.spec, task.properties)

    def steps():
        for line, state in read_trace(task.trace, Schema.of_module(module), task.input_format):
            yield line, router.slice_state(state, task.index, line)

    try:
        # every interval of violating steps: their union over the slices is the count
        report = run_check(module, steps(), task.trace, task.properties, every=True)
    except SliceRefused as e:
        return ("refused", str(e))
    except TraceError as e:
        return ("error", e.line if e.line is not None else 0, e.format())
    return ("ok", report.steps, report.properties)


def check_sliced(spec_path: str, trace_path: str, input_format: str | None,
                 properties: tuple[str, ...], jobs: int, executor: str = "process",
                 scheduler: str | None = None, on_fallback=None):
    """The report of ``rvspec check`` computed in ``jobs`` slices; equal to the unsliced one.
    Falls back to the unsliced check (calling ``on_fallback(reason)``) when the trace holds
    an event that cannot be sliced."""
    from rvspec.check.run import Report, run_check
    from rvspec.check.traces import Schema, read_trace
    from rvspec.codegen.compile import load_spec
    from rvspec.sweep.parallel import run_tasks

    if trace_path == "-":
        raise TraceError("--jobs reads the trace once per slice: give a file, not stdin")
    plan_slicing(selected_spec(spec_path, properties))  # refuse before starting any worker
    tasks = [SliceTask(spec_path, tuple(properties), trace_path, input_format, k, jobs)
             for k in range(jobs)]
    results = [None] * jobs
    for k, result in run_tasks(check_slice, tasks, executor, jobs, scheduler):
        results[k] = result
    errors = [r for r in results if r[0] == "error"]
    if errors:
        raise _Formatted(min(errors, key=lambda r: r[1])[2])
    refused = [r for r in results if r[0] == "refused"]
    if refused:
        if on_fallback is not None:
            on_fallback(refused[0][1])
        module = load_spec(spec_path, properties)
        steps = read_trace(trace_path, Schema.of_module(module), input_format)
        return run_check(module, steps, trace_path, properties)
    steps = {r[1] for r in results}
    assert len(steps) == 1, steps  # every slice keeps every step
    merged = []
    for per_slice in zip(*(r[2] for r in results), strict=True):
        # the earliest violation; on a tie the witness the unsliced check would name
        violated = [p for p in per_slice if not p.holds]
        first = (min(violated, key=lambda p: (p.step, _witness_rank(p.witness)))
                 if violated else per_slice[0])
        merged.append(dataclasses.replace(first, count=_union_count(per_slice), intervals=None,
                                          dropped=0))
    return Report(trace_path, steps.pop(), merged, [])


def _union_count(per_slice) -> int | None:
    """How many steps violate the property in some slice: the size of the union of the
    slices' intervals (None when a slice had more intervals than it keeps)."""
    if any(p.dropped for p in per_slice):
        return None
    count, last = 0, -1
    for a, b, *_ in sorted(iv for p in per_slice for iv in p.intervals):
        lo = max(a, last + 1)
        if b >= lo:
            count += b - lo + 1
        last = max(last, b)
    return count


def _witness_rank(witness: dict[str, str] | None) -> tuple:
    """The order in which the unsliced monitor picks a witness (runtime ``_value_order``:
    numbers by value, then text; "any value not seen so far" only when no seen value
    falsifies), outer variables first, read back from the witness's text."""
    def rank(text: str):
        if text.startswith("(") and text.endswith(")"):  # the unseen values
            return (2, 0.0, "")
        try:
            return (0, float(text), "")
        except ValueError:
            return (1, 0.0, text)

    return tuple(rank(v) for v in (witness or {}).values())


class _Formatted(TraceError):
    """A trace error found in a worker, already formatted there."""

    def __init__(self, text: str):
        super().__init__(text)
        self.text = text

    def format(self) -> str:
        return self.text
