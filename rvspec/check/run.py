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

from rvspec.check.traces import MAX_UNREAD_KEYS, closest_name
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
    count: int | None = 0  # how many steps violate it (None: not known)
    # With --all: the intervals of violating steps, [from, to, from_line, to_line,
    # from_time, to_time] each, at most MAX_INTERVALS kept (``dropped`` counts the rest).
    intervals: list[list] | None = None
    dropped: int = 0
    explanations: dict[int, dict] = field(default_factory=dict)  # step -> proof (--explain)

    def violated_at(self, step: int, line: int | None, state: dict, mon=None) -> None:
        time = state.get("time")
        self.holds, self.step, self.line = False, step, line
        self.time = time if isinstance(time, (int, float)) else None
        if mon is not None and hasattr(mon, "witness"):
            self.witness = mon.witness(self.name)

    def add_violations(self, first: int, last: int, first_line, last_line,
                       first_time=None, last_time=None) -> None:
        """Steps ``first..last`` violate the property (--all): extend the last
        interval when they follow it, else start a new one."""
        if self.intervals is None:
            return
        if self.intervals and self.intervals[-1][1] == first - 1:
            self.intervals[-1][1], self.intervals[-1][3] = last, last_line
            self.intervals[-1][5] = last_time
        elif len(self.intervals) < MAX_INTERVALS:
            self.intervals.append([first, last, first_line, last_line, first_time, last_time])
        else:  # constant memory on any stream: the rest are counted, not listed
            self.dropped += 1

    def violations(self) -> list[dict]:
        """The intervals of violating steps as JSON objects (--all)."""
        return [{"from": a, "to": b, "lines": [la, lb], "times": [ta, tb], "count": b - a + 1}
                for a, b, la, lb, ta, tb in self.intervals or ()]

    def as_json(self) -> dict:
        d = {"property": self.name, "location": self.location, "holds": self.holds}
        if not self.holds:
            d.update(step=self.step, time=self.time, line=self.line)
            if self.count is not None:
                d["violating_steps"] = self.count
            if self.witness:
                d["witness"] = self.witness
            if self.intervals is not None:
                d["violations"] = self.violations()
                if self.dropped:
                    d["violations_not_listed"] = self.dropped
            if self.explanations:
                if self.intervals is None:
                    d["explanation"] = self.explanations.get(self.step)
                else:
                    for v in d["violations"]:
                        if v["from"] in self.explanations:
                            v["explanation"] = self.explanations[v["from"]]
        if self.robustness is not None:
            # JSON has no infinities: they are the strings "inf" and "-inf"
            d["robustness"] = {k: v if not isinstance(v, float) or math.isfinite(v)
                               else ("inf" if v > 0 else "-inf")
                               for k, v in self.robustness.items()}
        return d


MAX_INTERVALS = 10_000


def _time_of(state: dict):
    t = state.get("time")
    return t if isinstance(t, (int, float)) and not isinstance(t, bool) else None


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
    explanation: dict | None = None  # --explain: the proof of its death

    def as_json(self, with_goals: bool) -> dict:
        d = {"mission": self.name, "location": self.location, "matched": self.matched,
             "alive": self.alive, "rounds": self.rounds}
        if self.died_step is not None:
            d.update(died_step=self.died_step, died_line=self.died_line)
            if self.explanation is not None:
                d["explanation"] = self.explanation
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
                      where: str | None = None, strict: bool = False,
                      ignored: set | None = None) -> None:
    """Refuse a step with a key the spec does not declare that is near a declared name
    (a likely typo; with ``strict``, any undeclared key), or whose predicate values lie
    outside a declared finite domain (TraceError at the trace line); other undeclared
    keys are added to ``ignored``. Nothing is checked when the spec declares no inputs.
    ``where`` replaces "line N" in messages (a route's "node 2")."""
    allowed = _declared_values(module)
    if allowed is None:
        return
    at = f" ({where})" if where else ""
    for key, value in state.items():
        types = allowed.get(key)
        if types is None:
            if key == "time":
                continue
            if not strict and closest_name(str(key), allowed) is None:
                if ignored is not None and len(ignored) < MAX_UNREAD_KEYS:
                    ignored.add(key)
                continue
            raise TraceError(f"{key!r} is not an input the spec declares{at}"
                             f"{did_you_mean(str(key), allowed)}", trace_name, line)
        if not types or isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            continue  # signals, and collections of the wrong type, the monitor checks
        for v in value:
            args = v if isinstance(v, tuple) else (v,)
            for i, (arg, domain) in enumerate(zip(args, types, strict=False)):
                if domain is not None and not _in_domain(arg, domain):
                    raise TraceError(f"{arg!r} is not in the domain of argument {i + 1} of "
                                     f"{key!r}{at}"
                                     f"{did_you_mean(str(arg), [str(d) for d in domain])}",
                                     trace_name, line)


