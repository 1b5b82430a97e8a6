"""Code generation for quantifiers over every value (``forall X.`` without a
domain): one body function per quantifier, evaluated per binding.

At run time each quantifier is a ``_Quant`` (see the runtime): the state of
every value seen so far, plus one shared state for all values not seen yet
(they have the same history). Each step re-evaluates only the values the step
touches (they occur in an event the body reads) and the values whose state
changed last step; every other value is at a fixed point of the step and
keeps its verdict. When an input the body shares with every binding changes,
all seen values are re-evaluated that step.

Scopes: a node of the body that does not mention the variable is computed
once, by the enclosing scope, and passed in (``C``); the nodes that do are
the scope's own, in dependency order. A nested quantifier is a node of its
parent's scope, with a state per binding of the parent.

A top-level scope in ``fast_ok``'s fragment (FILE's shape: flat nested
quantifiers whose atoms all mention the outer variable) gets instead its whole
step generated as one function on plain values (``_FastQuant``): the same
steps on the same states, without the generic layers in between. On top of
it, each binding's step is memoised whole (``_MemoQuant``: a binding is an
interned frozen state, its step a lookup keyed by that state and by the
step's events that mention its value, grouped by ``_qsig``); a miss runs the
generated binding step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rvspec.codegen.expressions import SCALAR, stateless_expr
from rvspec.codegen.writer import CodeWriter, comment_text
from rvspec.codegen.writer import float_literal as _float_literal
from rvspec.errors import SpecError
from rvspec.lang import ir


def free_vars(node: ir.Node) -> frozenset[str]:
    match node:
        case ir.Var(name=n):
            return frozenset({n})
        case ir.Pred(args=args):
            return frozenset(a.name for a in args if isinstance(a, ir.Var))
        case ir.TermCompare(left=a, right=b):
            return free_vars(a) | free_vars(b)
        case ir.Quantifier(var=v, body=b):
            return free_vars(b) - {v}
    out: frozenset[str] = frozenset()
    for c in ir.children(node):
        out |= free_vars(c)
    return out


@dataclass
class Scope:
    """The body of one quantifier over every value."""

    key: str  # names the generated functions: _qbody<key>, _qtouch<key>, _qinit<key>
    node: ir.Quantifier
    env: tuple[str, ...]  # the enclosing quantifiers' variables, outermost first
    hoisted: list[ir.Node] = field(default_factory=list)  # passed in as C[i]
    nodes: list[ir.Node] = field(default_factory=list)  # the scope's own, in order
    ids: dict[ir.Node, int] = field(default_factory=dict)
    nested: dict[ir.Node, Scope] = field(default_factory=dict)

    @property
    def var(self) -> str:
        return self.node.var

    @property
    def domain(self) -> tuple | None:
        """The values a quantifier over a finite domain ranges over (one too
        large to expand, see ``desugar.expand_domains``), None over every value."""
        d = self.node.domain
        return None if d is None else tuple(v.value for v in d)

    def all_nodes(self):
        """Every node this scope and its nested scopes evaluate."""
        yield from self.nodes
        for s in self.nested.values():
            yield from s.all_nodes()


class ScopePlanner:
    """Splits quantifier bodies into scopes; the DAG's ``on_quantifier``."""

    def __init__(self, source_text: str | None):
        self.source_text = source_text
        self.scopes: dict[ir.Node, Scope] = {}  # the closed, top-level ones
        self.count = 0

    def top_level(self, node: ir.Quantifier) -> list[ir.Node]:
        scope = self.scopes.get(node)
        if scope is None:
            scope = self.scopes[node] = self.build(node, ())
        return scope.hoisted

    def build(self, node: ir.Quantifier, env: tuple[str, ...]) -> Scope:
        scope = Scope(str(self.count), node, env)
        self.count += 1
        self._add(scope, node.body)
        return scope

    def _add(self, scope: Scope, node: ir.Node) -> None:
        if node in scope.ids:
            return
        if scope.var not in free_vars(node):
            if node not in scope.hoisted:
                scope.hoisted.append(node)
            return
        if isinstance(node, ir.Quantifier):
            inner = self.build(node, scope.env + (scope.var,))
            scope.nested[node] = inner
            for h in inner.hoisted:
                self._add(scope, h)
        else:
            for child in ir.children(node):
                self._add(scope, child)
        scope.ids[node] = len(scope.nodes)
        scope.nodes.append(node)


def layout(scope: Scope) -> list[int]:
    """The state of a binding: one entry per temporal node and nested
    quantifier of the scope (their indices in ``scope.nodes``)."""
    return [k for k, n in enumerate(scope.nodes)
            if is_temporal(n) or isinstance(n, ir.Quantifier)]


def slot_in_bits(scope: Scope, node: ir.Node) -> int:
    """Where ``node``'s state is in a binding's bits."""
    return layout(scope).index(scope.ids[node])


def is_temporal(node) -> bool:
    return isinstance(node, (ir.Previously, ir.Once, ir.Historically, ir.Since))


def _idle_lookup(k: int, bits: str, outer: str, ctx: str) -> str:
    """Generated expression: scope ``k``'s idle-table entry for ``bits`` under the
    context in variable ``ctx``, worked out and stored on a miss (``_idle_entry``)."""
    idle = f"_qidle{k}"
    return (f"{idle}.get(({bits}, {ctx})) or _idle_entry({idle}, _qbody{k}, _NOWHERE, "
            f"{bits}, ({outer},), I, {ctx})")


