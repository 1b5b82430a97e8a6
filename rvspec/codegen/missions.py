"""Mission monitors: each mission's position automaton as straight-line code.

A mission plugs into ``ModuleGenerator`` as one component (see its docstring).
Its state is one Boolean slot per position of the regex ("some run of the
expression ends at this position") and, for the positions of the outermost
repetition, one int slot counting the repetition's back edges along the best
run ending there. Per step, for each position ``p`` with atom ``a_p``:

    new[p] = a_p and (p in first and this is the first step
                      or old[q] for some q with p in follow[q])

The status a mission reports after each step:

- ``matched``: some set position is in ``last`` (the trace is in the language);
- ``alive``: some position is set (structural: some continuation could still
  match if its atoms hold);
- ``goals``: the goals of the goal-bearing positions that follow a set
  position, i.e. that the trace can enter next;
- ``rounds``: the most completed iterations of the outermost repetition over
  the runs still active (back edges taken, plus one if the run is at the end
  of an iteration); 0 without such a repetition.

The module also exposes each automaton as plain data, ``MISSION_AUTOMATA``
(see ``automaton_data``), and ``Monitor.mission_state(name)``, the state in
those terms, so that a planner can search the automaton without rvspec.

Slot values are bools, ints and one immutable status tuple, so ``copy`` may
share them. Spec identifiers and constants reach the generated text only
through ``repr``.
"""

from __future__ import annotations

from rvspec.codegen.writer import CodeWriter
from rvspec.lang import ir
from rvspec.semantics import glushkov


def goal_of(formula: ir.Formula, goal_predicates) -> str | int | None:
    """The goal an atom names: ``p(L)`` with ``p`` declared by ``goal p``."""
    match formula:
        case ir.Pred(name=name, args=(ir.Value(value=value),)) if name in goal_predicates:
            return value
    return None


def formula_text(f: ir.Formula) -> str:
    """A state formula as spec text, fully parenthesised, definitions inlined
    (``outside(C)`` where the spec wrote ``reach(C)``)."""

    def sub(g) -> str:
        text = formula_text(g)
        simple = isinstance(g, (ir.Pred, ir.BoolSignal, ir.BoolConst, ir.NumSignal, ir.Number,
                                ir.Value, ir.Var, ir.Abs))
        return text if simple else f"({text})"

    def interval(i: ir.Interval | None) -> str:
        if i is None:
            return ""
        unit = "s" if i.unit == "seconds" else ""
        hi = "" if i.hi is None else f"{i.hi:g}{unit}"
        return f"[{i.lo:g}{unit}:{hi}]"

    match f:
        case ir.BoolConst(value=v):
            return "true" if v else "false"
        case ir.BoolSignal(name=n) | ir.NumSignal(name=n) | ir.Var(name=n):
            return n
        case ir.Number(value=v):
            return f"{v:g}"
        case ir.Value(value=v):
            return v if isinstance(v, str) and v.isidentifier() else (
                str(v) if isinstance(v, int) else '"' + v.replace("\\", "\\\\")
                .replace('"', '\\"') + '"')
        case ir.Pred(name=n, args=args):
            return f"{n}({', '.join(formula_text(a) for a in args)})"
        case ir.Arith(op=op, left=a, right=b) | ir.Compare(op=op, left=a, right=b) | \
                ir.TermCompare(op=op, left=a, right=b):
            return f"{sub(a)} {op} {sub(b)}"
        case ir.Neg(arg=a):
            return f"-{sub(a)}"
        case ir.Abs(arg=a):
            return f"abs({formula_text(a)})"
        case ir.Not(arg=a):
            return f"not {sub(a)}"
        case ir.And(args=args):
            return " and ".join(sub(a) for a in args)
        case ir.Or(args=args):
            return " or ".join(sub(a) for a in args)
        case ir.Implies(left=a, right=b):
            return f"{sub(a)} -> {sub(b)}"
        case ir.Iff(left=a, right=b):
            return f"{sub(a)} <-> {sub(b)}"
        case ir.Previously(arg=a):
            return f"previously {sub(a)}"
        case ir.Once(arg=a, interval=i):
            return f"once{interval(i)} {sub(a)}"
        case ir.Historically(arg=a, interval=i):
            return f"historically{interval(i)} {sub(a)}"
        case ir.Since(left=a, right=b, interval=i):
            return f"{sub(a)} since{interval(i)} {sub(b)}"
        case ir.Quantifier(kind=k, var=v, domain=d, body=b):
            where = "" if d is None else " in {" + ", ".join(formula_text(x) for x in d) + "}"
            return f"{k} {v}{where}. {formula_text(b)}"
    raise TypeError(f"not a formula: {type(f).__name__}")


