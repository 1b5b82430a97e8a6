"""The one interface between the navigation stack and the compiled monitors.

Each layer loads its spec file with `rvspec.codegen.compile.load_spec` and talks to the generated
module's `Monitor` only through the small classes here.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from rvspec.nav.model.scenario import ScenarioError, SpecRef


def load_spec_module(ref: SpecRef, where: str, kind: str, scenario_file: str,
                     explain: bool = False, robustness: bool = False) -> ModuleType:
    """Compile and import `ref.file` (with its properties' robustness, if asked); check that
    it defines every name the layer uses.

    `kind` is "properties" or "missions"; problems are reported as `ScenarioError` naming
    the scenario key `where` (e.g. "specs.trajectory").
    """
    try:
        from rvspec.codegen.compile import load_spec
    except ImportError as exc:  # the compiler is a separate part of rvspec
        raise ScenarioError(f"{scenario_file}: {where}.file: the spec compiler is unavailable ({exc})") from None
    try:
        # Only what the layer uses is compiled (and checked in each batch).
        module = load_spec(str(ref.file), ref.names or None, explain=explain, robustness=robustness)
    except Exception as exc:  # a compile error must read as a scenario problem, not a traceback
        raise ScenarioError(f"{scenario_file}: {where}.file: cannot compile {ref.file}: {exc}") from None
    available = tuple(getattr(module, kind.upper(), ()))
    for i, name in enumerate(ref.names):
        if name not in available:
            raise ScenarioError(
                f"{scenario_file}: {where}.{kind}[{i}]: {ref.file} defines no {kind[:-1]} {name!r} "
                f"(it has {', '.join(available) or 'none'})"
            )
    check_layer_reads(module, ref, where, kind, scenario_file)
    return module


# What each layer's monitor is stepped with (labelling.Labeller.observe, RouteMonitor.violations).
LAYER_INPUTS = {
    "specs.trajectory": ("orientation", "clearance", "inside", "outside", "dangerously_close"),
    "specs.mission": ("orientation", "clearance", "inside", "outside", "dangerously_close"),
    "specs.route": ("visit",),
}


def check_layer_reads(module: ModuleType, ref: SpecRef, where: str, kind: str, scenario_file: str) -> None:
    """A layer's spec may read only what the layer provides: a property or mission reading
    anything else would see it absent at every step (e.g. CA, which reads dangerously_close,
    used as a route property). The error names the scenario key of the first such name."""
    provided = LAYER_INPUTS.get(where)
    readers = getattr(module, "_READERS", None)
    if provided is None or readers is None:
        return
    for signal, names in sorted(readers.items()):
        if signal in provided:
            continue
        name = names[0] if names else "?"
        key = f"{where}.{kind}[{ref.names.index(name)}]" if name in ref.names else f"{where}.file"
        raise ScenarioError(
            f"{scenario_file}: {key}: {name} reads {signal!r}, which the {where.split('.')[-1]} layer "
            f"does not provide (it provides {', '.join(provided)})"
        )


def observed_regions(module: ModuleType) -> set[str] | None:
    """The region names a spec module reads through `inside`/`outside`, if it says so.

    Reads the module's optional PREDICATE_VALUES ({predicate: tuple of constant arguments, or
    None when read under a quantifier}); None means "any region may matter".
    """
    values = getattr(module, "PREDICATE_VALUES", None)
    if values is None:
        return None
    names: set[str] = set()
    for pred in ("inside", "outside"):
        if pred in getattr(module, "PREDICATES", {}):
            v = values.get(pred)
            if v is None:
                return None
            names.update(v)
    return names


class SafetyMonitor:
    """The trajectory layer's monitor of one robot: checks rollouts, then steps for real.
    Its module is compiled with ``Monitor.explain`` (``load_spec_module(explain=True)``)."""

    def __init__(self, module: ModuleType, properties: tuple[str, ...]):
        self.properties = properties
        self.monitor = module.Monitor()
        self.last_verdicts: dict[str, bool] = {}
        preds = getattr(module, "PREDICATES", None)
        # the signals and predicates the monitor reads, when the module says (else: all)
        self.reads = None if preds is None else (
            set(preds) | set(getattr(module, "NUMERIC_SIGNALS", ())) | set(getattr(module, "BOOLEAN_SIGNALS", ()))
        )
        # the region names it reads through inside/outside, when the module says (else None)
        self.regions = observed_regions(module)

    def first_failures(self, inputs: dict) -> np.ndarray:
        """Earliest step (0..T-1) at which any property fails on each candidate, -1 if none."""
        result = self.monitor.batch(inputs)
        # as unsigned, "no failure" (-1) is the largest value: the earliest failure is the minimum
        first = np.asarray(result[self.properties[0]], dtype=np.int64).view(np.uint64)
        for name in self.properties[1:]:
            first = np.minimum(first, np.asarray(result[name], dtype=np.int64).view(np.uint64))
        return first.view(np.int64)

    def holds_throughout(self, inputs: dict) -> np.ndarray:
        """Whether every property holds at every step of each candidate (N,): exactly
        `first_failures(inputs) < 0` (a row has no earliest failure iff no property fails at
        any of its steps), from the verdicts' conjunction in one reduction rather than an
        earliest step per property."""
        verdicts = getattr(self.monitor, "batch_verdicts", None)
        if verdicts is None:
            return self.first_failures(inputs) < 0
        result = verdicts(inputs)
        every = result[self.properties[0]]
        for name in self.properties[1:]:
            every = every & result[name]
        return np.logical_and.reduce(every, axis=1)

    def min_robustness(self, inputs: dict) -> np.ndarray:
        """The least robustness of any property at any step of each candidate (N,), from the
        current state (the module must be compiled with robustness)."""
        result = self.monitor.batch_robustness(inputs)
        return np.minimum.reduce([result[name].min(axis=1) for name in self.properties])

    def step(self, state: dict) -> list[str]:
        """Advance with the robot's actual observations; returns the violated properties."""
        verdicts = self.monitor.step(state)
        self.last_verdicts = {name: bool(verdicts[name]) for name in self.properties}
        return [name for name in self.properties if not verdicts[name]]

    def reset(self) -> None:
        """Back to the state before the first step."""
        self.monitor.reset()

    def explain(self, name: str) -> dict | None:
        """A proof of property ``name``'s verdict at the last step (``Monitor.explain``),
        None when the module was compiled without it."""
        explain = getattr(self.monitor, "explain", None)
        return None if explain is None else explain(name)