class ScopeWriter:
    """Writes the module-level functions of a scope (and of its nested ones)."""

    def __init__(self, w: CodeWriter, pred_index: dict[str, int], clock_index: dict[str, int],
                 snippet):
        self.w = w
        self.pred_index = pred_index  # predicate name -> index in I
        self.clock_index = clock_index  # "steps"/"seconds" -> index in I
        self.snippet = snippet
        # Names the generated statements use (``_names``): the scope's value,
        # the enclosing values (None: ``env[i]``), the context, the touched set
        # and the prefix of the nodes' values.
        self.var_name, self.env_names, self.ctx_name, self.out_name, self.prefix = (
            "x", None, "C", "out", "v")

    def _names(self, var="x", env=None, ctx="C", out="out", prefix="v"):
        """Statements written inside this ``with`` use these names (for code
        inlined into a generated loop)."""
        writer = self

        class Names:
            def __enter__(self):
                self.saved = (writer.var_name, writer.env_names, writer.ctx_name,
                              writer.out_name, writer.prefix)
                (writer.var_name, writer.env_names, writer.ctx_name, writer.out_name,
                 writer.prefix) = (var, env, ctx, out, prefix)

            def __exit__(self, *exc):
                (writer.var_name, writer.env_names, writer.ctx_name, writer.out_name,
                 writer.prefix) = self.saved

        return Names()

    def _env(self, i: int) -> str:
        return f"env[{i}]" if self.env_names is None else self.env_names[i]

    def write(self, scope: Scope) -> None:
        for inner in scope.nested.values():
            self.write(inner)
        w = self.w
        if idle_memo_ok(scope):
            w.line(f"# idle steps of {comment_text(scope.var)}: (bits, ctx) -> (bits, verdict)")
            w.line(f"_qidle{scope.key} = {{}}")
        else:
            w.line(f"_qidle{scope.key} = None  # no memo: see idle_memo_ok")
        w.line()
        self._init(scope)
        self._touch(scope)
        self._body(scope)
        if lazy_ok(scope):
            self._lazy(scope)
        if fast_ok(scope):
            self._fast(scope)

    def _fast(self, scope: Scope) -> None:
        """The code of a ``_FastQuant`` for ``scope`` (see ``fast_ok``): per
        nested scope its constants and step ``_qfin`` (on a list binding: the
        unseen values'); the binding step ``_qfbind`` (the same), the
        quantifier's step ``_qfstep`` with the binding step and the nested
        steps inlined (on tuple bindings), and the class ``_QF``."""
        w = self.w
        for j, inner in enumerate(scope.nested.values()):
            w.line(f"# (bits, verdict) of {comment_text(inner.var)}, one object each: a dict of "
                   "them is not tracked by the garbage collector")
            w.line(f"_qpair{inner.key} = {{}}")
            self._touched_table(inner)
            w.line(f"_qsc{inner.key} = ({inner.node.kind == 'forall'!r}, _qbody{inner.key}, "
                   f"_qtouch{inner.key}, _qidle{inner.key}, _qinit{inner.key}, "
                   f"_qpair{inner.key})")
            w.line()
            self._fast_inner(inner, fast_offset(j))
        self._body(scope, fast=True)
        self._fast_step(scope)
        w.line(f"class _QF{scope.key}(_FastQuant):")
        with w.indent():
            w.line(f'"""{scope.node.kind} {comment_text(scope.var)}, its step generated."""')
            w.line("__slots__ = ()")
            w.line(f"step = _qfstep{scope.key}")
        w.line()
        w.line()
        self._memo(scope)

    def _memo(self, scope: Scope) -> None:
        """``_qsig``: this step's events grouped by the value of the scope's
        variable, each cut to what the atoms read there (``_MemoQuant``'s key);
        and the class ``_QM``. An event tuple is kept for each atom shape
        (predicate and the places of the variable) it fits, as the shape's
        number, then the tuple's other places. In ``fast_ok``'s fragment every
        atom mentions the variable (the scope's own nodes are those that do;
        ``lazy_ok`` asks it of the nested ones), so these are all the events a
        binding reads."""
        w = self.w
        k = scope.key
        shapes = []
        for node in scope.all_nodes():
            if isinstance(node, ir.Pred):
                places = tuple(i for i, a in enumerate(node.args)
                               if isinstance(a, ir.Var) and a.name == scope.var)
                assert places, "fast_ok: every atom mentions the variable"
                shape = (node.name, len(node.args), places)
                if shape not in shapes:
                    shapes.append(shape)
        w.line(f"def _qsig{k}(I):")
        with w.indent():
            w.line(f'"""{scope.node.kind} {comment_text(scope.var)}: this step\'s events by '
                   'its value, cut to what the atoms read; {value: [kept, ...]}."""')
            w.line("g = {}")
            for j, (name, arity, places) in enumerate(shapes):
                src = f"I[{self.pred_index[name]}]"
                rest = [i for i in range(arity) if i not in places]
                item = str(j) if not rest else \
                    "(" + ", ".join([str(j)] + [f"t[{i}]" for i in rest]) + ")"
                if arity == 1:
                    w.line(f"for v in {src}:")
                else:
                    w.line(f"for t in {src}:")
                with w.indent():
                    if arity > 1:
                        if len(places) > 1:
                            same = " and ".join(f"t[{i}] == t[{places[0]}]" for i in places[1:])
                            w.line(f"if not ({same}):")
                            w.line("    continue")
                        w.line(f"v = t[{places[0]}]")
                    w.line("s = g.get(v)")
                    w.line("if s is None:")
                    w.line(f"    g[v] = [{item}]")
                    w.line("else:")
                    w.line(f"    s.append({item})")
            w.line("return g")
        w.line()
        w.line(f"class _QM{k}(_MemoQuant):")
        with w.indent():
            w.line(f'"""{scope.node.kind} {comment_text(scope.var)}, its bindings\' steps '
                   'memoised."""')
            w.line("__slots__ = ()")
            w.line(f"fast = _QF{k}")
            w.line(f"sig = staticmethod(_qsig{k})")
        w.line()
        w.line()

    @staticmethod
    def _fields(scope: Scope) -> str:
        """The local names of a nested quantifier's fields (``_FQ_FIELDS``)."""
        k = scope.key
        return ", ".join(f"{f}{k}" for f in ("at", "cx", "dd", "dv", "dl", "st", "nbad", "ac"))

    def _touched_table(self, scope: Scope) -> None:
        """``_qtm<key>``, the touched steps of a flat nested scope's binding:
        (bits, context, its atoms' values) -> (new bits, verdict, whether the
        idle step from there is itself, the interned (bits, verdict)), and
        ``_qtb<key>``, the body with the atoms' values given (``A``), which
        works an entry out. Sound for the reason the idle table is
        (``idle_memo_ok``): the body of a flat scope reads its bits, the
        context and its atoms, nothing else (its variable and the outer values
        only through the atoms); an idle step is the entry with every atom
        false."""
        w = self.w
        k = scope.key
        w.line(f"# touched steps of {comment_text(scope.var)}: "
               "(bits, ctx, atoms) -> (bits, verdict, fixed, pair)")
        w.line(f"_qtm{k} = {{}}")
        w.line()
        w.line(f"def _qtb{k}(bits, x, env, I, C, A):")
        with w.indent():
            w.line(f'"""{scope.node.kind} {comment_text(scope.var)}: one binding\'s step from '
                   'its atoms\' values A; (new bits, verdict, changed)."""')
            self._body_lines(scope, atoms=True)
        w.line()

    def _atoms(self, scope: Scope) -> list[ir.Node]:
        """The scope's atoms (predicate nodes), in order: ``A`` of ``_qtb``."""
        return [n for n in scope.nodes if isinstance(n, ir.Pred)]

    def _fast_inner(self, scope: Scope, o: int) -> None:
        """``_qfin``: a flat nested quantifier's step on its fields at offset
        ``o`` of a list binding ``b`` (the unseen values' binding)."""
        w = self.w
        k = scope.key
        w.line(f"def _qfin{k}(b, env, I, C, n):")
        with w.indent():
            w.line(f'"""{scope.node.kind} {comment_text(scope.var)} as plain values: one step; '
                   '(verdict, whether the next could differ)."""')
            w.line("x = env[0]")
            w.line(f"c{k} = C")
            w.line(f"{self._fields(scope)} = b[{o}:{o + 8}]")
            result = self._fast_inner_lines(scope, "x")
            w.line(f"b[{o}:{o + 8}] = [{self._fields(scope)}]")
            w.line(f"return {result}, ch{k}")
        w.line()

    def _fast_inner_lines(self, scope: Scope, outer: str, new: bool = False,
                          idle: bool = False) -> str:
        """A flat nested quantifier's step (``_Quant._step_memo`` and
        ``_advance``, ``_qtouch`` and ``_qbody`` inlined) on its fields in
        locals (``_fields``), its context in ``c<key>``, the outer value in
        ``outer``; sets ``ch<key>`` and returns the verdict's expression.

        Two variants fold in what is known of the fields (constant folding,
        the same steps). ``new``: a copy of the unseen values' binding in a
        step where that binding stays (``settled``: its last step changed
        nothing, so its nested quantifiers have no active binding, ``ac``
        None, and their unseen state is fixed, ``dl`` False) with no seen
        nested value (``st`` empty): no catch-up, every value to step is
        touched and new. ``idle``: an idle step of the outer binding (no
        event mentions the outer value, so none mentions it with a nested
        value either: every nested atom mentions the outer variable, see
        ``lazy_ok``): nothing is touched, every value to step is seen."""
        w = self.w
        k = scope.key
        forall = scope.node.kind == "forall"

        def lookup(bits):
            return _idle_lookup(k, bits, outer, f"c{k}")
        if not new:
            w.line(f"if (ac{k} or dl{k}) and n - at{k} > 1:  # the cheaper test first")
            with w.indent():
                self._fast_catch_up(scope, outer)
        w.line(f"at{k} = n")
        if not idle:
            with self._names(env=[outer], out=f"o{k}"):
                self._touch_lines(scope)
        w.line(f"if c{k} != cx{k}:")
        with w.indent():
            w.line(f"cx{k} = c{k}")
            if new:
                w.line(f"td{k} = o{k}")
            else:
                w.line(f"td{k} = list(st{k})")
                if not idle:
                    w.line(f"if o{k}:")
                    w.line(f"    td{k} += [y for y in o{k} if y not in st{k}]")
            w.line(f"fr{k} = True")
        w.line("else:")
        with w.indent():
            w.line(f"fr{k} = False")
            if new:
                w.line(f"td{k} = o{k} or None  # None: every binding at a fixed point")
            elif idle:
                w.line(f"td{k} = ac{k}")
                w.line(f"if not td{k}:")
                w.line(f"    td{k} = () if dl{k} else None  # None: every binding at a fixed point")
            else:
                w.line(f"td{k} = ac{k}")
                w.line(f"if td{k}:")
                w.line(f"    if o{k}:")
                w.line(f"        td{k} = set(td{k})")
                w.line(f"        td{k} |= o{k}")
                w.line(f"elif o{k}:")
                w.line(f"    td{k} = o{k}")
                w.line(f"elif dl{k}:")
                w.line(f"    td{k} = ()")
                w.line("else:")
                w.line(f"    td{k} = None  # every binding at a fixed point")
        w.line(f"if td{k} is None:")
        w.line(f"    ch{k} = False")
        w.line("else:")
        with w.indent():
            w.line(f"ddo{k}, dvo{k} = dd{k}, dv{k}  # the unseen values' state before the step")
            w.line(f"if fr{k}{'' if new else f' or dl{k}'}:")
            with w.indent():
                w.line(f"dd{k}, dv{k}, dl{k} = {lookup(f'dd{k}')}")
                w.line(f"dl{k} = not dl{k}  # the entry says whether it is a fixed point")
            w.line(f"na{k} = None")
            w.line(f"for y{k} in td{k}:")
            with w.indent():
                if new:
                    self._fast_touched_lines(scope, outer, "None")
                elif idle:  # the active values are seen
                    self._fast_untouched_lines(scope, outer, f"st{k}[y{k}]")
                else:
                    w.line(f"kn{k} = st{k}.get(y{k})")
                    w.line(f"if y{k} in o{k}:")
                    with w.indent():
                        self._fast_touched_lines(scope, outer, f"kn{k}")
                    w.line("else:")
                    with w.indent():
                        self._fast_untouched_lines(scope, outer, f"kn{k}", general=True)
                w.line(f"if verdict == dv{k} and nb == dd{k}:  # the unseen values' state")
                with w.indent():
                    if idle:
                        self._fast_keep_lines(scope)
                    elif not new:
                        w.line(f"if kn{k} is not None:")
                        with w.indent():
                            self._fast_keep_lines(scope)
                    w.line("continue")
                self._fast_keep_lines(scope, drop=False,
                                      pair="yes" if new else "no" if idle else "maybe")
            w.line(f"ac{k} = tuple(na{k}) if na{k} else None")
            w.line(f"ch{k} = bool({'' if idle else f'o{k} or '}ac{k}) or dl{k}")
        return f"(dv{k} and nbad{k} == 0)" if forall else f"(dv{k} or nbad{k} > 0)"

    def _fast_touched_lines(self, scope: Scope, outer: str, known: str) -> None:
        """A touched nested value's step from its state ``known`` (None: new,
        from the unseen values' state before the step): ``nb``, ``verdict``,
        ``fixed``."""
        w = self.w
        k = scope.key
        if known == "None":
            w.line(f"bits, wa{k} = ddo{k}, {scope.node.kind == 'forall'!r}  "
                   "# the new one counts from here")
        else:
            w.line(f"if {known} is None:")
            w.line(f"    bits, wa{k} = ddo{k}, {scope.node.kind == 'forall'!r}  "
                   "# the new one counts from here")
            w.line("else:")
            w.line(f"    bits, wa{k} = {known}")
        with self._names(var=f"y{k}", env=[outer]):
            tests = [self._atom_test(scope, a) for a in self._atoms(scope)]
        for i, t in enumerate(tests):
            w.line(f"a{k}_{i} = {t}")
        atoms = "".join(f"a{k}_{i}, " for i in range(len(tests)))
        w.line(f"nb, verdict, fixed, pair = _qtm{k}.get((bits, c{k}, {atoms})) or "
               f"_touched_entry(_qtm{k}, _qtb{k}, _qidle{k}, _qbody{k}, _qpair{k}, bits, "
               f"c{k}, ({atoms}), ({outer},), I)")

    def _fast_untouched_lines(self, scope: Scope, outer: str, known: str,
                              general: bool = False) -> None:
        """An untouched seen nested value's step from its state ``known``:
        forgotten if that is the unseen values' state before the step (its
        steps are theirs), else its idle step, ``nb``, ``verdict``, ``fixed``."""
        w = self.w
        k = scope.key
        w.line(f"bits, wa{k} = {known}")
        w.line(f"if wa{k} == dvo{k} and bits == ddo{k}:")
        w.line(f"    del st{k}[y{k}]  # its steps are the unseen values' from here")
        w.line(f"    if {'not ' if scope.node.kind == 'forall' else ''}wa{k}:")
        w.line(f"        nbad{k} -= 1")
        w.line("    continue")
        w.line(f"nb, verdict, fixed = {_idle_lookup(k, 'bits', outer, f'c{k}')}")
        if general:
            w.line("pair = None  # interned when kept")

    def _fast_keep_lines(self, scope: Scope, drop: bool = True, pair: str = "no") -> None:
        """After a nested binding ``y<key>``'s step to (``nb``, ``verdict``)
        from verdict ``wa<key>``: ``drop``, forget it (it is in the unseen
        values' new state); else keep its new state, interned, and note it
        active unless its idle step is ``fixed``. ``pair``: whether the
        interned state is in ``pair`` already ("yes", "no" or "maybe": when
        not None)."""
        w = self.w
        k = scope.key
        bad = not scope.node.kind == "forall"
        if drop:
            w.line(f"del st{k}[y{k}]")
            w.line(f"if {'' if bad else 'not '}wa{k}:")
            w.line(f"    nbad{k} -= 1")
            return
        w.line(f"if verdict != wa{k}:")
        w.line(f"    nbad{k} += 1 if {'' if bad else 'not '}verdict else -1")
        if pair == "maybe":
            w.line("if pair is None:")
            w.level += 1
        if pair != "yes":
            w.line("pair = (nb, verdict)")
            w.line(f"pair = _qpair{k}.setdefault(pair, pair)")
        if pair == "maybe":
            w.level -= 1
        w.line(f"st{k}[y{k}] = pair")
        w.line("if not fixed:")
        w.line(f"    if na{k} is None:")
        w.line(f"        na{k} = [y{k}]")
        w.line("    else:")
        w.line(f"        na{k}.append(y{k})")

    def _fast_catch_up(self, scope: Scope, outer: str) -> None:
        """The idle steps a nested quantifier missed, under the context it had
        (``_Quant._catch_up``): its parent left the binding alone (``lazy``)
        because no event mentioned the parent's value and this context was
        handed on unchanged. Idle-table lookups only: no event is read."""
        w = self.w
        k = scope.key
        bad = not scope.node.kind == "forall"

        def lookup(bits):
            return _idle_lookup(k, bits, outer, f"cx{k}")
        w.line(f"for _ in range(n - at{k} - 1):  # the idle steps missed while left alone")
        with w.indent():
            w.line(f"if dl{k}:")
            with w.indent():
                w.line(f"ndd{k}, ndv{k}, dl{k} = {lookup(f'dd{k}')}")
                w.line(f"dl{k} = not dl{k}")
            w.line("else:")
            w.line(f"    ndd{k}, ndv{k} = dd{k}, dv{k}")
            w.line(f"na{k} = None")
            w.line(f"for y{k} in ac{k} or ():")
            with w.indent():
                w.line(f"bits, wa{k} = st{k}[y{k}]")
                w.line(f"if wa{k} == dv{k} and bits == dd{k}:")
                w.line(f"    del st{k}[y{k}]  # its steps are the unseen values' from here")
                w.line(f"    if {'' if bad else 'not '}wa{k}:")
                w.line(f"        nbad{k} -= 1")
                w.line("    continue")
                w.line(f"nb, verdict, fixed = {lookup('bits')}")
                w.line(f"if verdict == ndv{k} and nb == ndd{k}:")
                with w.indent():
                    self._fast_keep_lines(scope)
                    w.line("continue")
                self._fast_keep_lines(scope, drop=False)
            w.line(f"dd{k}, dv{k} = ndd{k}, ndv{k}")
            w.line(f"ac{k} = tuple(na{k}) if na{k} else None")
            w.line(f"if not (ac{k} or dl{k}):")
            w.line("    break")

    def _fast_step(self, scope: Scope) -> None:
        """``_qfstep``: ``_FastQuant``'s step for ``scope`` (the rule of
        ``_Quant.step`` with its ``lazy`` shortcut), the binding step, the
        nested steps and the lazy test inlined. A binding is a tuple, built
        again when stepped: made of atoms and one dict of atoms per nested
        quantifier, the garbage collector stops tracking it."""
        w = self.w
        k = scope.key
        forall = scope.node.kind == "forall"
        inners = list(scope.nested.values())
        w.line(f"def _qfstep{k}(q, env, I, C):")
        with w.indent():
            w.line(f'"""{scope.node.kind} {comment_text(scope.var)}: one step of every binding '
                   'that needs it; (verdict, changed)."""')
            w.line(f"n = I[{self.clock_index['steps']}]")
            self._touch_lines(scope)
            w.line("states = q.states")
            zctx = ", ".join(f"zcx{s.key}" for s in inners) + ("," if len(inners) == 1 else "")
            w.line("if C != q.ctx:")
            with w.indent():
                w.line("q.ctx = C")
                w.comment("what an idle step hands the nested quantifiers (see lazy_ok): "
                          "a function of C")
                lazy_test = self._lazy_lines(scope, fast=True)
                w.line(f"q.zctx = {zctx}")
                w.line("todo = list(states)")
                w.line("if out:")
                w.line("    todo += [v for v in out if v not in states]")
                w.line("settled = False  # the unseen values' binding is stepped too")
            w.line("else:")
            with w.indent():
                w.line("settled = not q.dlive  # whether the unseen values' binding stays")
                w.line("todo = q.active")
                w.line("if todo:")
                w.line("    if out:")
                w.line("        todo = todo | out")
                w.line("elif out:")
                w.line("    todo = out")
                w.line("elif not q.dlive:")
                w.line("    return q.result, False  # every binding is at a fixed point")
                w.line(f"{zctx} = q.zctx")
            w.line("default = q.default")
            w.line("dverdict = q.dverdict")
            w.line("nbad = q.nbad")
            w.line("active = set()")
            w.line("changed = False")
            nests = ", ".join(f"nest{s.key}" for s in inners) + ("," if len(inners) == 1 else "")
            w.line(f"{nests} = q.nests")
            # a seen value's binding holds None where its nested dicts are (_FQ_FIELDS)
            fields = ", ".join(self._fields(s) for s in inners)
            def unpack(rec):  # the binding's fields in locals, its nested dicts
                if rec == "default":  # a copy of the unseen values' binding (_FastQuant)
                    w.line(f"_, {fields} = default")
                else:
                    w.line(f"was, {fields} = rec")
                for s in inners:
                    w.line(f"st{s.key} = " + ("{}" if rec == "default" else f"nest{s.key}[x]"))
            w.line("for x in todo:")
            with w.indent():
                w.line("rec = states.get(x)")
                for test, rec, variant in (
                        ("rec is None and settled", "default", "new"),
                        ("rec is not None and x not in out", "rec", "idle")):
                    w.line(f"if {test}:  # {variant}: what is known of it folded in")
                    with w.indent():
                        unpack(rec)
                        self._fast_bind_lines(scope, **{variant: True})
                        self._fast_binding_kept(scope, variant, lazy_test)
                        w.line("continue")
                w.line("if rec is None:")
                with w.indent():
                    w.line("was = None")
                    unpack("default")
                w.line("else:")
                with w.indent():
                    unpack("rec")
                self._fast_bind_lines(scope)
                self._fast_binding_kept(scope, "general", lazy_test)
            w.line("q.nbad = nbad")
            w.line("if not settled:")
            with w.indent():
                w.line(f"verdict, ch = _qfbind{k}(default, q.unseen, I, C, n)")
                w.line("default[0] = verdict")
                w.line("q.dlive = ch or verdict != dverdict")
                w.line("q.dverdict = dverdict = verdict")
                w.line("changed = changed or q.dlive")
            w.line("q.active = active")
            w.line("result = " + ("dverdict and nbad == 0" if forall else "dverdict or nbad > 0"))
            w.line("changed = changed or result != q.result")
            w.line("q.result = result")
            w.line("return result, changed")
        w.line()

    def _fast_binding_kept(self, scope: Scope, variant: str, lazy_test: str) -> None:
        """After a binding's step in ``_qfstep`` (``verdict``, ``ch``; ``was``
        its verdict before, None for a new one): the count of deciding
        bindings, then forgotten (in the unseen values' state, which stays,
        and not touched) or stored, and noted active unless it may be left
        alone (``lazy_test``). ``variant``: "new" (a new binding in a settled
        step: never forgotten, it is touched), "idle" (a seen value no event
        mentions) or "general"."""
        w = self.w
        inners = list(scope.nested.values())
        decides = "" if scope.node.kind == "exists" else "not "  # a deciding verdict
        kept = ", ".join(self._fields(s).replace(f"st{s.key}", "None") for s in inners)
        # the unseen values' state: no nested value of its own, the same unseen
        # nested values' bits and verdict
        same = " and ".join(f"not st{s.key} and dd{s.key} == default[{o + 2}] "
                            f"and dv{s.key} == default[{o + 3}]"
                            for j, s in enumerate(inners) for o in [fast_offset(j)])
        if variant == "new":
            w.line(f"if {decides}verdict:")
            w.line("    nbad += 1")
        else:
            if variant == "general":
                w.line("if was is None:")
                with w.indent():
                    w.line("ch = True")
                    w.line(f"if {decides}verdict:")
                    w.line("    nbad += 1")
                w.line("else:")
                w.level += 1
            w.line("if verdict != was:")
            w.line(f"    nbad += 1 if {decides}verdict else -1")
            w.line("    ch = True")
            untouched = " and x not in out" if variant == "general" else ""
            w.line(f"if settled and verdict == dverdict{untouched} and {same}:")
            with w.indent():
                w.line("del states[x]  # in the unseen values' state, which stays")
                for s in inners:
                    w.line(f"del nest{s.key}[x]")
                w.line(f"if {decides}verdict:")
                w.line("    nbad -= 1")
                w.line("changed = True")
                w.line("continue")
            if variant == "general":
                w.level -= 1
        w.line(f"states[x] = (verdict, {kept})")
        if variant != "idle":
            if variant == "general":
                w.line("if was is None:")
                w.level += 1
            for s in inners:
                w.line(f"nest{s.key}[x] = st{s.key}")
            if variant == "general":
                w.level -= 1
        cond = {"new": None, "idle": "ch", "general": "ch or x in out"}[variant]
        if cond is not None:
            w.line(f"if {cond}:")
            w.level += 1
        w.line("changed = True")
        w.line(f"if {decides}verdict or not ({lazy_test}):")
        w.line("    active.add(x)")
        if cond is not None:
            w.level -= 1

    def _fast_bind_lines(self, scope: Scope, new: bool = False, idle: bool = False) -> None:
        """The binding step of a ``fast_ok`` scope inlined: its nodes, each
        nested quantifier's step on its local fields; sets ``verdict`` and
        ``ch``. ``new``: of a new binding in a settled step; ``idle``: in an
        idle step, its atoms false and its nested quantifiers handed the idle
        contexts (``zcx``, what ``_lazy_lines`` works out for this C; see
        ``_fast_inner_lines``)."""
        w = self.w
        ref = {h: f"C[{j}]" for j, h in enumerate(scope.hoisted)}
        changed = []
        for k, node in enumerate(scope.nodes):
            v = f"v{k}"
            match node:
                case ir.Pred() if idle:
                    w.line(f"{v} = False  # no event mentions x")
                case ir.Pred():
                    w.line(f"{v} = {self._atom_test(scope, node)}")
                case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff():
                    w.line(f"{v} = {stateless_expr(node, ref.__getitem__, SCALAR)}")
                case ir.Quantifier():
                    inner = scope.nested[node]
                    w.comment(f"{node.span} {self.snippet(node)}")
                    if idle:  # the same expression with the atoms false
                        w.line(f"c{inner.key} = zcx{inner.key}")
                    else:
                        w.line(f"c{inner.key} = "
                               f"{context_text(inner, ref.__getitem__, self.pred_index)}")
                    w.line(f"{v} = {self._fast_inner_lines(inner, 'x', new, idle)}")
                    changed.append(f"ch{inner.key}")
                case _:  # pragma: no cover - refused by fast_ok
                    raise SpecError.at(node.span, "cannot generate first-order code for "
                                       f"{type(node).__name__}")
            ref[node] = v
        w.line(f"verdict = {ref[scope.node.body]}")
        w.line(f"ch = {' or '.join(changed)}")

    def _lazy(self, scope: Scope) -> None:
        """``_qlazy``: whether the nested quantifiers of a binding just stepped
        were handed the context an idle step would hand them (see ``lazy_ok``)."""
        w = self.w
        w.line(f"def _qlazy{scope.key}(bits, C):")
        with w.indent():
            w.line('"""Whether idle steps would hand the nested quantifiers the contexts they '
                   'have now."""')
            w.line(f"return {self._lazy_lines(scope)}")
        w.line()

    def _lazy_lines(self, scope: Scope, fast: bool = False) -> str:
        """The statements of ``_lazy`` (values ``v<index>`` read from ``C``);
        returns the test, an expression of ``bits``. ``fast``: for
        ``_qfstep`` (values ``z<index>``, the idle contexts ``zcx<key>``),
        a test of the nested quantifiers' local fields ``cx<key>``."""
        w = self.w
        prefix = "z" if fast else "v"
        slot_of = {k: j for j, k in enumerate(self.layout(scope))}
        ref = {h: f"C[{j}]" for j, h in enumerate(scope.hoisted)}
        tests = []
        for k, node in enumerate(scope.nodes):
            v = f"{prefix}{k}"
            match node:
                case ir.Pred():
                    w.line(f"{v} = False")
                case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff():
                    if any(c in scope.ids and c not in ref for c in ir.children(node)):
                        continue  # reads a nested quantifier: no context needs it
                    w.line(f"{v} = {stateless_expr(node, ref.__getitem__, SCALAR)}")
                case _:
                    continue
            ref[node] = v
        for k, node in enumerate(scope.nodes):
            if isinstance(node, ir.Quantifier):
                ctx = context_text(scope.nested[node], ref.__getitem__, self.pred_index)
                if fast:  # computed once per step
                    key = scope.nested[node].key
                    w.line(f"zcx{key} = {ctx}")
                    tests.append(f"cx{key} == zcx{key}")
                else:
                    tests.append(f"bits[{slot_of[k]}].ctx == {ctx}")
        return " and ".join(tests)

    # -- state layout: one entry per temporal node and nested quantifier

    def layout(self, scope: Scope) -> list[int]:
        return layout(scope)

    def _init(self, scope: Scope) -> None:
        w = self.w
        items = []
        for k in self.layout(scope):
            n = scope.nodes[k]
            if isinstance(n, ir.Quantifier):
                items.append(quant_constructor(scope.nested[n], self.clock_index["steps"]))
            elif getattr(n, "interval", None) is not None:
                items.append("None")
            else:
                items.append("True" if isinstance(n, ir.Historically) else "False")
        w.line(f"def _qinit{scope.key}():")
        with w.indent():
            w.line(f"return ({''.join(i + ', ' for i in items)})")
        w.line()

    def _term(self, scope: Scope, t) -> str:
        if isinstance(t, ir.Value):
            return repr(t.value)
        if t.name == scope.var:
            return self.var_name
        return self._env(scope.env.index(t.name))

    def _touch(self, scope: Scope) -> None:
        """The values of the variable that this step's events single out: those
        at its places in the events the body reads, and the constants and outer
        values it is compared with. A variable bound inside that is compared
        with it (``X != Y``) makes the values at its places count too, so the
        set may be larger than needed, never smaller."""
        w = self.w
        if scope.domain is not None:
            # A quantifier over a finite domain binds only its values: the unseen
            # values' state stands for the domain's values not seen yet.
            w.line(f"_qdom{scope.key} = frozenset({scope.domain!r})")
            w.line()
        w.line(f"def _qtouch{scope.key}(env, I):")
        with w.indent():
            self._touch_lines(scope)
            if scope.domain is not None:
                w.line(f"{self.out_name} &= _qdom{scope.key}")
            w.line("return out")
        w.line()

    def _touch_lines(self, scope: Scope) -> None:
        """The statements of ``_touch``: the set ``out`` from ``env`` and ``I``."""
        w = self.w
        linked = _linked_vars(scope)
        w.line(f"# values of {comment_text(scope.var)} that occur in this step's events")
        out = self.out_name
        w.line(f"{out} = set()")
        start = len(w.lines)
        emitted = set()
        for node in scope.all_nodes():
            if isinstance(node, ir.Pred):
                for i, a in enumerate(node.args):
                    if not (isinstance(a, ir.Var) and a.name in linked):
                        continue
                    checks = tuple(
                        (j, ("env", scope.env.index(b.name)) if isinstance(b, ir.Var)
                         else ("c", b.value))
                        for j, b in enumerate(node.args)
                        if j != i and (isinstance(b, ir.Value) or b.name in scope.env))
                    key = (node.name, len(node.args), i, checks)
                    if key not in emitted:
                        emitted.add(key)
                        self._touch_pred(node.name, len(node.args), i, checks)
            elif isinstance(node, ir.TermCompare):
                for a, b in ((node.left, node.right), (node.right, node.left)):
                    if isinstance(a, ir.Var) and a.name in linked:
                        if isinstance(b, ir.Value):
                            line = f"{out}.add({b.value!r})"
                        elif b.name in scope.env:
                            line = f"{out}.add({self._env(scope.env.index(b.name))})"
                        else:
                            continue
                        if line not in emitted:
                            emitted.add(line)
                            w.line(line)
        for inner in descendants(scope):
            if inner.domain is not None and inner.var in linked:
                # compared with the variable, directly or not: the domain's values
                # single out values of it, as constants do
                w.line(f"{out}.update(_qdom{inner.key})")
        first = f"{' ' * 4 * w.level}{out}.update("
        if len(w.lines) > start and w.lines[start].startswith(first):
            # ``set()`` then ``update(s)``: one ``set(s)``
            w.lines[start - 1] = w.lines[start - 1][:-1] + w.lines[start][len(first):]
            del w.lines[start]

    def _touch_pred(self, name: str, arity: int, i: int, checks) -> None:
        w = self.w
        src = f"I[{self.pred_index[name]}]"
        out = self.out_name
        if arity == 1:
            w.line(f"{out}.update({src})")
            return
        tests = [f"t[{j}] == {self._env(c[1])}" if c[0] == "env" else f"t[{j}] == {c[1]!r}"
                 for j, c in checks]
        w.line(f"for t in {src}:")
        with w.indent():
            if tests:
                w.line(f"if {' and '.join(tests)}:")
                with w.indent():
                    w.line(f"{out}.add(t[{i}])")
            else:
                w.line(f"{out}.add(t[{i}])")

    def _body(self, scope: Scope, fast: bool = False) -> None:
        """``_qbody``: one binding's step; ``fast``: ``_qfbind``, the same on
        a ``_FastQuant`` binding (a list [verdict, nested quantifier, ...]
        updated in place; the scope has no temporal node: see ``fast_ok``)."""
        w = self.w
        if fast:
            w.line(f"def _qfbind{scope.key}(bits, x, I, C, n):")
        else:
            w.line(f"def _qbody{scope.key}(bits, x, env, I, C):")
        with w.indent():
            if fast:
                w.line(f'"""{scope.node.kind} {comment_text(scope.var)}: one binding\'s step in '
                       'place; (verdict, changed)."""')
            else:
                w.line(f'"""{scope.node.kind} {comment_text(scope.var)}: one binding\'s step; '
                       '(new bits, verdict, changed)."""')
            self._body_lines(scope, fast)
        w.line()

    def _body_lines(self, scope: Scope, fast: bool = False, inline: bool = False,
                    atoms: bool = False) -> None:
        """The statements of ``_body``, reading ``bits``, ``x``, ``env``, ``I``,
        ``C`` (and ``n`` when ``fast``). ``inline``: for pasting into a
        generated loop, ending in assignments instead of a return: ``nb`` and
        ``verdict`` (a flat scope), or ``verdict`` and ``ch`` (``fast``).
        ``atoms``: the atoms' values read from ``A`` (``_qtb``)."""
        w = self.w
        atom_index = {n: i for i, n in enumerate(self._atoms(scope))}
        layout = self.layout(scope)
        slot_of = {k: j for j, k in enumerate(layout)}
        ref = {}
        for j, h in enumerate(scope.hoisted):
            ref[h] = f"{self.ctx_name}[{j}]"
        news = {}
        changed = []
        last_line = None
        for k, node in enumerate(scope.nodes):
            if node.span is not None and node.span.line != last_line:
                w.comment(f"{node.span} {self.snippet(node)}")
                last_line = node.span.line
            v = f"{self.prefix}{k}"
            ref[node] = v

            def r(n):
                return ref[n]
            match node:
                case ir.Pred() if atoms:
                    w.line(f"{v} = A[{atom_index[node]}]")
                case ir.Pred():
                    w.line(f"{v} = {self._atom_test(scope, node)}")
                case ir.TermCompare(op=op, left=a, right=b):
                    w.line(f"{v} = {self._term(scope, a)} {op} {self._term(scope, b)}")
                case ir.Not() | ir.And() | ir.Or() | ir.Implies() | ir.Iff():
                    w.line(f"{v} = {stateless_expr(node, r, SCALAR)}")
                case ir.Previously(arg=a):
                    w.line(f"{v} = bits[{slot_of[k]}]")
                    news[k] = r(a)
                case ir.Once(arg=a, interval=None):
                    w.line(f"{v} = bits[{slot_of[k]}] or {r(a)}")
                    news[k] = v
                case ir.Historically(arg=a, interval=None):
                    w.line(f"{v} = bits[{slot_of[k]}] and {r(a)}")
                    news[k] = v
                case ir.Since(left=a, right=b, interval=None):
                    w.line(f"{v} = {r(b)} or ({r(a)} and bits[{slot_of[k]}])")
                    news[k] = v
                case ir.Once(arg=a, interval=i):
                    w.line(f"s{k}, {v} = _w_since(bits[{slot_of[k]}], {self._clock(i)}, "
                           f"True, {r(a)}, {self._bounds(i)})")
                    news[k] = f"s{k}"
                case ir.Historically(arg=a, interval=i):
                    w.line(f"s{k}, {v} = _w_since(bits[{slot_of[k]}], {self._clock(i)}, "
                           f"True, not {r(a)}, {self._bounds(i)})")
                    w.line(f"{v} = not {v}")
                    news[k] = f"s{k}"
                case ir.Since(left=a, right=b, interval=i):
                    w.line(f"s{k}, {v} = _w_since(bits[{slot_of[k]}], {self._clock(i)}, "
                           f"{r(a)}, {r(b)}, {self._bounds(i)})")
                    news[k] = f"s{k}"
                case ir.Quantifier() if fast:
                    inner = scope.nested[node]
                    ctx = context_text(inner, ref.__getitem__, self.pred_index)
                    w.line(f"{v}, ch{k} = _qfin{inner.key}(bits, (x,), I, {ctx}, n)")
                    changed.append(f"ch{k}")
                case ir.Quantifier():
                    inner = scope.nested[node]
                    ctx = context_text(inner, ref.__getitem__, self.pred_index)
                    # a flat inner scope's memo step directly (it checks exhaustive)
                    step = "_step_memo" if idle_memo_ok(inner) else "step"
                    w.line(f"{v}, ch{k} = bits[{slot_of[k]}].{step}(env + (x,), I, {ctx})")
                    news[k] = f"bits[{slot_of[k]}]"
                    changed.append(f"ch{k}")
                case _:
                    raise SpecError.at(node.span, "cannot generate first-order code for "
                                       f"{type(node).__name__}")
        root = ref[scope.node.body]
        if fast:
            if inline:
                w.line(f"verdict = {root}")
                w.line(f"ch = {' or '.join(changed)}")
            else:
                w.line(f"return {root}, {' or '.join(changed)}")
            return
        new_bits = "".join(news[k] + ", " for k in layout)
        w.line(f"nb = ({new_bits})")
        if inline:
            w.line(f"verdict = {root}")
            return
        # A binding with a live window reads the clock: it is never at a fixed point.
        changed += [f"_w_live({news[k]})" for k in layout
                    if getattr(scope.nodes[k], "interval", None) is not None]
        w.line(f"return nb, {root}, {' or '.join(['nb != bits'] + changed)}")

    def _atom_test(self, scope: Scope, node: ir.Pred) -> str:
        """The expression of a predicate atom: its tuple in the step's events."""
        terms = [self._term(scope, a) for a in node.args]
        key = terms[0] if len(terms) == 1 else "(" + ", ".join(terms) + ",)"
        return f"{key} in I[{self.pred_index[node.name]}]"

    def _clock(self, interval: ir.Interval) -> str:
        return f"I[{self.clock_index[interval.unit]}]"

    def _bounds(self, interval: ir.Interval) -> str:
        hi = "None" if interval.hi is None else _float_literal(interval.hi)
        return f"{_float_literal(interval.lo)}, {hi}"