def _in_domain(value, domain: frozenset) -> bool:
    try:
        return value in domain
    except TypeError:  # unhashable (a JSON list or object): in no finite domain
        return False


_UNSEEN = object()
_MAX_PASSED = 4096


def _validated(module, steps, trace_name: str, strict: bool, ignored: set | None):
    route = trace_name == "route"  # its "line" is the node's position
    allowed = _declared_values(module)
    # What validate_declared already passed: key -> None where its outcome depends on the
    # key alone (an undeclared key, which it only ever adds to ``ignored``, a no-op the
    # second time; a declared signal; a predicate with no argument in a finite domain; the
    # time), or the set of a predicate's values found in their domains, kept to at most
    # _MAX_PASSED values a key (memory stays bounded on a stream of ever new values; past
    # that, the new ones are validated at each step). A step whose every key passes by
    # this is one validate_declared would pass unchanged, so it is not called for it.
    passed: dict = {}
    for line, state in steps:
        for key, value in state.items():
            seen = passed.get(key, _UNSEEN)
            if seen is None or (seen is not _UNSEEN and isinstance(value, (set, frozenset))
                                and value <= seen):
                continue
            break
        else:
            yield line, state
            continue
        if route:
            validate_declared(module, state, "--route", None, f"node {line} of the route",
                              strict, ignored)
        else:
            validate_declared(module, state, trace_name, line, None, strict, ignored)
        for key, value in state.items():
            types = allowed.get(key)
            if not types or all(t is None for t in types):  # nothing checked of its values
                passed[key] = None
            elif isinstance(value, (set, frozenset)):
                known = passed.setdefault(key, set())
                if len(known) < _MAX_PASSED:
                    try:
                        known.update(value)
                    except TypeError:  # unhashable values: validated at every step
                        pass
        yield line, state


def validated(module, steps: Iterable[tuple[int, dict]], trace_name: str,
              strict: bool = False, ignored: set | None = None):
    """``steps``, each validated against the spec's declarations (as is, without)."""
    if getattr(module, "DECLARED_INPUTS", None) is not None:
        return _validated(module, steps, trace_name, strict, ignored)
    return steps


def new_report(module, trace_name: str, properties: Iterable[str] | None = None,
               every: bool = False) -> Report:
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

    props = [PropertyResult(n, where(n), intervals=[] if every else None)
             for n in module.PROPERTIES if n in wanted]
    missions = [MissionResult(n, where(n)) for n in module.MISSIONS if n in wanted]
    return Report(trace_name, 0, props, missions)


def run_check(module, steps: Iterable[tuple[int, dict]], trace_name: str,
              properties: Iterable[str] | None = None, goals: bool = False,
              every: bool = False, strict: bool = False, ignored: set | None = None) -> Report:
    """Run the module's monitor over (line, state) pairs; with declared inputs,
    each step is validated against the declarations first (``strict``, ``ignored``:
    ``validate_declared``). ``every``: list every interval of violating steps (--all)."""
    report = new_report(module, trace_name, properties, every)
    props, missions = report.properties, report.missions
    steps = validated(module, steps, trace_name, strict, ignored)
    mon = module.Monitor()
    for m in missions:
        m.goals.append((0, sorted(mon.goals(m.name), key=repr)))
    if not module.MISSIONS:
        report = _run_properties(module, mon, steps, trace_name, props)
        _require_steps(report.steps, trace_name)
        return report
    step = 0
    for lineno, state in steps:
        try:
            verdicts = mon.step(state)
        except module.MonitorInputError as e:
            raise _trace_error(e, trace_name, lineno) from None
        record_step(verdicts, props, missions, step, lineno, state, mon, goals)
        step += 1
    _require_steps(step, trace_name)
    return Report(trace_name, step, props, missions)