class RouteMonitor:
    """The route layer's monitor: checks candidate routes node by node."""

    def __init__(self, module: ModuleType, properties: tuple[str, ...]):
        self.module = module
        self.properties = properties

    def fresh(self):
        return self.module.Monitor()

    def violations(self, monitor, node: str) -> list[str]:
        """Step `monitor` with a visit of `node`; returns the violated properties."""
        verdicts = monitor.step({"visit": {node}})
        return [name for name in self.properties if not verdicts[name]]

    def accepts(self, nodes: list[str], monitor=None) -> bool:
        """Whether every property holds at every node of the route, fed after `monitor`'s past."""
        m = self.fresh() if monitor is None else monitor.copy()
        return all(not self.violations(m, node) for node in nodes)


class MissionMonitor:
    """The mission layer's monitor of one robot and its mission."""

    def __init__(self, module: ModuleType, mission: str):
        self.mission = mission
        self.monitor = module.Monitor()
        self.goals: frozenset[str] = frozenset(self.monitor.goals(mission))
        self.rounds = 0
        self.alive = True

    def step(self, state: dict):
        """Advance with the robot's actual observations; updates goals, rounds, alive."""
        status = self.monitor.step(state)[self.mission]
        self.goals = frozenset(status.goals)
        self.rounds = int(status.rounds)
        self.alive = bool(status.alive)
        return status