def quant_constructor(scope: Scope, steps_index: int) -> str:
    """The expression that makes a fresh ``_Quant`` for ``scope``
    (``steps_index``: where the step count is in ``I``), or where ``fast_ok``
    a ``_MemoQuant`` (a ``_FastQuant`` with ``_MemoQuant.enabled`` off; the
    generic path with ``_Quant.exhaustive`` on or ``_FastQuant.enabled`` off:
    switches for tests)."""
    lazy = f"_qlazy{scope.key}" if lazy_ok(scope) else "None"
    size = "" if scope.domain is None else f", {len(scope.domain)}"
    generic = (f"_Quant({scope.node.kind == 'forall'!r}, _qbody{scope.key}, "
               f"_qtouch{scope.key}, _qinit{scope.key}, _qidle{scope.key}, {lazy}, "
               f"{steps_index}{size})")
    if not fast_ok(scope):
        return generic
    scopes = "".join(f"_qsc{s.key}, " for s in scope.nested.values())
    args = f"({scope.node.kind == 'forall'!r}, _qfbind{scope.key}, ({scopes}), {steps_index})"
    return (f"((_QM{scope.key}{args} if _MemoQuant.enabled else _QF{scope.key}{args}) "
            f"if _FastQuant.enabled and not _Quant.exhaustive else {generic})")


