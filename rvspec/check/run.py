"""Checking a stream of steps against a compiled spec, for ``rvspec check``.

The monitor runs over the whole stream in constant memory and the report
keeps, per property, the first violation only; per mission, the final status,
where it died, and (when asked) the changes of its goals.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from rvspec.errors import TraceError, did_you_mean


@dataclass
class PropertyResult:
    name: str
    location: str  # spec file:line:col
    holds: bool = True
    step: int | None = None  # 0-based step of the first violation
    time: float | None = None
    line: int | None = None  # trace line of that step
    witness: dict[str, str] | None = None  # a falsifying binding at that step
    robustness: dict | None = None  # with --robustness: see rvspec/check/robustness.py

    def violated_at(self, step: int, line: int | None, state: dict, mon=None) -> None:
        time = state.get("time")
        self.holds, self.step, self.line = False, step, line
        self.time = time if isinstance(time, (int, float)) else None
        if mon is not None and hasattr(mon, "witness"):
            self.witness = mon.witness(self.name)

    def as_json(self) -> dict:
        d = {"property": self.name, "location": self.location, "holds": self.holds}
        if not self.holds:
            d.update(step=self.step, time=self.time, line=self.line)
            if self.witness:
                d["witness"] = self.witness
        if self.robustness is not None:
            # JSON has no infinities: they are the strings "inf" and "-inf"
            d["robustness"] = {k: v if not isinstance(v, float) or math.isfinite(v)
                               else ("inf" if v > 0 else "-inf")
                               for k, v in self.robustness.items()}
        return d


@dataclass
class MissionResult:
    name: str
    location: str
    matched: bool = False
    alive: bool = True
    died_step: int | None = None
    died_line: int | None = None
    rounds: int = 0
    goals: list[tuple[int, list[str]]] = field(default_factory=list)  # (step, goals) changes

    def as_json(self, with_goals: bool) -> dict:
        d = {"mission": self.name, "location": self.location, "matched": self.matched,
             "alive": self.alive, "rounds": self.rounds}
        if self.died_step is not None:
            d.update(died_step=self.died_step, died_line=self.died_line)
        if with_goals:
            d["goals"] = [{"step": s, "goals": g} for s, g in self.goals]
        return d


@dataclass
class Report:
    trace: str
    steps: int
    properties: list[PropertyResult]
    missions: list[MissionResult]

    @property
    def ok(self) -> bool:
        return (all(p.holds for p in self.properties)
                and all(m.alive for m in self.missions))


@functools.cache
def _declared_values(module) -> dict[str, tuple[frozenset | None, ...]] | None:
    """For each declared predicate, the set of allowed values per argument
    (None: any value); None when the module's spec declares no inputs."""
    declared = getattr(module, "DECLARED_INPUTS", None)
    if declared is None:
        return None
    domains = getattr(module, "DOMAINS", {})
    return {name: tuple(None if t not in domains else frozenset(domains[t]) for t in kind)
            if isinstance(kind, tuple) else () for name, kind in declared.items()}


def validate_declared(module, state: dict, trace_name: str, line: int | None,
                      where: str | None = None) -> None:
    """Refuse a step whose keys the spec does not declare, or whose predicate
    values lie outside a declared finite domain (TraceError at the trace line).
    Nothing is checked when the spec declares no inputs. ``where`` replaces
    "line N" in messages (a route's "node 2")."""
    allowed = _declared_values(module)
    if allowed is None:
        return
    at = f" ({where})" if where else ""
    for key, value in state.items():
        types = allowed.get(key)
        if types is None:
            if key == "time":
                continue
            raise TraceError(f"{key!r} is not an input the spec declares{at}"
                             f"{did_you_mean(str(key), allowed)}", trace_name, line)
        if not types or isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            continue  # signals, and collections of the wrong type, the monitor checks
        for v in value:
            args = v if isinstance(v, tuple) else (v,)
            for i, (arg, domain) in enumerate(zip(args, types, strict=False)):
                if domain is not None and arg not in domain:
                    raise TraceError(f"{arg!r} is not in the domain of argument {i + 1} of "
                                     f"{key!r}{at}"
                                     f"{did_you_mean(str(arg), [str(d) for d in domain])}",
                                     trace_name, line)


def _validated(module, steps, trace_name: str):
    route = trace_name == "route"  # its "line" is the node's position
    for line, state in steps:
        if route:
            validate_declared(module, state, "--route", None, f"node {line} of the route")
        else:
            validate_declared(module, state, trace_name, line)
        yield line, state


def validated(module, steps: Iterable[tuple[int, dict]], trace_name: str):
    """``steps``, each validated against the spec's declarations (as is, without)."""
    if getattr(module, "DECLARED_INPUTS", None) is not None:
        return _validated(module, steps, trace_name)
    return steps


def new_report(module, trace_name: str, properties: Iterable[str] | None = None) -> Report:
    """An empty report for the selected properties and missions (all by default);
    an unknown name is an error."""
    wanted = tuple(properties) if properties else module.PROPERTIES + module.MISSIONS
    unknown = [p for p in wanted if p not in module.PROPERTIES + module.MISSIONS]
    if unknown:
        known = ", ".join(module.PROPERTIES + module.MISSIONS)
        raise TraceError(f"no property or mission named {unknown[0]!r} (the spec has: {known})",
                         module.SPEC_FILE)
    spec = module.SPEC_FILE

    def where(name):
        line, col = module.SOURCE_LOCATIONS.get(name, (None, None))
        return f"{spec}:{line}:{col}" if line else spec

    props = [PropertyResult(n, where(n)) for n in module.PROPERTIES if n in wanted]
    missions = [MissionResult(n, where(n)) for n in module.MISSIONS if n in wanted]
    return Report(trace_name, 0, props, missions)