def record_step(verdicts, props, missions, step, lineno, state, mon, goals) -> None:
    """One step's verdicts into the results: each property's first violation, count and
    intervals, each mission's status and goals."""
    for p in props:
        if not verdicts[p.name]:
            if p.holds:
                p.violated_at(step, lineno, state, mon)
            p.count += 1
            if p.intervals is not None:
                t = _time_of(state)
                p.add_violations(step, step, lineno, lineno, t, t)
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
            if p.holds:
                p.violated_at(step, current[0], current[1], mon)
            if p.intervals is not None:
                t = _time_of(current[1])
                p.add_violations(step, step, current[0], current[0], t, t)

    every = any(p.intervals is not None for p in props)
    counts: dict[str, int] = {}
    try:
        mon.run(states(), violated, every=every, counts=counts)
    except module.MonitorInputError as e:
        raise _trace_error(e, trace_name, current[0]) from None
    finally:
        for p in props:
            p.count += counts.get(p.name, 0)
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
            if p.robustness is not None:
                lines.append("    " + format_robustness(p.robustness, report.trace))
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
            if p.count:  # a line of its own: the line above reads as it always has
                lines.append(f"    {p.count} violating step{'' if p.count == 1 else 's'}")
            if p.robustness is not None:
                lines.append("    " + format_robustness(p.robustness, report.trace))
            if p.intervals is None:
                if p.step in p.explanations:
                    lines += format_explanation(p.explanations[p.step], report.trace, "    ")
                continue
            for a, b, la, lb, ta, tb in p.intervals:
                text = f"steps {a}-{b}" if b > a else f"step {a}"
                if la is not None and report.trace == "route":
                    text += (f", node {la} of the route" if la == lb
                             else f", nodes {la}-{lb} of the route")
                elif la is not None:
                    text += (f", {report.trace}:{la}" if la == lb
                             else f", {report.trace}:{la}-{lb}")
                if ta is not None:
                    text += f", time {ta:g}" if a == b else f", time {ta:g}-{tb:g}"
                lines.append(f"    violated on {text} ({b - a + 1} step{'' if a == b else 's'})")
                if a in p.explanations:
                    lines += format_explanation(p.explanations[a], report.trace, "      ")
            if p.dropped:
                lines.append(f"    ... and {p.dropped} more intervals, not listed (at most "
                             f"{MAX_INTERVALS} are kept)")
    for m in report.missions:
        state = "matched" if m.matched else ("alive, not matched" if m.alive else "dead")
        text = f"  {m.name}: {state}, {m.rounds} round{'' if m.rounds == 1 else 's'}"
        if not m.alive:
            text += f"; died at step {m.died_step}, {report.trace}:{m.died_line}"
        lines.append(text + f"  ({m.location})")
        lines += format_explanation(m.explanation, report.trace, "    ")
        if with_goals:
            seq = " -> ".join("{" + ",".join(g) + "}" + f"@{s}" for s, g in m.goals)
            lines.append(f"    goals: {seq}")
    return "\n".join(lines)


def format_explanation(proof: dict | None, trace: str, indent: str) -> list[str]:
    """A proof tree as text: one line per node, children indented below it; a run of
    sibling atoms that differ only in their consecutive steps is one line."""
    if proof is None:
        return []
    if "unavailable" in proof:
        return [f"{indent}(no explanation: {proof['unavailable']})"]
    out: list[str] = []
    todo = [([proof], indent)]
    while todo:
        group, pad = todo.pop()
        node, last = group[0], group[-1]
        value = "true" if node["value"] else "false"
        where = "node {} of the route" if trace == "route" else trace + ":{}"
        if len(group) == 1:
            text = f"{pad}{node['formula']} is {value} at step {node['step']}"
            if node.get("line") is not None:
                text += f" ({where.format(node['line'])})"
        else:
            text = f"{pad}{node['formula']} is {value} at steps {node['step']}-{last['step']}"
            if node.get("line") is not None:
                text += f" ({where.format(str(node['line']) + '-' + str(last['line']))})"
        if node.get("binding"):
            text += " for " + ", ".join(f"{k} = {_show(v)}" for k, v in node["binding"].items())
        if node.get("atom"):  # with a run of steps, the first and the last step's values
            text += ": " + " ... ".join(_values(n["values"]) for n in (node, last)[:len(group)])
        if node.get("note"):
            text += f"  [{node['note']}]"
        out.append(text)
        todo.extend((g, pad + "  ") for g in reversed(_runs(node.get("children", ()))))
    return out


def _runs(children) -> list[list[dict]]:
    """Children grouped: consecutive leaves of one formula and value at consecutive
    steps (and one binding) together, every other child alone."""
    groups: list[list[dict]] = []
    for c in children:
        last = groups[-1][-1] if groups else None
        if (last is not None and c.get("atom") and last.get("atom")
                and c["formula"] == last["formula"] and c["value"] == last["value"]
                and c["step"] == last["step"] + 1 and c.get("binding") == last.get("binding")):
            groups[-1].append(c)
        else:
            groups.append([c])
    return groups


def _values(values: dict) -> str:
    """An atom's values: signals and predicates as read, a predicate's arguments as a tuple."""
    return ", ".join(f"{k} = ({', '.join(_show(x) for x in v)})" if k == "args"
                     else f"{k} = {_show(v)}" for k, v in values.items())


def _show(v) -> str:
    if isinstance(v, dict) and set(v) == {"fresh"}:
        return "(any other value)"
    if isinstance(v, list):
        return "{" + ", ".join(_show(x) for x in v) + "}"
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)