def fast_offset(j: int) -> int:
    """Where the fields of the ``j``-th nested quantifier start in a
    ``_FastQuant`` binding (after its verdict; ``_FQ_FIELDS`` each)."""
    return 1 + 8 * j


def fast_ok(scope: Scope) -> bool:
    """Whether a top-level scope gets a ``_FastQuant``: its step generated
    as one function (``_qfstep``), the binding step and its nested
    quantifiers' steps inlined on plain values (a binding is one tuple, each
    nested quantifier eight of its fields), instead of the generic
    ``_Quant.step`` -> body -> ``_step_memo`` -> touch -> ``_advance`` ->
    body calls on one ``_Quant`` object per nested quantifier and binding.

    The fragment is ``lazy_ok``'s: no temporal node in the scope itself (a
    binding's state is its nested quantifiers' states), no comparison, nested
    quantifiers flat (``idle_memo_ok``) with every atom mentioning the
    scope's variable and a context of atoms and enclosing values, and an idle
    verdict that does not decide the quantifier. The generated code takes
    the same steps on the same states as ``_Quant`` with its skipping rule,
    idle tables and lazy bindings (statement for statement: ``step``,
    ``_step_memo``, ``_advance``, ``_catch_up``); ``_rebind`` and
    ``_mentions`` are no-ops in the fragment, since the unseen values'
    binding never has a nested value of its own (no event holds its value,
    and every nested atom mentions it), so a new binding is a copy of it with
    empty dicts. The tests check it against the generic path, the exhaustive
    one and the reference. Everything else keeps the generic ``_Quant``."""
    return lazy_ok(scope)


