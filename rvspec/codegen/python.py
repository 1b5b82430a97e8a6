"""Code generation: a resolved, optimised Spec -> a standalone Python module.

The module evaluates every subformula once per step, in DAG order, as
straight-line code over local variables; temporal operators keep their state
in ``__slots__`` of the ``Monitor``. The same DAG is generated a second time
as numpy code over (N, T) arrays for ``batch``. Spec identifiers and
constants only ever reach the generated text through ``repr`` (in string
literals) or ``comment_text`` (in comments), never as Python names.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

from rvspec import __version__
from rvspec.codegen import robustness as _robustness
from rvspec.codegen.expressions import BATCH, SCALAR, STATELESS, stateless_expr
from rvspec.codegen.first_order import (
    ScopePlanner,
    ScopeWriter,
    context_text,
    positive_foralls,
    quant_constructor,
    slot_in_bits,
    witness_tree,
)
from rvspec.codegen.runtime import runtime_source
from rvspec.codegen.writer import CodeWriter, comment_text
from rvspec.codegen.writer import float_literal as _float_literal
from rvspec.errors import SpecError
from rvspec.lang import ir
from rvspec.lang.passes.share import Dag

_CMP_OPS = {"<", "<=", ">", ">=", "==", "!="}
# How deep inlined subexpressions may nest in one generated expression.
MAX_INLINE_DEPTH = 20
# numpy's & and | are binary operators, nested in Python's syntax tree: long
# conjunctions are written as balanced groups of this many operands.
BATCH_GROUP = 32
SNIPPET_LENGTH = 160  # characters of spec text quoted in a generated comment


@dataclass
class Inputs:
    """What a spec reads from each step, and which properties read it."""

    booleans: dict[str, list[str]]
    numbers: dict[str, list[str]]
    predicates: dict[str, tuple[int, list[str]]]  # name -> (arity, readers)
    uses_time: bool
    uses_steps: bool


class ModuleGenerator:
    """Writes the generated module for one spec.

    ``components`` are extra parts with their own state (missions); each has
    a ``name`` and provides ``formulas()`` (the formulas it reads each step,
    evaluated with the rest of the DAG), ``slots()`` ([(slot, initial value
    expression)], copied by reference in ``copy``), ``emit_reset(w)`` and
    ``emit_copy(w)`` (extra lines; ``m`` is the copy), ``emit_step(w, local_of)``
    returning {name: result expression} (``local_of`` maps each of its formulas
    to the expression holding its value), ``emit_module(w)`` (module-level
    code) and ``emit_methods(w)`` (extra ``Monitor`` methods).
    """

    def __init__(self, spec: ir.Spec, source_text: str | None = None, components=(),
                 explain: bool = False, robustness: bool = False):
        self.spec = spec
        self.explain = explain
        # with robustness, each step also computes the properties' robustness (codegen/robustness.py)
        self.robust = robustness
        self.source_text = source_text
        self.components = list(components)
        self.w = CodeWriter()
        self.slots_in_locals = False
        self.planner = ScopePlanner(source_text)
        self.dag = Dag(on_quantifier=self.planner.top_level)
        self.roots: dict[str, int] = {}
        for p in spec.properties:
            self.roots[p.name] = self.dag.add(p.formula)
        self.component_roots: list[int] = []
        for c in self.components:
            for f in c.formulas():
                self.component_roots.append(self.dag.add(f))
        self.inputs = self._collect_inputs()
        self.slots: list[tuple[str, str]] = []  # (slot name, initial value expression)
        self.windows: set[str] = set()
        for k, node in enumerate(self.dag.nodes):
            self._plan_state(k, node)
        if robustness:
            _robustness.refuse_unsupported(self)
            _robustness.plan_slots(self)
        for c in self.components:
            self.slots.extend(c.slots())
        # Monitor.explain: the properties as written (not optimised), as the runtime's
        # proof rules read them (rvspec/codegen/explain.py, runtime ``_xp_*``)
        self.explained, self.explained_missions = self._explained_formulas()

    def _explained_formulas(self) -> tuple[dict, dict]:
        """The properties as written, encoded, and per mission (its position automaton's
        atoms as written, encoded; first; follow; location)."""
        if not self.explain or self.source_text is None:
            return {}, {}
        from rvspec.codegen.explain import encode
        from rvspec.lang.build import build
        from rvspec.lang.passes.resolve import resolve
        from rvspec.semantics.glushkov import automaton

        written = resolve(build(self.source_text, self.spec.path), self.source_text)
        wanted = {p.name for p in self.spec.properties}
        properties = {p.name: encode(p.formula, self.source_text)[0]
                      for p in written.properties if p.name in wanted}
        wanted = {m.name for m in self.spec.missions}
        missions = {}
        for m in written.missions:
            if m.name in wanted:
                aut = automaton(m.regex)
                missions[m.name] = (tuple(encode(a, self.source_text)[0] for a in aut.atoms),
                                    tuple(sorted(aut.first)),
                                    tuple(tuple(sorted(f)) for f in aut.follow),
                                    str(m.regex.span) if m.regex.span else None)
        return properties, missions

    @property
    def keeps_history(self) -> bool:
        """Whether Monitor.step keeps the last steps, to explain (Monitor.explain)."""
        return bool(self.explained or self.explained_missions)

    def _explain_rules(self) -> str:
        """The runtime's proof rules the explained formulas use, as a dict display."""
        from rvspec.codegen.explain import RULES

        kinds: set[str] = set()
        todo = list(self.explained.values())
        todo.extend(a for atoms, *_ in self.explained_missions.values() for a in atoms)
        while todo:
            f = todo.pop()
            kinds.add(f[0])
            if f[0] in ("and", "or"):
                todo.extend(f[4])
            elif f[0] in ("not", "prev", "once", "hist"):
                todo.append(f[4])
            elif f[0] in ("implies", "iff", "since"):
                todo.extend((f[4], f[5]))
            elif f[0] in ("forall", "exists"):
                todo.append(f[6])
        return "{" + ", ".join(f"{k!r}: {RULES[k].__name__}" for k in sorted(kinds)
                               if k in RULES) + "}"

    # ------------------------------------------------------------ analysis

    def _readers(self) -> dict[int, set[str]]:
        """For each DAG node, the properties (and missions) that depend on it."""
        readers: dict[int, set[str]] = {k: set() for k in range(len(self.dag.nodes))}

        def mark(k: int, name: str):
            if name in readers[k]:
                return
            readers[k].add(name)
            for child in ir.children(self.dag.nodes[k]):
                if child in self.dag.ids:
                    mark(self.dag.ids[child], name)

        for name, k in self.roots.items():
            mark(k, name)
        for c in self.components:
            for f in c.formulas():
                mark(self.dag.ids[f], c.name)
        return readers

    def _collect_inputs(self) -> Inputs:
        readers = self._readers()
        booleans: dict[str, set[str]] = {}
        numbers: dict[str, set[str]] = {}
        predicates: dict[str, tuple[int, set[str]]] = {}
        uses_time = uses_steps = False
        nodes = [(k, node) for k, node in enumerate(self.dag.nodes)]
        for k, node in list(nodes):
            scope = self.planner.scopes.get(node)
            if scope is not None:
                nodes.extend((k, inner) for inner in scope.all_nodes())
        for k, node in nodes:
            match node:
                case ir.BoolSignal(name=n):
                    booleans.setdefault(n, set()).update(readers[k])
                case ir.NumSignal(name=n):
                    numbers.setdefault(n, set()).update(readers[k])
                case ir.Pred(name=n, args=args):
                    arity, rs = predicates.setdefault(n, (len(args), set()))
                    rs.update(readers[k])
            interval = getattr(node, "interval", None)
            if interval is not None:
                if interval.unit == "seconds":
                    uses_time = True
                else:
                    uses_steps = True
        return Inputs(
            {n: sorted(r) for n, r in booleans.items()},
            {n: sorted(r) for n, r in numbers.items()},
            {n: (a, sorted(r)) for n, (a, r) in predicates.items()},
            uses_time, uses_steps)

    def _plan_state(self, k: int, node: ir.Node) -> None:
        match node:
            case ir.Previously() | ir.Once(interval=None) | ir.Since(interval=None):
                self.slots.append((f"_s{k}", "False"))
            case ir.Historically(interval=None):
                self.slots.append((f"_s{k}", "True"))
            case ir.Once(interval=i) | ir.Historically(interval=i) | ir.Since(interval=i):
                if i.hi is None:  # one clock value: the oldest live candidate
                    self.slots.append((f"_s{k}", "None"))
                elif i.lo == 0:  # one clock value: the newest candidate, -inf for none
                    self.slots.append((f"_s{k}", "-_math.inf"))
                else:
                    self.slots.append((f"_s{k}", f"_Window({_float_literal(i.lo)}, "
                                       f"{_float_literal(i.hi)})"))
                    self.windows.add(f"_s{k}")
            case ir.Quantifier():
                scope = self.planner.scopes[node]
                names = self._input_tuple()
                preds = {n[5:]: i for i, n in enumerate(names) if n.startswith("pred:")}
                self.slots.append((f"_s{k}", quant_constructor(
                    scope, names.index("steps"), preds)))
                self.windows.add(f"_s{k}")

    # ------------------------------------------------------------ module

    def generate(self) -> str:
        w = self.w
        self._header()
        at = len(w.lines)
        w.line()
        self._constants()
        self._scopes()
        for c in self.components:
            c.emit_module(w)
        w.line()
        self._monitor_class()
        # the runtime goes above the generated code, only the part of it that code names
        runtime = runtime_source("\n".join(w.lines[at:])).rstrip("\n").split("\n")
        w.lines[at:at] = runtime
        w.line_map[:] = [(line + len(runtime) if line > at else line, spec) for line, spec in w.line_map]
        w.line()
        w.line("# (line of this module, line of the spec) for the code generated from spec text")
        w.line(f"LINE_MAP = {tuple(w.line_map)!r}")
        return w.source()

    def _header(self) -> None:
        w = self.w
        digest = hashlib.sha256((self.source_text or "").encode("utf-8")).hexdigest()[:16]
        w.comment(f"Generated by rvspec {__version__} from {self.spec.path} "
                  f"(sha256 {digest}). Do not edit: edit the spec and recompile.")
        for p in self.spec.properties:
            w.comment(f"property {p.name}: {p.span}")
        for m in self.spec.missions:
            w.comment(f"mission {m.name}: {m.span}")
        w.line('"""Runtime monitor generated by rvspec from ' + repr(comment_text(self.spec.path))[1:-1]
               .replace('"', "'") + '.')
        w.line()
        w.line("Monitor().step(state) checks one step; batch(inputs) checks candidate")
        w.line("futures; the module imports nothing from rvspec.")
        w.line('"""')

    def _constants(self) -> None:
        w = self.w
        props = tuple(p.name for p in self.spec.properties)
        missions = tuple(m.name for m in self.spec.missions)
        w.line(f"PROPERTIES = {props!r}")
        w.line(f"MISSIONS = {missions!r}")
        w.line(f"SPEC_FILE = {self.spec.path!r}")
        locs = {p.name: (p.span.line, p.span.column) for p in self.spec.properties if p.span}
        locs.update({m.name: (m.span.line, m.span.column) for m in self.spec.missions if m.span})
        w.line(f"SOURCE_LOCATIONS = {locs!r}")
        inputs = self.inputs
        w.line(f"BOOLEAN_SIGNALS = {tuple(sorted(inputs.booleans))!r}")
        w.line(f"NUMERIC_SIGNALS = {tuple(sorted(inputs.numbers))!r}")
        preds = {n: a for n, (a, _) in inputs.predicates.items()}
        w.line(f"PREDICATES = {dict(sorted(preds.items()))!r}")
        w.line(f"PREDICATE_VALUES = {self._predicate_values()!r}")
        w.line(f"USES_TIME = {inputs.uses_time!r}")
        self._declarations()
        readers = {n: tuple(r) for n, r in inputs.booleans.items()}
        readers.update({n: tuple(r) for n, r in inputs.numbers.items()})
        readers.update({n: tuple(r) for n, (_, r) in inputs.predicates.items()})
        if inputs.uses_time:
            readers.setdefault("time", tuple(sorted(self._time_readers())))
        w.line(f"_READERS = {dict(sorted(readers.items()))!r}")
        batch_names = sorted(set(inputs.booleans) | set(inputs.numbers) | set(inputs.predicates))
        w.line(f"_BATCH_NAMES = {tuple(batch_names)!r}")
        w.line(f"_WITNESS = {self._witness_table()!r}")
        if self.keeps_history:
            w.line("# The steps Monitor.step keeps to explain a verdict (Monitor.explain).")
            w.line("EXPLAIN_HISTORY = 1000")
            w.line(f"_XP_FORMULAS = {self.explained!r}")
            w.line(f"_XP_MISSIONS = {self.explained_missions!r}")

    def _witness_table(self) -> dict:
        """For each property: (slot, witness tree) of the foralls that name a
        falsifying binding when false (see ``first_order.positive_foralls``)."""
        table = {}
        for p in self.spec.properties:
            entries = tuple((f"_s{self.dag.ids[q]}", witness_tree(self.planner.scopes[q],
                                                                    slot_in_bits))
                            for q in positive_foralls(p.formula, falsified=False))
            if entries:
                table[p.name] = entries
        return table

    def _declarations(self) -> None:
        """The spec's declared inputs as plain data: DECLARED_INPUTS is None when
        it declares none, else {name: "bool" | "number" | (argument domain, ...)};
        DOMAINS gives the values of the domains that type arguments ("any": none)."""
        declared = self.spec.declared
        if declared is not None:
            declared = {d.name: d.arg_types if d.kind == "predicate" else d.kind
                        for d in sorted(declared, key=lambda d: d.name)}
        self.w.line(f"DECLARED_INPUTS = {declared!r}")
        self.w.line(f"DOMAINS = {dict(self.spec.domains)!r}")

    def _predicate_values(self) -> dict:
        """For each predicate, the constant arguments the spec reads it with
        (sorted), or None where a quantified variable reads any value."""
        out: dict = {}
        nodes = list(self.dag.nodes)
        for scope in self.planner.scopes.values():
            nodes.extend(scope.all_nodes())
        for node in nodes:
            if not isinstance(node, ir.Pred):
                continue
            if any(isinstance(a, ir.Var) for a in node.args):
                out[node.name] = None
            elif out.get(node.name, ()) is not None:
                values = tuple(a.value for a in node.args)
                out.setdefault(node.name, set()).add(values[0] if len(values) == 1 else values)
        return {n: None if v is None else tuple(sorted(v, key=repr))
                for n, v in sorted(out.items())}

    def _input_tuple(self):
        """The names in ``I``, the step's inputs handed to quantifier bodies."""
        names = ["pred:" + n for n in sorted(self.inputs.predicates)] + ["steps"]
        if self.inputs.uses_time:
            names.append("seconds")
        return names

    def _scopes(self) -> None:
        if not self.planner.scopes:
            return
        names = self._input_tuple()
        preds = {n[5:]: i for i, n in enumerate(names) if n.startswith("pred:")}
        clocks = {n: i for i, n in enumerate(names) if not n.startswith("pred:")}
        writer = ScopeWriter(self.w, preds, clocks, self._snippet)
        self.w.line()
        for scope in self.planner.scopes.values():
            writer.write(scope)

    def _context(self, scope, ref) -> str:
        """The shared context of a top-level scope (see ``context_text``)."""
        names = self._input_tuple()
        preds = {n[5:]: i for i, n in enumerate(names) if n.startswith("pred:")}
        return context_text(scope, ref, preds)

    def _time_readers(self):
        names = set()
        for p in self.spec.properties:
            if _uses_seconds(p.formula):
                names.add(p.name)
        return names or {p.name for p in self.spec.properties}

    # ------------------------------------------------------------ class

    def _monitor_class(self) -> None:
        w = self.w
        slot_names = ["_n", "_t"] + [s for s, _ in self.slots]
        if self.keeps_history:
            slot_names.append("_h")
        w.line("class Monitor:")
        with w.indent():
            w.line('"""One monitor for every property and mission of the spec."""')
            w.line()
            w.line(f"__slots__ = {tuple(slot_names)!r}")
            w.line()
            w.line("def __init__(self):")
            with w.indent():
                w.line("self.reset()")
            w.line()
            w.line("def reset(self):")
            with w.indent():
                w.line('"""Back to the state before the first step."""')
                w.line("self._n = 0")
                w.line("self._t = None")
                for name, init in self.slots:
                    w.line(f"self.{name} = {init}")
                if self.keeps_history:
                    w.line("self._h = _deque(maxlen=EXPLAIN_HISTORY)")
                for c in self.components:
                    c.emit_reset(w)
            w.line()
            w.line("def copy(self):")
            with w.indent():
                w.line('"""An independent monitor in the same state."""')
                w.line("m = Monitor.__new__(Monitor)")
                for name in slot_names:
                    if name in self.windows or name == "_h":
                        w.line(f"m.{name} = self.{name}.copy()")
                    else:
                        w.line(f"m.{name} = self.{name}")
                for c in self.components:
                    c.emit_copy(w)
                w.line("return m")
            w.line()
            w.line("def witness(self, name):")
            with w.indent():
                w.line('"""A binding that falsifies property ``name`` now, {variable: value as')
                w.line("text}: its outermost forall variables over every value (exists has no")
                w.line("single falsifying value: its variables are left out), the smallest")
                w.line("value first (numbers by value, then text); None if the property")
                w.line('holds or has no such forall."""')
                w.line("return _monitor_witness(self, _WITNESS, PROPERTIES, name)")
            w.line()
            if self.keeps_history:
                w.line("def explain(self, name):")
                with w.indent():
                    w.line('"""A proof of property ``name``\'s verdict at the last step: a tree')
                    w.line("{formula, location, step, value, children} following the formula,")
                    w.line("leaves ``atom`` with the ``values`` read from the trace. Worked out")
                    w.line("from the last EXPLAIN_HISTORY steps given to ``step`` (``run`` and")
                    w.line("``run_columns`` keep none); {\"unavailable\": why} when the verdict")
                    w.line("depends on more. For a mission, the proof of its death (it needs every")
                    w.line('step since the start); {"unavailable": why} while it is alive."""')
                    w.line("return _monitor_explain(self._h, self._n, _XP_FORMULAS, "
                           f"{self._explain_rules()}, name, _XP_MISSIONS)")
                w.line()
            w.line("@property")
            w.line("def steps(self):")
            with w.indent():
                w.line('"""How many steps the monitor has seen."""')
                w.line("return self._n")
            w.line()
            self._step_method()
            w.line()
            self._batch_methods()
            _robustness.emit_methods(self)
            if not self.planner.scopes and not self.components and not self.robust:
                w.line()
                self._columns_method()
            for c in self.components:
                c.emit_methods(w)

    # ------------------------------------------------------------ step

    def _step_method(self) -> None:
        w = self.w
        w.line("def step(self, state):")
        with w.indent():
            w.line('"""Check one step; return {property: holds now, mission: status}."""')
            w.line("n = self._n")
            self.slots_in_locals = False
            results = self._step_body()
            if self.robust:
                _robustness.emit_store(self, self.rresults)
            if self.keeps_history:
                w.line("self._h.append(state)")
            w.line("self._n = n + 1")
            items = ", ".join(f"{name!r}: {expr}" for name, expr in results.items())
            w.line(f"return {{{items}}}")
        w.line()
        self._run_method()

    def _run_method(self) -> None:
        """``run(states)``: the step code inside one loop, its state in locals."""
        w = self.w
        w.line("def run(self, states, on_violation=None, every=False, counts=None):")
        with w.indent():
            w.line('"""Check a stream of steps; return {property: the first step (counted')
            w.line("from reset) at which it fails in this stream, or -1}. ``on_violation(name,")
            w.line("step)`` is called at each property's first failure (with ``every``, at each")
            w.line("failing step); ``counts``, a dict, receives {property: failing steps in this")
            w.line("stream}. Faster than calling step in a loop; the monitor ends in the state")
            w.line('after the last step."""')
            if self.components:
                w.line("first = dict.fromkeys(PROPERTIES, -1)")
                w.line("failed = dict.fromkeys(PROPERTIES, 0)")
                w.line("for state in states:")
                with w.indent():
                    w.line("verdicts = self.step(state)")
                    w.line("for name in PROPERTIES:")
                    with w.indent():
                        w.line("if not verdicts[name]:")
                        with w.indent():
                            w.line("failed[name] += 1")
                            w.line("if first[name] < 0 or every:")
                            with w.indent():
                                w.line("if first[name] < 0:")
                                with w.indent():
                                    w.line("first[name] = self._n - 1")
                                w.line("if on_violation is not None:")
                                with w.indent():
                                    w.line("on_violation(name, self._n - 1)")
                w.line("if counts is not None:")
                with w.indent():
                    w.line("counts.update(failed)")
                w.line("return first")
                return
            slot_names = ["_t"] + [name for name, _ in self.slots]
            if self.keeps_history:
                w.line("self._h.clear()  # the steps kept to explain follow the last one")
            w.line("n = self._n")
            # locals are read faster than globals in the loop
            w.line("dict_, float_, int_ = dict, float, int")
            if self.inputs.predicates:
                w.line("empty_, frozenset_, set_ = _EMPTY, frozenset, set")
            if any(arity > 1 for arity, _ in self.inputs.predicates.values()):
                w.line("tuple_, len_ = tuple, len")
            for name in slot_names:
                w.line(f"{name} = self.{name}")
            firsts = {name: f"f{i}" for i, name in enumerate(self.roots)}
            failed = {name: f"c{i}" for i, name in enumerate(self.roots)}
            if firsts:
                w.line(" = ".join(firsts.values()) + " = -1")
                w.line(" = ".join(failed.values()) + " = 0")
            w.line("try:")
            with w.indent():
                w.line("for state in states:")
                with w.indent():
                    self.slots_in_locals = True
                    results = self._step_body()
                    if self.robust:
                        _robustness.emit_store(self, self.rresults)
                    self.slots_in_locals = False
                    for name, f in firsts.items():
                        # one test per property on a step that holds, as without counting
                        w.line(f"if not {results[name]}:")
                        with w.indent():
                            w.line(f"{failed[name]} += 1")
                            w.line(f"if {f} < 0:")
                            with w.indent():
                                w.line(f"{f} = n")
                                w.line("if on_violation is not None:")
                                with w.indent():
                                    w.line(f"on_violation({name!r}, n)")
                            w.line("elif every:")
                            with w.indent():
                                w.line(f"on_violation({name!r}, n)")
                    w.line("n += 1")
            w.line("finally:")
            with w.indent():
                w.line("self._n = n")
                for name in slot_names:
                    w.line(f"self.{name} = {name}")
                w.line("if counts is not None:")
                with w.indent():
                    items = ", ".join(f"{name!r}: {c}" for name, c in failed.items())
                    w.line(f"counts.update({{{items}}})")
            items = ", ".join(f"{name!r}: {f}" for name, f in firsts.items())
            w.line(f"return {{{items}}}")

    def _step_body(self) -> dict[str, str]:
        """Read and check one step's inputs (``state``, step ``n``), evaluate
        the DAG; return the result expression of every property and mission."""
        w = self.w
        inputs = self.inputs
        w.line(f"if state.__class__ is not {self._hot('dict')}:")
        with w.indent():
            w.line("state = _as_state(state, n)")
        self.local: dict[str, str] = {}
        needs = [n for n in sorted(inputs.booleans)] + [n for n in sorted(inputs.numbers)]
        if inputs.uses_time:
            needs.append("time")
        if needs:
            w.line("try:")
            with w.indent():
                for i, name in enumerate(needs):
                    var = f"i{i}"
                    self.local[name] = var
                    w.line(f"{var} = state[{name!r}]")
            w.line("except KeyError as e:")
            with w.indent():
                w.line("raise _missing(e.args[0], n, _READERS[e.args[0]]) from None")
        for name in sorted(inputs.booleans):
            var = self.local[name]
            w.line(f"if {var} is not True and {var} is not False:")
            with w.indent():
                w.line(f"{var} = _as_bool({var}, {name!r}, n)")
        numeric = sorted(inputs.numbers) + (["time"] if inputs.uses_time else [])
        for name in numeric:
            var = self.local[name]
            w.line(f"if {var}.__class__ is not {self._hot('float')} and {var}.__class__ is not "
                   f"{self._hot('int')} or {var} != {var}:")
            with w.indent():
                w.line(f"{var} = _as_number({var}, {name!r}, n)")
        if inputs.uses_time:
            t = self._slot("_t")
            w.line(f"{t} = _check_time({self.local['time']}, {t}, n)")
        for i, (name, (arity, _)) in enumerate(sorted(inputs.predicates.items())):
            var = f"p{i}"
            self.local["pred:" + name] = var
            w.line(f"{var} = state.get({name!r}, {self._hot('_EMPTY')})")
            if self.slots_in_locals:
                w.line(f"if {var}.__class__ is not frozenset_ and {var}.__class__ is not set_:")
            else:
                w.line(f"if {var}.__class__ not in _SETS:")
            with w.indent():
                w.line(f"{var} = _as_collection({var}, {name!r}, {arity}, n)")
            if arity > 1:
                # the check inlined (a call per step costs more than the test): only an
                # odd value calls _check_arity, which raises or accepts it
                w.line(f"elif {var}:")
                with w.indent():
                    w.line(f"for tup in {var}:")
                    with w.indent():
                        w.line(f"if tup.__class__ is not {self._hot('tuple')} or "
                               f"{self._hot('len')}(tup) != {arity}:")
                        with w.indent():
                            w.line(f"_check_arity({var}, {name!r}, {arity}, n)")
        if self.planner.scopes:
            parts = [self.local[n] if n.startswith("pred:") else
                     ("n" if n == "steps" else self.local["time"])
                     for n in self._input_tuple()]
            w.line(f"I = ({''.join(p + ', ' for p in parts)})")
        last_line = None
        self.leaf: dict[int, str] = {}
        self.inline_depth: dict[int, int] = {}
        self.inline = self._inlinable()
        for k, node in enumerate(self.dag.nodes):
            last_line = self._spec_comment(node, last_line)
            self._scalar_node(k, node)
        results = {name: self._v(self.dag.nodes[k]) for name, k in self.roots.items()}
        local_of = {f: self._v(f) for c in self.components for f in c.formulas()}
        for c in self.components:
            results.update(c.emit_step(w, local_of))
        if self.robust:
            self.rresults = _robustness.emit_step(self)
        return results

    def _spec_comment(self, node, last_line):
        """``# file:line:col text`` before the code of a node from a new spec
        line (leaves are used in place and get none); returns the line."""
        if node.span is None or node.span.line == last_line or isinstance(
                node, (ir.Number, ir.BoolConst, ir.BoolSignal, ir.NumSignal)):
            return last_line
        self.w.comment(f"{node.span} {self._snippet(node)}")
        return node.span.line

    def _snippet(self, node) -> str:
        if self.source_text is None or node.span is None:
            return ""
        lines = self._source_lines()
        s = node.span
        if s.line != s.end_line or s.line > len(lines):
            text = lines[s.line - 1][s.column - 1:] if s.line <= len(lines) else ""
            return text.strip()[:SNIPPET_LENGTH] + " ..."
        text = lines[s.line - 1][s.column - 1: s.end_column - 1]
        return text if len(text) <= SNIPPET_LENGTH else text[:SNIPPET_LENGTH] + " ..."

    def _source_lines(self) -> list[str]:
        if getattr(self, "_lines", None) is None:  # split once, not once per node
            self._lines = self.source_text.splitlines()
        return self._lines

    def _v(self, node) -> str:
        k = self.dag.ids[node]
        return self.leaf.get(k, f"v{k}")

    def _inlinable(self) -> set[int]:
        """Pure nodes read once, by one other node: written into that node's
        expression instead of a local of their own (fewer stores and loads in
        the hot loop). Divisions stay statements, so that a division by zero
        is reported even where ``and``/``or`` would skip it."""
        uses = [0] * len(self.dag.nodes)
        for node in self.dag.nodes:
            for child in ir.children(node):
                if child in self.dag.ids:
                    uses[self.dag.ids[child]] += 1
            scope = self.planner.scopes.get(node)
            for h in scope.hoisted if scope is not None else ():
                uses[self.dag.ids[h]] += 2
        for k in self.roots.values():
            uses[k] += 2
        for c in self.components:
            for f in c.formulas():
                uses[self.dag.ids[f]] += 2
        return {k for k, node in enumerate(self.dag.nodes)
                if uses[k] == 1 and (isinstance(node, ir.Pred) or isinstance(node, STATELESS))
                and not (isinstance(node, ir.Arith) and node.op == "/")}

    def _pure(self, k: int, expr: str, span) -> None:
        # Inlined expressions nest; past a few levels a local breaks the nesting,
        # since Python's own parser and compiler refuse deeply nested expressions.
        depth = 1 + max((self.inline_depth.get(self.dag.ids.get(c), 0)
                         for c in ir.children(self.dag.nodes[k])), default=0)
        if k in self.inline and depth <= MAX_INLINE_DEPTH:
            self.leaf[k] = f"({expr})"
            self.inline_depth[k] = depth
        else:
            self.w.line(f"v{k} = {expr}", span)

    def _hot(self, name: str) -> str:
        """A global read in the step code for every step (a local copy in
        ``run``, where locals are read faster)."""
        return name.strip("_").lower() + "_" if self.slots_in_locals else name

    def _slot(self, name: str) -> str:
        """A state slot in the code being written: an attribute in ``step``,
        a local variable in ``run``'s loop."""
        return name if self.slots_in_locals else f"self.{name}"

    def _scalar_node(self, k: int, node: ir.Node) -> None:
        w, v = self.w, f"v{k}"
        span = node.span
        sk = self._slot(f"_s{k}")
        match node:
            # Leaves are used in place, not copied into locals.
            case ir.BoolConst(value=b):
                self.leaf[k] = repr(b)
            case ir.BoolSignal(name=n) | ir.NumSignal(name=n):
                self.leaf[k] = self.local[n]
            case ir.Number(value=x):
                self.leaf[k] = _float_literal(x)
            case ir.Pred(name=n, args=args):
                values = tuple(a.value for a in args)
                key = values[0] if len(values) == 1 else values
                self._pure(k, f"{key!r} in {self.local['pred:' + n]}", span)
            case _ if isinstance(node, STATELESS):
                self._pure(k, stateless_expr(node, self._v, SCALAR), span)
            case ir.Previously(arg=a):
                w.line(f"{v} = {sk}", span)
                w.line(f"{sk} = {self._v(a)}")
            case ir.Once(arg=a, interval=None):
                w.line(f"{v} = {sk} = {sk} or {self._v(a)}", span)
            case ir.Historically(arg=a, interval=None):
                w.line(f"{v} = {sk} = {sk} and {self._v(a)}", span)
            case ir.Since(left=a, right=b, interval=None):
                w.line(f"{v} = {sk} = {self._v(b)} or ({self._v(a)} and {sk})", span)
            case ir.Once(arg=a, interval=i):
                self._window_step(v, sk, i, "True", self._v(a), span)
            case ir.Historically(arg=a, interval=i):
                self._window_step(v, sk, i, "True", f"not {self._v(a)}", span)
                w.line(f"{v} = not {v}")
            case ir.Since(left=a, right=b, interval=i):
                self._window_step(v, sk, i, self._v(a), self._v(b), span)
            case ir.Quantifier():
                scope = self.planner.scopes[node]
                w.line(f"{v} = {sk}.step((), I, {self._context(scope, self._v)})[0]", span)
            case _:
                raise SpecError.at(span, f"cannot generate code for {type(node).__name__}",
                                   self.source_text)

    def _window_step(self, v: str, sk: str, i: ir.Interval, a: str, b: str, span) -> None:
        """``a since[lo:hi] b``; the one-value windows are written out in place."""
        w, c = self.w, self._clock(i)
        if i.hi is None:  # the oldest live candidate counts
            if a != "True":
                w.line(f"if not ({a}):", span)
                with w.indent():
                    w.line(f"{sk} = None")
            w.line(f"if ({b}) and {sk} is None:", span)
            with w.indent():
                w.line(f"{sk} = {c}")
            w.line(f"{v} = {sk} is not None and {c} - {sk} >= {_bound(i, i.lo)}")
        elif i.lo == 0:  # the newest candidate counts; -inf stands for none
            w.line(f"if {b}:", span)
            with w.indent():
                w.line(f"{sk} = {c}")
            if a != "True":
                w.line(f"elif not ({a}):")
                with w.indent():
                    w.line(f"{sk} = -_math.inf")
            w.line(f"{v} = {c} - {sk} <= {_bound(i, i.hi)}")
        else:
            w.line(f"{v} = {sk}.update({c}, {a}, {b})", span)

    def _clock(self, interval: ir.Interval) -> str:
        return self.local["time"] if interval.unit == "seconds" else "n"

    # ------------------------------------------------------------ batch

    def _batch_methods(self) -> None:
        w = self.w
        w.line("def batch_verdicts(self, inputs, time=None):")
        with w.indent():
            w.line('"""Verdicts of every property over N candidate futures of T steps from')
            w.line("the current state, which is left as it is: {property: bool array (N, T)}.")
            w.line("``inputs`` maps signals to (N, T) arrays (or arrays that broadcast to")
            w.line('it) and predicates to {value: bool array}; ``time`` gives the clock."""')
            w.line("if not isinstance(inputs, dict):")
            with w.indent():
                w.line("raise MonitorInputError('batch inputs must be a dict of arrays')")
            if self.planner.scopes:
                w.line("# quantifiers over every value: candidates are stepped, not vectorised")
                w.line("return _batch_by_stepping(self, inputs, time, _BATCH_NAMES)")
        if self.planner.scopes:
            return self._batch_first_false()
        with w.indent():
            w.line("shape = _batch_shape(inputs, _BATCH_NAMES, time)")
            self._batch_inputs("self._n", "batch")
            self.bleaf: dict[int, str] = {}
            last_line = None
            for k, node in enumerate(self.dag.nodes):
                last_line = self._spec_comment(node, last_line)
                self._batch_node(k, node)
            items = ", ".join(f"{name!r}: {self._bv(self.dag.nodes[k])}"
                              for name, k in self.roots.items())
            w.line(f"return {{{items}}}")
        self._batch_first_false()

    def _batch_inputs(self, first_step: str, method: str) -> None:
        """The batch code's inputs read and checked: signals as (N, T) arrays
        (``i``/``x`` locals), the clocks (``c_steps`` from ``first_step``, ``c_time``)."""
        w, inputs = self.w, self.inputs
        w.line("zeros = _np.zeros(shape, dtype=bool)")
        self.blocal: dict[str, str] = {}
        for i, name in enumerate(sorted(inputs.booleans)):
            self.blocal[name] = f"i{i}"
            w.line(f"i{i} = _batch_bool(inputs, {name!r}, shape, _READERS[{name!r}])")
        for i, name in enumerate(sorted(inputs.numbers)):
            self.blocal[name] = f"x{i}"
            w.line(f"x{i} = _batch_num(inputs, {name!r}, shape, _READERS[{name!r}])")
        if inputs.uses_steps:
            w.line(f"c_steps = _batch_clock({first_step}, shape, None, None)")
        if inputs.uses_time:
            w.line("if time is None:")
            with w.indent():
                w.line(f"raise MonitorInputError('this spec measures time: {method} needs "
                       "time=', None, 'time')")
            w.line("c_time = _batch_clock(0, shape, time, self._t)")

    def _batch_first_false(self) -> None:
        w = self.w
        w.line()
        w.line("def batch(self, inputs, time=None):")
        with w.indent():
            w.line('"""For each property, the first step (0..T-1) at which each candidate')
            w.line('future fails it, or -1 where it holds throughout: int array (N,)."""')
            w.line("verdicts = self.batch_verdicts(inputs, time)")
            w.line("return {name: _first_false(v) for name, v in verdicts.items()}")

    def _bv(self, node) -> str:
        k = self.dag.ids[node]
        return self.bleaf.get(k, f"v{k}")

    def _batch_node(self, k: int, node: ir.Node) -> None:
        w, v = self.w, f"v{k}"
        span = node.span
        match node:
            case ir.BoolConst(value=b):
                w.line(f"{v} = _np.full(shape, {b!r})", span)
            case ir.BoolSignal(name=n) | ir.NumSignal(name=n):
                self.bleaf[k] = self.blocal[n]
            case ir.Number(value=x):
                self.bleaf[k] = _float_literal(x)
            case ir.Pred(name=n, args=args):
                values = tuple(a.value for a in args)
                key = values[0] if len(values) == 1 else values
                w.line(f"{v} = _batch_pred(inputs, {n!r}, {key!r}, shape, zeros)", span)
            case ir.And(args=xs) | ir.Or(args=xs) if len(xs) > BATCH_GROUP:
                op = BATCH.and_ if isinstance(node, ir.And) else BATCH.or_
                w.line(f"{v} = {_balanced(op, [self._bv(x) for x in xs])}", span)
            case _ if isinstance(node, STATELESS):
                w.line(f"{v} = {stateless_expr(node, self._bv, BATCH)}", span)
            case ir.Previously(arg=a):
                w.line(f"{v} = _b_prev({self._bv(a)}, self._s{k})", span)
            case ir.Once(arg=a, interval=None):
                w.line(f"{v} = _b_once({self._bv(a)}, self._s{k})", span)
            case ir.Historically(arg=a, interval=None):
                w.line(f"{v} = _b_hist({self._bv(a)}, self._s{k})", span)
            case ir.Since(left=a, right=b, interval=None):
                w.line(f"{v} = _b_since({self._bv(a)}, {self._bv(b)}, self._s{k})", span)
            case ir.Once(arg=a, interval=i):
                w.line(f"{v} = _b_since_window(None, {self._bv(a)}, "
                       f"{self._bclock(i)}, {self._bounds(i)}, {self._candidates(k, i)}{self._steps_arg(i)})",
                       span)
            case ir.Historically(arg=a, interval=i):
                w.line(f"{v} = ~_b_since_window(None, ~{self._bv(a)}, "
                       f"{self._bclock(i)}, {self._bounds(i)}, {self._candidates(k, i)}{self._steps_arg(i)})",
                       span)
            case ir.Since(left=a, right=b, interval=i):
                w.line(f"{v} = _b_since_window({self._bv(a)}, {self._bv(b)}, "
                       f"{self._bclock(i)}, {self._bounds(i)}, {self._candidates(k, i)}{self._steps_arg(i)})",
                       span)
            case _:
                raise SpecError.at(span, f"cannot generate batch code for {type(node).__name__}",
                                   self.source_text)

    def _candidates(self, k: int, interval: ir.Interval) -> str:
        if interval.hi is None:
            return f"([] if self._s{k} is None else [self._s{k}])"
        if interval.lo == 0:
            return f"([] if self._s{k} == -_math.inf else [self._s{k}])"
        return f"self._s{k}.candidates()"

    def _steps_arg(self, interval: ir.Interval) -> str:
        return ", steps=self._n" if interval.unit == "steps" else ""

    def _bclock(self, interval: ir.Interval) -> str:
        return "c_time" if interval.unit == "seconds" else "c_steps"

    def _bounds(self, interval: ir.Interval) -> str:
        hi = "None" if interval.hi is None else _float_literal(interval.hi)
        return f"{_float_literal(interval.lo)}, {hi}"


    # ------------------------------------------------------------ columns

    def _columns_method(self) -> None:
        """``run_columns``: T steps of one trace as columns, evaluated with the
        batch code on one (1, T) row from the current state, then the state
        after the last step computed from the same arrays and stored. Every
        input check happens before the first store, so a bad chunk leaves the
        monitor as it was (the caller may then step the chunk instead)."""
        w = self.w
        w.line("def run_columns(self, columns, time=None, length=None, verdicts=None):")
        with w.indent():
            w.line('"""Advance over T steps of one trace given as columns: signals map to')
            w.line("arrays (T,), predicates to {value: bool array (T,)}, ``time`` is the clock")
            w.line("(T,) for specs that measure time; ``length`` is T when no column gives it.")
            w.line("Exactly T calls of ``step``: return {property: the first step (counted")
            w.line("from reset) at which it fails among these, or -1}. On bad input raises")
            w.line("MonitorInputError and leaves the state as it was. ``verdicts``, a dict,")
            w.line('receives {property: its verdict at each of the T steps, bool array (T,)}."""')
            w.line("inputs, time, shape = _columns_rows(columns, time, length)")
            w.line("n0 = self._n")
            first = ", ".join(f"{name!r}: -1" for name in self.roots)
            w.line("if shape[1] == 0:")
            with w.indent():
                w.line(f"return {{{first}}}")
            self._batch_inputs("n0", "run_columns")
            self.bleaf = {}
            last_line = None
            for k, node in enumerate(self.dag.nodes):
                last_line = self._spec_comment(node, last_line)
                i = getattr(node, "interval", None)
                if i is not None and i.hi is not None and i.lo != 0:
                    # the batch code's (N, T, T) window is quadratic in T
                    a, b = self._window_operands(node)
                    w.line(f"v{k} = {'~' if isinstance(node, ir.Historically) else ''}"
                           f"_c_since_window({a}, {b}, {self._bclock(i)}, {self._bounds(i)}, "
                           f"self._s{k}.candidates())", node.span)
                else:
                    self._batch_node(k, node)
            # the state after the last step, from the same arrays
            updates = []
            for k, node in enumerate(self.dag.nodes):
                i = getattr(node, "interval", None)
                start = "n0" if i is not None and i.unit == "steps" else "None"
                match node:
                    case ir.Previously(arg=a):
                        updates.append((k, f"_last_value({self._bv(a)})"))
                    case ir.Once(interval=None) | ir.Historically(interval=None) | ir.Since(
                            interval=None):
                        updates.append((k, f"_last_value(v{k})"))
                    case ir.Once() | ir.Historically() | ir.Since():
                        a, b = self._window_operands(node)
                        c = self._bclock(i)
                        if i.hi is None:
                            updates.append((k, f"_c_oldest_state({a}, {b}, {c}, self._s{k}, "
                                            f"{start})"))
                        elif i.lo == 0:
                            updates.append((k, f"_c_newest_state({a}, {b}, {c}, self._s{k}, "
                                            f"{start})"))
                        else:
                            updates.append((k, f"_c_window_state({a}, {b}, {c}, "
                                            f"self._s{k}, {start})"))
            for k, expr in updates:
                w.line(f"u{k} = {expr}")
            for k, _ in updates:
                if f"_s{k}" in self.windows:
                    w.line(f"self._s{k}.cands = u{k}")
                else:
                    w.line(f"self._s{k} = u{k}")
            if self.inputs.uses_time:
                w.line("self._t = float(time[0, -1])")
            w.line("self._n = n0 + shape[1]")
            if self.keeps_history:
                w.line("self._h.clear()")
            w.line("if verdicts is not None:")
            with w.indent():
                items = ", ".join(f"{name!r}: _verdict_row({self._bv(self.dag.nodes[k])}, shape)"
                                  for name, k in self.roots.items())
                w.line(f"verdicts.update({{{items}}})")
            items = ", ".join(f"{name!r}: _first_false_from(n0, {self._bv(self.dag.nodes[k])})"
                              for name, k in self.roots.items())
            w.line(f"return {{{items}}}")

    def _window_operands(self, node) -> tuple[str, str]:
        """(a, b) of ``a since[..] b`` for a bounded node, ``None`` for an
        ``a`` that is true throughout (once, historically)."""
        match node:
            case ir.Once(arg=x):
                return "None", self._bv(x)
            case ir.Historically(arg=x):
                return "None", f"~{self._bv(x)}"
            case ir.Since(left=a, right=b):
                return self._bv(a), self._bv(b)
        raise AssertionError(type(node).__name__)


def _balanced(op: str, terms: list[str]) -> str:
    """``terms`` joined by ``op`` in parenthesised groups of BATCH_GROUP, nested
    only logarithmically deep."""
    while len(terms) > BATCH_GROUP:
        terms = ["(" + op.join(terms[i:i + BATCH_GROUP]) + ")"
                 for i in range(0, len(terms), BATCH_GROUP)]
    return op.join(terms)


def _bound(interval: ir.Interval, value) -> str:
    """An interval bound as compared with clock differences: an int for steps
    (the step clock is an int, and int comparisons are the fast ones)."""
    return str(int(value)) if interval.unit == "steps" else _float_literal(value)


def _uses_seconds(node) -> bool:
    interval = getattr(node, "interval", None)
    if interval is not None and interval.unit == "seconds":
        return True
    return any(_uses_seconds(c) for c in ir.children(node))