def automaton_data(a: glushkov.Automaton, goals) -> dict:
    """One mission's automaton as plain data (ints, strings, tuples, frozensets).

    ``positions`` (their number), per position ``atoms`` (spec text) and
    ``goals`` (the goal its atom names, or None), ``nullable``, ``first``,
    ``last``, ``follow`` (a frozenset per position) and ``repetition``: None, or
    the outermost repetition's ``positions``, ``first``, ``last`` and
    ``back_edges`` (the pairs q -> p with q in its last and p in its first).
    Rounds count like this: each position p of the repetition carries the most
    back edges taken by a run ending at p (0 on entering the repetition from
    outside); a mission's rounds are the maximum, over its active positions, of
    that count plus one at a position in the repetition's last.
    """
    rep = None
    if a.repetition is not None:
        r = a.repetition
        back = tuple((q, p) for q in sorted(r.last) for p in sorted(r.first)
                     if p in a.follow[q])
        rep = {"positions": frozenset(r.positions), "first": frozenset(r.first),
               "last": frozenset(r.last), "back_edges": back}
    return {"positions": len(a.atoms), "atoms": tuple(formula_text(f) for f in a.atoms),
            "goals": tuple(goals), "nullable": a.nullable, "first": frozenset(a.first),
            "last": frozenset(a.last), "follow": tuple(frozenset(f) for f in a.follow),
            "repetition": rep}


def _data_source(value) -> str:
    """Source of plain data whose sets are written in a stable (sorted) order."""
    if isinstance(value, frozenset):
        return f"frozenset({tuple(sorted(value))!r})"
    if isinstance(value, tuple):
        inner = ", ".join(_data_source(v) for v in value)
        return f"({inner},)" if len(value) == 1 else f"({inner})"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k!r}: {_data_source(v)}" for k, v in value.items()) + "}"
    return repr(value)


def mission_components(spec: ir.Spec, text: str | None = None) -> list[MissionComponent]:
    """One component per mission of ``spec``; the first also writes what the
    missions share (the status class and ``Monitor.goals``)."""
    components = [MissionComponent(k, m, spec.goal_predicates)
                  for k, m in enumerate(spec.missions)]
    if components:
        components[0].shared = tuple((c.name, c.status_slot) for c in components)
        components[0].siblings = tuple(components)
    return components


def _goal_set(goals) -> str:
    """Source of a frozenset constant, in a stable order."""
    return f"frozenset({tuple(sorted(goals, key=repr))!r})"


def _any(terms: list[str]) -> str:
    return " or ".join(terms) if terms else "False"