def _idle_value(scope: Scope, node: ir.Node):
    """``node``'s value in an idle step of a binding (no event mentions its
    value: every atom of the scope is false), True or False, or None when it
    depends on more than that (the context, a nested quantifier)."""
    if node not in scope.ids:
        return None  # hoisted: the enclosing scope's
    match node:
        case ir.Pred():
            return False
        case ir.Not(arg=a):
            v = _idle_value(scope, a)
            return None if v is None else not v
        case ir.And(args=xs) | ir.Or(args=xs):
            vals = [_idle_value(scope, x) for x in xs]
            short = isinstance(node, ir.Or)
            if short in vals:
                return short
            return (not short) if None not in vals else None
        case ir.Implies(left=a, right=b):
            va, vb = _idle_value(scope, a), _idle_value(scope, b)
            if va is False or vb is True:
                return True
            return False if (va is True and vb is False) else None
        case ir.Iff(left=a, right=b):
            va, vb = _idle_value(scope, a), _idle_value(scope, b)
            return None if va is None or vb is None else va == vb
    return None


def _reads_quantifier(scope: Scope, node: ir.Node) -> bool:
    if node not in scope.ids:
        return False
    if isinstance(node, ir.Quantifier):
        return True
    return any(_reads_quantifier(scope, c) for c in ir.children(node))