def run_check(module, steps: Iterable[tuple[int, dict]], trace_name: str,
              properties: Iterable[str] | None = None, goals: bool = False) -> Report:
    """Run the module's monitor over (line, state) pairs; with declared inputs,
    each step is validated against the declarations first."""
    report = new_report(module, trace_name, properties)
    props, missions = report.properties, report.missions
    steps = validated(module, steps, trace_name)
    mon = module.Monitor()
    for m in missions:
        m.goals.append((0, sorted(mon.goals(m.name), key=repr)))
    if not module.MISSIONS:
        report = _run_properties(module, mon, steps, trace_name, props)
        _require_steps(report.steps, trace_name)
        return report
    pending = list(props)
    step = 0
    for lineno, state in steps:
        try:
            verdicts = mon.step(state)
        except module.MonitorInputError as e:
            raise _trace_error(e, trace_name, lineno) from None
        pending = record_step(verdicts, pending, missions, step, lineno, state, mon, goals)
        step += 1
    _require_steps(step, trace_name)
    return Report(trace_name, step, props, missions)


def record_step(verdicts, pending, missions, step, lineno, state, mon, goals) -> list:
    """One step's verdicts into the results: the first violation of each property still
    ``pending`` (returned: those still holding), each mission's status and goals."""
    if pending:
        still = []
        for p in pending:
            if verdicts[p.name]:
                still.append(p)
            else:
                p.violated_at(step, lineno, state, mon)
        pending = still
    for m in missions:
        status = verdicts[m.name]
        m.matched = status.matched
        if status.alive:  # a dead mission keeps the rounds it had completed
            m.rounds = status.rounds
        if m.alive and not status.alive:
            m.alive, m.died_step, m.died_line = False, step, lineno
        if goals:
            g = sorted(status.goals, key=repr)
            if g != m.goals[-1][1]:
                m.goals.append((step + 1, g))
    return pending


def _run_properties(module, mon, steps, trace_name, props) -> Report:
    """Properties only: the monitor's own stream loop, ``run``."""
    current = [0, None]  # the line and state being checked

    def states():
        for lineno, state in steps:
            current[0], current[1] = lineno, state
            yield state

    by_name = {p.name: p for p in props}

    def violated(name, step):
        p = by_name.get(name)
        if p is not None:
            p.violated_at(step, current[0], current[1], mon)

    try:
        mon.run(states(), violated)
    except module.MonitorInputError as e:
        raise _trace_error(e, trace_name, current[0]) from None
    return Report(trace_name, mon.steps, props, [])


def _require_steps(steps: int, trace_name: str) -> None:
    """An empty trace is an error, not a verdict: every property holds on it, which is
    never what checking an empty file (a wrong path, a truncated pipe) was meant to say."""
    if steps == 0:
        raise TraceError("the trace has no steps (the file is empty, or holds only blank "
                         "lines, comments or a header)", trace_name)


def _trace_error(e, trace_name: str, line: int) -> TraceError:
    """A monitor's input error, placed at the trace line (without its "step n:")."""
    return TraceError(str(e).split(": ", 1)[-1] if e.step is not None else str(e),
                      trace_name, line)


def format_robustness(r: dict, trace: str) -> str:
    """``rvspec check --robustness``'s line of one property (see rvspec/check/robustness.py)."""
    at = f"step {r['min_step']}"
    if r.get("min_time") is not None:
        at += f", time {r['min_time']:g}"
    if r.get("min_line") is not None:
        at += f", node {r['min_line']} of the route" if trace == "route" else f", {trace}:{r['min_line']}"
    return f"robustness: min {r['min']:.6g} at {at}; final {r['final']:.6g}"


def format_report(report: Report, with_goals: bool = False) -> str:
    lines = [f"{report.trace}: {report.steps} step{'' if report.steps == 1 else 's'}"]
    if not report.properties and not report.missions:
        lines.append("  (the spec has no properties or missions to check)")
    for p in report.properties:
        if p.holds:
            lines.append(f"  {p.name}: holds  ({p.location})")
        else:
            at = f"step {p.step}"
            if p.time is not None:
                at += f", time {p.time:g}"
            if p.line is not None:
                at += (f", node {p.line} of the route" if report.trace == "route"
                       else f", {report.trace}:{p.line}")
            if p.witness:
                at += " for " + ", ".join(f"{var} = {value}" for var, value in p.witness.items())
            lines.append(f"  {p.name}: VIOLATED at {at}  ({p.location})")
        if p.robustness is not None:
            lines.append("    " + format_robustness(p.robustness, report.trace))
    for m in report.missions:
        state = "matched" if m.matched else ("alive, not matched" if m.alive else "dead")
        text = f"  {m.name}: {state}, {m.rounds} round{'' if m.rounds == 1 else 's'}"
        if not m.alive:
            text += f"; died at step {m.died_step}, {report.trace}:{m.died_line}"
        lines.append(text + f"  ({m.location})")
        if with_goals:
            seq = " -> ".join("{" + ",".join(g) + "}" + f"@{s}" for s, g in m.goals)
            lines.append(f"    goals: {seq}")
    return "\n".join(lines)