class MissionComponent:
    """The monitor of one mission (component interface of ModuleGenerator)."""

    def __init__(self, index: int, mission: ir.Mission, goal_predicates=frozenset()):
        self.name = mission.name
        self.mission = mission
        self.automaton = glushkov.automaton(mission.regex)
        self.goals = tuple(goal_of(f, goal_predicates) for f in self.automaton.atoms)
        self.shared: tuple[tuple[str, str], ...] = ()  # (mission, status slot) if first
        self.siblings: tuple[MissionComponent, ...] = ()  # every mission's, if first
        self._prefix = f"m{index}"
        self._const = f"_M{index}"
        self.status_slot = f"_m{index}_status"
        # Group the positions by the goals that can be entered after them.
        groups: dict[frozenset, list[int]] = {}
        for q, after in enumerate(self.automaton.follow):
            g = frozenset(self.goals[p] for p in after if self.goals[p] is not None)
            if g:
                groups.setdefault(g, []).append(q)
        self.goal_groups = list(groups.items())
        self.initial_goals = frozenset(self.goals[p] for p in self.automaton.first
                                       if self.goals[p] is not None)

    # -------------------------------------------------------- names

    def _bit(self, p: int) -> str:
        return f"_{self._prefix}_b{p}"

    def _count(self, p: int) -> str:
        return f"_{self._prefix}_c{p}"

    def _counted(self) -> list[int]:
        rep = self.automaton.repetition
        return sorted(rep.positions) if rep is not None else []

    # -------------------------------------------------------- interface

    def formulas(self) -> list[ir.Formula]:
        """The distinct atom formulas, in position order."""
        return list(dict.fromkeys(self.automaton.atoms))

    def slots(self) -> list[tuple[str, str]]:
        out = [(self._bit(p), "False") for p in range(len(self.automaton.atoms))]
        out += [(self._count(p), "0") for p in self._counted()]
        out.append((self.status_slot, f"{self._const}_START"))
        return out

    def emit_reset(self, w: CodeWriter) -> None:
        """Nothing beyond the slots' initial values."""

    def emit_copy(self, w: CodeWriter) -> None:
        """Nothing: every slot value is immutable."""

    def emit_module(self, w: CodeWriter) -> None:
        if self.shared:
            w.line()
            w.line("from collections import namedtuple as _namedtuple")
            w.line()
            w.line("MissionStatus = _namedtuple('MissionStatus', "
                   "('matched', 'alive', 'goals', 'rounds'))")
            w.line("MissionStatus.__doc__ = ('A mission after a step: matched (the trace is in "
                   "its language), '")
            w.line("                         'alive (some continuation can still match), goals "
                   "(frozenset of the '")
            w.line("                         'goals the trace can enter next), rounds (completed "
                   "iterations of the '")
            w.line("                         'outermost repetition).')")
            w.line("_new_status = tuple.__new__")
            w.line()
            w.line("MissionState = _namedtuple('MissionState', ('started', 'active', 'counts'))")
            w.line("MissionState.__doc__ = ('A mission monitor state in the terms of "
                   "MISSION_AUTOMATA: started (a step '")
            w.line("                        'was taken), active (frozenset of the positions "
                   "some run ends at), '")
            w.line("                        'counts (sorted (position, back edges) pairs of "
                   "the active positions of '")
            w.line("                        'the outermost repetition).')")
            w.line()
            w.comment("Each mission's position automaton as plain data: positions, atoms "
                      "(spec text), goals")
            w.comment("(named by each position, or None), nullable, first, last, follow, "
                      "repetition (None, or")
            w.comment("its positions, first, last and back_edges). A mission's rounds are the "
                      "maximum over its")
            w.comment("active positions p of counts[p], plus one if p is in the repetition's "
                      "last.")
            w.line("MISSION_AUTOMATA = {")
            with w.indent():
                for c in self.siblings:
                    w.line(f"{c.name!r}: {_data_source(automaton_data(c.automaton, c.goals))},")
            w.line("}")
            w.line()
            w.line()
            w.line("def _mission_state(n, bits, counts):")
            with w.indent():
                w.line("return MissionState(n > 0, frozenset(p for p, b in enumerate(bits) if b),")
                w.line("                    tuple((p, c) for p, c in counts if bits[p]))")
        a = self.automaton
        w.line()
        w.comment(f"mission {self.name}: {len(a.atoms)} positions")
        for j, (goals, _) in enumerate(self.goal_groups):
            w.line(f"{self._const}_G{j} = {_goal_set(goals)}")
        w.line(f"{self._const}_START = MissionStatus({a.nullable!r}, True, "
               f"{_goal_set(self.initial_goals)}, 0)")

    def emit_methods(self, w: CodeWriter) -> None:
        if not self.shared:
            return
        w.line()
        w.line("def goals(self, mission):")
        with w.indent():
            w.line('"""The goals of a mission now: what the trace can enter next (before the')
            w.line('first step: what the mission can start with)."""')
            for name, slot in self.shared:
                w.line(f"if mission == {name!r}:")
                with w.indent():
                    w.line(f"return self.{slot}.goals")
            self._emit_unknown(w)
        w.line()
        w.line("def mission_state(self, mission):")
        with w.indent():
            w.line('"""The mission monitor\'s state as a MissionState over the positions of')
            w.line('MISSION_AUTOMATA[mission]."""')
            for c in self.siblings:
                n = len(c.automaton.atoms)
                bits = ", ".join(f"self.{c._bit(p)}" for p in range(n))
                counts = ", ".join(f"({p}, self.{c._count(p)})" for p in c._counted())
                w.line(f"if mission == {c.name!r}:")
                with w.indent():
                    w.line(f"return _mission_state(self._n, ({bits}{',' if n == 1 else ''}), "
                           f"({counts}{',' if len(c._counted()) == 1 else ''}))")
            self._emit_unknown(w)

    def _emit_unknown(self, w: CodeWriter) -> None:
        known = ", ".join(name for name, _ in self.shared)
        w.line(f"raise KeyError(f'no mission named {{mission!r}} (the spec has: ' "
               f"{known + ')'!r})")

    def emit_step(self, w: CodeWriter, local_of) -> dict[str, str]:
        a = self.automaton
        x = self._prefix
        w.comment(f"mission {self.name} ({self.mission.span})")
        npos = len(a.atoms)
        for p in range(npos):
            w.line(f"{x}o{p} = self.{self._bit(p)}")
        for p in range(npos):
            came = [f"{x}o{q}" for q in sorted(a.predecessors(p))]
            if p in a.first:
                came.insert(0, "n == 0")
            atom = local_of[a.atoms[p]]
            w.line(f"{x}b{p} = {atom} and ({_any(came)})" if came else f"{x}b{p} = False",
                   a.atoms[p].span)
        for p in range(npos):
            w.line(f"self.{self._bit(p)} = {x}b{p}")
        rounds = self._emit_rounds(w)
        w.line(f"{x}m = {_any([f'{x}b{p}' for p in sorted(a.last)])}")
        w.line(f"{x}a = {_any([f'{x}b{p}' for p in range(npos)])}")
        self._emit_goals(w)
        w.line(f"self.{self.status_slot} = {x}s = _new_status(MissionStatus, "
               f"({x}m, {x}a, {x}g, {rounds}))")
        return {self.name: f"{x}s"}

    def _emit_rounds(self, w: CodeWriter) -> str:
        """Update the repetition counters; return the rounds expression."""
        rep = self.automaton.repetition
        if rep is None:
            return "0"
        x = self._prefix
        counted = self._counted()
        for p in counted:
            w.line(f"{x}k{p} = self.{self._count(p)}")
        for p in counted:
            # Counters of unset positions are 0, and entering the repetition
            # from outside (or at the start) gives 0: the floor of the max.
            terms = []
            for q in sorted(self.automaton.predecessors(p) & rep.positions):
                if q in rep.last and p in rep.first:
                    terms.append(f"({x}k{q} + 1 if {x}o{q} else 0)")
                else:
                    terms.append(f"{x}k{q}")
            value = terms[0] if len(terms) == 1 else f"max({', '.join(terms)})" if terms else "0"
            w.line(f"self.{self._count(p)} = {x}c{p} = {value} if {x}b{p} else 0")
        ends = [f"({x}c{p} + 1 if {x}b{p} else 0)" if p in rep.last else f"{x}c{p}"
                for p in counted]
        return ends[0] if len(ends) == 1 else f"max({', '.join(ends)})"

    def _emit_goals(self, w: CodeWriter) -> None:
        x = self._prefix
        w.line(f"{x}g = _EMPTY")
        for j, (_, positions) in enumerate(self.goal_groups):
            when = _any([f"{x}b{q}" for q in positions])
            w.line(f"if {when}:")
            with w.indent():
                const = f"{self._const}_G{j}"
                w.line(f"{x}g = {const} if {x}g is _EMPTY else {x}g | {const}" if j
                       else f"{x}g = {const}")