def lazy_ok(scope: Scope) -> bool:
    """Whether a binding of this top-level scope that was touched may be left
    alone in the steps after, while no event mentions its value and the
    context stays, instead of being evaluated once more (``_Quant.lazy``).

    It may when an idle step (no event for the value) can change nothing the
    scope itself keeps: the scope has no temporal node of its own and no
    comparison of its variable; its verdict in an idle step is the one that
    does not decide the quantifier (True under forall, False under exists)
    whatever the nested quantifiers say; and each nested quantifier is flat
    (``idle_memo_ok``), its atoms all mention the outer variable (so that no
    event singles out an inner value while none mentions the outer one), and
    it is handed a context made of atoms and the enclosing values only, so
    that in an idle step it gets a context known in advance (``_qlazy``). Such a nested quantifier catches up with the idle steps it
    missed the next time it is stepped (``_Quant._catch_up``): they are
    lookups in its idle table, under the context it had."""
    if scope.env or not scope.nested:
        return False
    if any(s.domain is not None for s in (scope, *descendants(scope))):
        return False  # the generic path alone counts a domain's unseen values
    for n in scope.nodes:
        if is_temporal(n) or isinstance(n, ir.TermCompare):
            return False
    for inner in scope.nested.values():
        if not idle_memo_ok(inner) or any(_reads_quantifier(scope, h) for h in inner.hoisted):
            return False
        # An atom without the outer variable (p(Y)) would single out inner values in
        # steps where no event mentions the outer one: those steps would not be idle.
        if any(isinstance(n, ir.Pred) and scope.var not in free_vars(n) for n in inner.nodes):
            return False
    return _idle_value(scope, scope.node.body) is (scope.node.kind == "forall")


