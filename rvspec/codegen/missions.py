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

Slot values are bools, ints and one immutable status tuple, so ``copy`` may
share them. Spec identifiers and constants reach the generated text only
through ``repr``.
"""

from __future__ import annotations

from .. import glushkov, ir
from .writer import CodeWriter


def goal_of(formula: ir.Formula, goal_predicates) -> str | int | None:
    """The goal an atom names: ``p(L)`` with ``p`` declared by ``goal p``."""
    match formula:
        case ir.Pred(name=name, args=(ir.Value(value=value),)) if name in goal_predicates:
            return value
    return None


def mission_components(spec: ir.Spec, text: str | None = None) -> list[MissionComponent]:
    """One component per mission of ``spec``; the first also writes what the
    missions share (the status class and ``Monitor.goals``)."""
    components = [MissionComponent(k, m, spec.goal_predicates)
                  for k, m in enumerate(spec.missions)]
    if components:
        components[0].shared = tuple((c.name, c.status_slot) for c in components)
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