def idle_memo_ok(scope: Scope) -> bool:
    """Whether the step of a binding that no event mentions (an *idle* step)
    is a function of its bits and the context alone, so that it can be
    memoised per scope (``_Quant.idle``).

    It is when the scope is flat (no nested quantifier: its state is a tuple
    of Booleans and its context the enclosing scope's Boolean values, no
    event sets), has no bounded operator (whose step reads the clock) and
    compares its variable with nothing (``x == c`` singles out ``c`` at every
    step). Then every atom of the body that mentions the variable is an event
    test ``(.., x, ..) in I[p]`` whose other places are constants or outer
    values, and ``_qtouch`` names every value for which such a test holds: for
    a value it does not name, all of them are false, exactly as for a value
    that occurs nowhere (``_Quant.unseen``). The body's other inputs come in
    the context."""
    if scope.nested:
        return False
    for n in scope.nodes:
        if isinstance(n, ir.TermCompare) or getattr(n, "interval", None) is not None:
            return False
    return True


def _linked_vars(scope: Scope) -> set[str]:
    """The scope's variable and the variables bound inside it that are
    compared with it, directly or through one another."""
    inner = {s.var for s in descendants(scope)}
    linked = {scope.var}
    compares = [n for n in scope.all_nodes() if isinstance(n, ir.TermCompare)
                and isinstance(n.left, ir.Var) and isinstance(n.right, ir.Var)]
    grown = True
    while grown:
        grown = False
        for n in compares:
            for a, b in ((n.left.name, n.right.name), (n.right.name, n.left.name)):
                if a in linked and b in inner and b not in linked:
                    linked.add(b)
                    grown = True
    return linked


def descendants(scope: Scope):
    """The scopes nested in ``scope``, at any depth."""
    for s in scope.nested.values():
        yield s
        yield from descendants(s)


def context_preds(scope: Scope) -> list[str]:
    """The predicates read below ``scope`` by atoms that do not mention its
    variable: a binding's verdict depends on all of their events, whatever the
    binding's value (the atoms of the scope's own nodes all mention it)."""
    names = set()
    for inner in descendants(scope):
        for n in inner.nodes:
            if isinstance(n, ir.Pred) and scope.var not in free_vars(n):
                names.add(n.name)
    return sorted(names)


def context_text(scope: Scope, ref, pred_index: dict[str, int]) -> str:
    """The shared context of a scope, as the expression handed to its
    ``_Quant.step``: what every binding reads that does not depend on the
    binding's value (the hoisted nodes' values, computed by the enclosing
    scope, and the events of ``context_preds``). A binding is skipped only
    while this is unchanged; see ``_Quant``."""
    items = [ref(h) for h in scope.hoisted]
    items += [f"I[{pred_index[n]}]" for n in context_preds(scope)]
    return "(" + "".join(i + ", " for i in items) + ")"


def positive_foralls(node: ir.Node, falsified: bool = True) -> list[ir.Quantifier]:
    """The ``forall`` quantifiers (over every value) that a falsifying binding
    of ``node`` can be read from: reached through ``and`` and, when ``node``
    is known to be false (``falsified``: a falsifying binding's body), also
    through ``or`` and the right side of ``->``. forall distributes over
    these, so a binding that falsifies such a quantifier falsifies ``node``
    in prenex form; through ``and`` alone a false quantifier makes ``node``
    false, so a property's own witness needs no knowledge of its verdict.
    Not through not, iff, temporal operators or exists."""
    match node:
        case ir.Quantifier(kind="forall", domain=None):
            return [node]
        case ir.And(args=xs):
            return [q for x in xs for q in positive_foralls(x, falsified)]
        case ir.Or(args=xs) if falsified:
            return [q for x in xs for q in positive_foralls(x, falsified)]
        case ir.Implies(right=b) if falsified:
            return positive_foralls(b, falsified)
    return []


def witness_tree(scope: Scope, slot_of) -> tuple:
    """(variable, ((slot, subtree), ...)): how ``_witness`` names a
    falsifying binding of ``scope``: its variable, then, in the binding's
    state, the nested foralls in positive position of its body."""
    children = []
    for q in positive_foralls(scope.node.body):
        if q in scope.nested:
            children.append((slot_of(scope, q), witness_tree(scope.nested[q], slot_of)))
    return (scope.var, tuple(children))
