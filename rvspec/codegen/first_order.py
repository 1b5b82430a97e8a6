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

Any other closed scope with nested quantifiers is evaluated as relations
where ``rel_plan`` can (``_RelQuant``; its step written by ``RelStepWriter``):
every subformula keeps the finite set of its true or of its false tuples,
updated from what changed in its inputs; docs/first-order.md says which
scopes and why each rule is sound.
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
    rel: object = False  # rel_plan's result once worked out (False: not yet)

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
        if not scope.env and scope.rel:
            self._rel(scope)
        self._init(scope)
        self._touch(scope)
        self._body(scope)
        if lazy_ok(scope):
            self._lazy(scope)
        if fast_ok(scope):
            self._fast(scope)

    def _rel(self, scope: Scope) -> None:
        """The plan of a ``_RelQuant`` (``rel_plan``), its step written out and
        the class ``_QR`` that runs it."""
        w = self.w
        k = scope.key
        plan, root, wit, arity = scope.rel
        w.line(f"# {scope.node.kind} {comment_text(scope.var)} as relations "
               "(first_order.rel_plan): (plan, root, witness)")
        w.line(f"_qrel{k} = {(plan, root, wit)!r}")
        w.line()
        writer = RelStepWriter(k, plan, root, wit)
        step = writer.finish(arity)
        for line in writer.pw_functions() + step:
            w.line(line)
        w.line()
        w.line()
        w.line(f"class _QR{k}(_RelQuant):")
        with w.indent():
            w.line(f'"""{scope.node.kind} {comment_text(scope.var)} as relations, its step '
                   'generated."""')
            w.line("__slots__ = ()")
            w.line(f"indexes = {tuple(writer.indexes)!r}")
            w.line(f"dicts = {tuple(sorted(writer.seminaive))!r}")
            w.line(f"step = _qrstep{k}")
        w.line()
        w.line()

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


def quant_constructor(scope: Scope, steps_index: int, pred_index: dict[str, int] | None = None
                      ) -> str:
    """The expression that makes a fresh ``_Quant`` for ``scope``
    (``steps_index``: where the step count is in ``I``), or where ``fast_ok``
    a ``_MemoQuant`` (a ``_FastQuant`` with ``_MemoQuant.enabled`` off; the
    generic path with ``_Quant.exhaustive`` on or ``_FastQuant.enabled`` off:
    switches for tests), or, for a scope with nested ones that ``rel_plan``
    takes (``pred_index``: where each predicate's events are in ``I``), a
    ``_RelQuant`` (its plan interpreted with ``_RelQuant.generated`` off; the
    binding-by-binding path with ``_RelQuant.enabled`` off or
    ``_Quant.exhaustive`` on)."""
    lazy = f"_qlazy{scope.key}" if lazy_ok(scope) else "None"
    size = "" if scope.domain is None else f", {len(scope.domain)}"
    generic = (f"_Quant({scope.node.kind == 'forall'!r}, _qbody{scope.key}, "
               f"_qtouch{scope.key}, _qinit{scope.key}, _qidle{scope.key}, {lazy}, "
               f"{steps_index}{size})")
    fast = fast_ok(scope)
    if fast:
        scopes = "".join(f"_qsc{s.key}, " for s in scope.nested.values())
        args = f"({scope.node.kind == 'forall'!r}, _qfbind{scope.key}, ({scopes}), {steps_index})"
        generic = (f"((_QM{scope.key}{args} if _MemoQuant.enabled else _QF{scope.key}{args}) "
                   f"if _FastQuant.enabled and not _Quant.exhaustive else {generic})")
    # Relations where bindings nest: a scope of one variable is cheaper binding by
    # binding (a step touches the values its events name, each a few lookups)
    if not fast and scope.nested and pred_index is not None \
            and rel_plan(scope, pred_index) is not None:
        # the relational evaluation (``rel_plan``), unless switched off for tests;
        # its step generated, or interpreted (``_RelQuant.generated`` off)
        k = scope.key
        generic = (f"((_QR{k} if _RelQuant.generated else _RelQuant)(*_qrel{k}) "
                   f"if _RelQuant.enabled and not _Quant.exhaustive else {generic})")
    return generic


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


class _NoPlan(Exception):
    """The scope is outside ``rel_plan``'s fragment."""


class RelPlanner:
    """Builds the plan of a ``_RelQuant`` (see ``rel_plan``): nodes in
    dependency order. A literal is (node, negated, names): its node's set
    holds the literal's true tuples when the literal's polarity
    (``lit_pol``) is True, its false ones when False, and ``names`` are the
    variables at the tuples' places for this occurrence. A node's places are
    its variables in order of first occurrence, and a node says nothing of
    names: subformulas equal up to renaming their free variables (``held(t1,
    l1)``, ``held(t2, l2)``) are one node, computed once."""

    def __init__(self, scope: Scope, pred_index: dict[str, int]):
        self.scope = scope
        self.pred_index = pred_index
        self.plan: list[tuple] = []
        self.arity: list[int] = []
        self.enum: list[bool] = []
        self.memo: dict[ir.Node, tuple[int, bool, tuple[str, ...]]] = {}
        self.made: dict[tuple, int] = {}

    def _node(self, node: tuple, arity: int, enum: bool = True) -> int:
        known = self.made.get(node)
        if known is not None:  # the same computation on the same inputs: one node
            return known
        self.made[node] = len(self.plan)
        self.plan.append(node)
        self.arity.append(arity)
        self.enum.append(enum)
        return len(self.plan) - 1

    def lit_pol(self, lit) -> bool:
        return self.plan[lit[0]][1] != lit[1]

    def want(self, lit) -> bool:
        """What a filter tests the literal's node for: its polarity for a set
        of true or false tuples; for a guarded ('G') or pointwise ('P') node,
        whether the literal is the node itself (True) or its negation."""
        if self.plan[lit[0]][1] in ("G", "P"):
            return not lit[1]
        return self.lit_pol(lit)

    def _enumerable(self, lit) -> None:
        if not self.enum[lit[0]]:
            raise _NoPlan("a previously of a false-set literal read other than as a filter")

    @staticmethod
    def _pos(sub, names) -> tuple[int, ...]:
        return tuple(names.index(n) for n in sub)

    @staticmethod
    def _names(lits) -> tuple[str, ...]:
        out: list[str] = []
        for lt in lits:
            out += [n for n in lt[2] if n not in out]
        return tuple(out)

    def lit(self, node: ir.Node):
        known = self.memo.get(node)
        if known is None:
            try:
                known = self._lit(node)
            except _NoPlan as e:
                known = e
            self.memo[node] = known
        if isinstance(known, _NoPlan):  # a failure is remembered: no retrying the subtree
            raise _NoPlan(*known.args) from None
        return known

    def _lit(self, node: ir.Node):
        try:
            return self._lit_set(node)
        except _NoPlan:
            pass  # not as a set: as a guarded or a pointwise node, if it is one
        if node is self.scope.node:
            raise _NoPlan("the quantifier's body has no finite set")
        if isinstance(node, (ir.And, ir.Or, ir.Implies, ir.Quantifier)):
            return self._pointwise(node)
        if isinstance(node, ir.Historically) and node.interval is None:
            return self._guarded_hist(node.arg)
        raise _NoPlan(f"{type(node).__name__} outside the relational fragment")

    def _lit_set(self, node: ir.Node):
        if not free_vars(node) and node is not self.scope.node:  # the scope's own: worked out
            if node not in self.scope.hoisted:
                raise _NoPlan("a closed subformula not handed in")
            return self._node(("bool", True, self.scope.hoisted.index(node)), 0), False, ()
        match node:
            case ir.Pred(name=name, args=args):
                first: dict[str, int] = {}
                consts, eqs = [], []
                for j, a in enumerate(args):
                    if isinstance(a, ir.Var):
                        if a.name in first:
                            eqs.append((j, first[a.name]))
                        else:
                            first[a.name] = j
                    else:
                        consts.append((j, a.value))
                names = tuple(first)
                out = tuple(first[n] for n in names)
                return self._node(("pred", True, self.pred_index[name], len(args), out,
                                   tuple(consts), tuple(eqs)), len(names)), False, names
            case ir.Not(arg=a):
                i, neg, names = self.lit(a)
                return i, not neg, names
            case ir.And(args=xs):
                return self._conj([self.lit(x) for x in xs])
            case ir.Or(args=xs):
                return self._neg(self._conj([self._neg(self.lit(x)) for x in xs]))
            case ir.Implies(left=a, right=b):
                return self._neg(self._conj([self.lit(a), self._neg(self.lit(b))]))
            case ir.Previously(arg=a):
                la = self.lit(a)
                self._enumerable(la)
                c = self._literal_node(la)
                pol = self.lit_pol(la)
                # at step 0 previously is false everywhere: an infinite false set
                # unless the literal's set is its true set
                return self._node(("prev", pol, c, pol), len(la[2]), enum=pol), False, la[2]
            case ir.Once(arg=a, interval=None) | ir.Historically(arg=a, interval=None):
                la = self.lit(a)
                self._enumerable(la)
                c = self._literal_node(la)
                op = "once" if isinstance(node, ir.Once) else "hist"
                return self._node((op, self.lit_pol(la), c), len(la[2])), False, la[2]
            case ir.Since(left=a, right=b, interval=None):
                la, lb = self.lit(a), self.lit(b)
                self._enumerable(la)
                self._enumerable(lb)
                if not set(la[2]) <= set(lb[2]):
                    raise _NoPlan("since whose left side has variables its right side lacks")
                c = self._literal_node(lb)
                return self._node(("since", self.lit_pol(lb), la[0], self.lit_pol(la),
                                   self._pos(la[2], lb[2]), c), len(lb[2])), False, lb[2]
            case ir.Quantifier(kind=kind, var=var, body=body, domain=None):
                lb = self.lit(body)
                if var not in lb[2]:
                    return lb
                self._enumerable(lb)
                pol = self.lit_pol(lb)
                names = tuple(n for n in lb[2] if n != var)
                if pol == (kind == "forall"):
                    # forall over a finite true set, exists over a finite false set:
                    # false (true) for every tuple, there being infinitely many values
                    return self._node(("const", pol), len(names)), False, names
                # the projection of the literal's set: exists of a finite true set,
                # forall of a finite false set (the tuples some value falsifies)
                return self._project(lb[0], self._pos(names, lb[2]), pol), False, names
        raise _NoPlan(f"{type(node).__name__} outside the relational fragment")

    def _guarded_hist(self, arg: ir.Node):
        """``historically (A -> B)`` (or ``not A or B``), A and B with finite
        true sets: a guarded node ('G'). Its value is ``not G or t in S``
        where G is ``once A`` (a node of its own) over A's places and S, the
        finite part, holds the tuples of G where it is true: outside G, A was
        never true and the formula holds (whatever B); at the step a value
        enters G (A true for the first time) its tuples are B's now, and
        after that a tuple leaves S when A holds and B does not."""
        match arg:
            case ir.Implies(left=a, right=b):
                pass
            case ir.Or(args=(ir.Not(arg=a), b)) | ir.Or(args=(b, ir.Not(arg=a))):
                pass
            case _:
                raise _NoPlan("historically of something other than A -> B")
        la, lb = self.lit(a), self.lit(b)
        for lt in (la, lb):
            self._enumerable(lt)
            if not self.lit_pol(lt):
                raise _NoPlan("a guarded historically of a false-set literal")
        na, nb = self._literal_node(la), self._literal_node(lb)
        names = self._names([la, lb])
        g = self._node(("once", True, na), len(la[2]))
        return self._node(("ghist", "G", na, self._pos(la[2], names), nb,
                           self._pos(lb[2], names), g), len(names), enum=False), False, names

    def _pointwise(self, node: ir.Node):
        """A Boolean combination and quantifiers over set, guarded and closed
        literals, none of whose sets is finite: a pointwise node ('P'), kept
        as an expression and evaluated at the tuples a join filters (a
        quantified variable ranges over the values in its literals' sets at
        the other places, and one value in none of them, for all the rest)."""
        names = tuple(sorted(free_vars(node)))
        slots = {n: j for j, n in enumerate(names)}
        self._slots = len(names)
        expr = self._pw(node, slots)
        return self._node(("pw", "P", expr, self._slots), len(names), enum=False), False, names

    def _pw(self, node: ir.Node, slots: dict[str, int]):
        match node:
            case ir.Not(arg=a):
                return ("not", self._pw(a, slots))
            case ir.And(args=xs) | ir.Or(args=xs):
                return ("and" if isinstance(node, ir.And) else "or",
                        tuple(self._pw(x, slots) for x in xs))
            case ir.Implies(left=a, right=b):
                return ("or", (("not", self._pw(a, slots)), self._pw(b, slots)))
            case ir.Quantifier(kind=kind, var=var, body=body, domain=None) if free_vars(node):
                slot = self._slots
                self._slots += 1
                sub = self._pw(body, {**slots, var: slot})
                bound = set(slots.values())
                cands = []
                leaves = []
                for c, sl in _pw_leaves(sub):
                    leaves.append((c, sl))
                    if self.plan[c][0] == "ghist":  # its guard's values too: not G there
                        leaves.append((self.plan[c][6], tuple(sl[p] for p in self.plan[c][3])))
                for c, sl in leaves:
                    if slot in sl:
                        bpos = tuple(j for j, x in enumerate(sl) if x in bound)
                        cands.append((c, sl.index(slot), bpos, tuple(sl[j] for j in bpos)))
                return ("ex" if kind == "exists" else "all", slot, sub, tuple(cands))
        i, neg, names = self.lit(node)
        if self.plan[i][1] == "P":
            raise _NoPlan("a pointwise node inside another")
        if self.plan[i][1] != "G":
            self._enumerable((i, neg, names))
        return ("lit", i, self.want((i, neg, names)), tuple(slots[n] for n in names))

    def _project(self, child: int, keep: tuple[int, ...], pol: bool) -> int:
        """A count node: ``child``'s set cut to ``keep``; a projection of a
        projection is one (the tuples of the inner one are cuts of its
        child's: cutting those again is cutting the child's once)."""
        inner = self.plan[child]
        if inner[0] == "count" and len(inner[2]) == 1 and inner[1] == self.plan[inner[2][0][0]][1]:
            grand, keep0 = inner[2][0]
            child, keep = grand, tuple(keep0[j] for j in keep)
        return self._node(("count", pol, ((child, keep),)), len(keep))

    @staticmethod
    def _neg(lit):
        return lit[0], not lit[1], lit[2]

    def _literal_node(self, lit) -> int:
        """The node whose set is the literal's set (a negated literal is its
        node read the other way): a temporal operator reading it is told the
        literal's polarity (``lit_pol``), which is what its set means."""
        return lit[0]

    def _conj(self, lits):
        """The conjunction of ``lits``: a join when literals with finite true
        sets cover the variables (the others filter), else a union of finite
        false sets over the same variables (its node holds the false set)."""
        names = self._names(lits)
        gens = [lt for lt in lits if lt[2] and self.enum[lt[0]] and self.lit_pol(lt)]
        covered = {n for g in gens for n in g[2]}
        if covered == set(names):
            # the node's places: the generators' variables first (first occurrence)
            names = self._names(gens)
            filters = tuple((lt[0], self.want(lt), self._pos(lt[2], names))
                            for lt in lits if lt not in gens)
            return self._node(("join", True,
                               tuple((g[0], self._pos(g[2], names)) for g in gens),
                               filters, len(names)), len(names)), False, names
        for lt in lits:
            if not self.enum[lt[0]] or set(lt[2]) != set(names) or self.lit_pol(lt):
                raise _NoPlan("a conjunction neither joined nor a union of false sets")
            self._enumerable(lt)
        return self._node(("count", False, tuple((lt[0], self._pos(names, lt[2]))
                                                 for lt in lits)), len(names)), False, names


def rel_plan(scope: Scope, pred_index: dict[str, int]):
    """The plan of a ``_RelQuant`` for a top-level scope: (plan, root, witness
    description), or None when the scope is outside the fragment.

    The fragment: no comparison of variables, no bounded operator, no iff of
    open formulas, and every subformula over variables representable by a
    finite set, of its true tuples or of its false ones, as the rules below
    decide statically (the universe is infinite: every value not in an event
    behaves alike, and there are always more of them).

    - an atom: its true tuples are this step's events that fit it;
    - a negation: the same set, read the other way;
    - a conjunction: a join when literals with finite true sets (the
      generators) cover its variables, every other literal being a filter
      read at the joined tuples; else, when every literal has a finite false
      set over the conjunction's own variables, the union of those (its false
      set); or and -> by De Morgan;
    - exists over a finite true set: its projection (finite); over a finite
      false set: true for every tuple (infinitely many values are outside the
      set); forall dually;
    - previously: the literal's set one step late, with previously false
      everywhere at step 0: fine for a finite true set; a finite false set
      is only read as a join filter (at step 0 its false set is everything);
    - once/historically: union or intersection of the literal's sets over
      the steps (a union of finite sets is finite over finite steps,
      an intersection of finite sets finite);
    - a since b, where a's variables are among b's: T = T_b | (T' & a), or
      F = F_b & (F' | not a): finite when b's set is;
    - historically (A -> B), A and B with finite true sets: a guarded node,
      ``not once A or t in S`` with S finite (``RelPlanner._guarded_hist``);
    - a Boolean combination and quantifiers over literals none of whose sets
      is finite: a pointwise node, only read as a join's filter
      (``RelPlanner._pointwise``).

    Each step's work is driven by deltas: a node's set changes only at the
    tuples where an input's set changed (or, for since, the tuples of its own
    set, or of b's, whose values at a's places did), which is what a step of
    an unchanged past-time operator on unchanged inputs amounts to (a fixed
    point: prev of an unchanged set is it; once, historically and since of
    unchanged inputs and an unchanged state give that state). The runtime
    (``_RelQuant``) states each rule. Tested against the reference semantics
    and the exhaustive binding-by-binding path at every step."""
    if scope.rel is not False:
        return scope.rel
    scope.rel = _rel_plan(scope, pred_index)
    return scope.rel


def _rel_plan(scope: Scope, pred_index: dict[str, int]):
    if scope.env or scope.node.domain is not None:
        return None
    for node in scope.all_nodes():
        if isinstance(node, (ir.TermCompare, ir.Iff)) or getattr(node, "interval", None):
            return None
        if isinstance(node, ir.Quantifier) and node.domain is not None:
            return None  # over a finite domain: its unseen values are not infinitely many
    planner = RelPlanner(scope, pred_index)
    try:
        root = planner.lit(scope.node)
        wit = _rel_witness(planner, scope)
    except _NoPlan:
        return None
    plan, renumber = _live_nodes(planner.plan, [root[0]] + list(_witness_nodes(wit)))
    arity = [planner.arity[i] for i in sorted(renumber)]
    return plan, (renumber[root[0]], planner.lit_pol(root)), _renumbered(wit, renumber), arity


def _pw_leaves(expr):
    """(node, slots) of the literals of a pointwise expression."""
    match expr[0]:
        case "lit":
            yield expr[1], expr[3]
        case "not":
            yield from _pw_leaves(expr[1])
        case "and" | "or":
            for e in expr[1]:
                yield from _pw_leaves(e)
        case "ex" | "all":
            yield from _pw_leaves(expr[2])


def _pw_moved(expr, r):
    match expr[0]:
        case "lit":
            return ("lit", r(expr[1])) + expr[2:]
        case "not":
            return ("not", _pw_moved(expr[1], r))
        case "and" | "or":
            return (expr[0], tuple(_pw_moved(e, r) for e in expr[1]))
        case "ex" | "all":
            return (expr[0], expr[1], _pw_moved(expr[2], r),
                    tuple((r(c),) + tuple(rest) for c, *rest in expr[3]))
    raise AssertionError(expr)


def _pw_cands(expr):
    """The candidate sources of a pointwise expression's quantifiers."""
    match expr[0]:
        case "not":
            yield from _pw_cands(expr[1])
        case "and" | "or":
            for e in expr[1]:
                yield from _pw_cands(e)
        case "ex" | "all":
            yield from expr[3]
            yield from _pw_cands(expr[2])


def _children(node: tuple) -> list[int]:
    """The nodes a plan node reads."""
    match node[0]:
        case "ghist":
            return [node[2], node[4], node[6]]
        case "pw":
            return [c for c, _ in _pw_leaves(node[2])] + [c[0] for c in _pw_cands(node[2])]
        case "count":
            return [c for c, _ in node[2]]
        case "join":
            return [c for c, _ in node[2]] + [c for c, _, _ in node[3]]
        case "prev" | "once" | "hist":
            return [node[2]]
        case "since":
            return [node[2], node[5]]
    return []


def _live_nodes(plan: list[tuple], roots) -> tuple[tuple, dict[int, int]]:
    """The plan without the nodes nothing reads (left behind where a
    projection of a projection was made one), renumbered: (plan, old -> new)."""
    live = set(roots)
    for i in range(len(plan) - 1, -1, -1):
        if i in live:
            live.update(_children(plan[i]))
    renumber = {old: new for new, old in enumerate(sorted(live))}

    def moved(node):
        r = renumber.__getitem__
        match node[0]:
            case "count":
                return node[:2] + (tuple((r(c), k) for c, k in node[2]),)
            case "join":
                return node[:2] + (tuple((r(c), p) for c, p in node[2]),
                                   tuple((r(c), w, p) for c, w, p in node[3]), node[4])
            case "prev" | "once" | "hist":
                return node[:2] + (r(node[2]),) + node[3:]
            case "since":
                return node[:2] + (r(node[2]),) + node[3:5] + (r(node[5]),)
            case "ghist":
                return node[:2] + (r(node[2]), node[3], r(node[4]), node[5], r(node[6]))
            case "pw":
                return node[:2] + (_pw_moved(node[2], r), node[3])
        return node

    return tuple(moved(plan[i]) for i in sorted(live)), renumber


def _witness_nodes(wit):
    if wit is None:
        return
    yield wit[1]
    for kid in wit[4].values():
        yield from _witness_nodes(kid)


def _renumbered(wit, renumber):
    if wit is None:
        return None
    var, node, pol, names, kids = wit
    return (var, renumber[node], pol, names,
            {slot: _renumbered(k, renumber) for slot, k in kids.items()})


def _rel_witness(planner: RelPlanner, scope: Scope) -> tuple:
    """(variable, body node, polarity, body variables, {slot: ...}) for the
    foralls a witness reads (``witness_tree``); a forall whose body has a
    finite true set (false for every value, seen or not) is left out."""
    if scope.node.kind != "forall":
        return None
    lit = planner.lit(scope.node.body)
    body, names = lit[0], lit[2]
    if planner.lit_pol(lit) or scope.var not in names:
        raise _NoPlan("a witness among values no event holds")
    # a projection's false tuples are cuts of its child's: read the child's
    node = planner.plan[body]
    while node[0] == "count" and len(node[2]) == 1 and node[1] == planner.plan[node[2][0][0]][1]:
        child, keep = node[2][0]
        wider = [None] * planner.arity[child]
        for j, n in zip(keep, names, strict=True):
            wider[j] = n
        body, names = child, tuple(n if n is not None else f"#{j}" for j, n in enumerate(wider))
        node = planner.plan[body]
    kids = {}
    for q in positive_foralls(scope.node.body):
        if q in scope.nested:
            kids[slot_in_bits(scope, q)] = _rel_witness(planner, scope.nested[q])
    return (scope.var, body, False, names, kids)


def key_places(key: str, pos) -> str:
    """Generated expression: the tuple expression ``key`` cut to ``pos``:
    its items where ``key`` is a tuple display, else subscripts."""
    if key.startswith("(") and key.endswith(", )"):
        items = key[1:-3].split(", ")
        return "(" + "".join(items[p] + ", " for p in pos) + ")"
    return _key_expr(key, pos)


def _key_expr(t: str, pos) -> str:
    """Generated expression: the tuple ``t`` cut to the places ``pos``."""
    if len(pos) == 0:
        return "()"
    return "(" + "".join(f"{t}[{p}], " for p in pos) + ")"


class RelStepWriter:
    """Writes ``_qrstep<key>``, the step of a ``_RelQuant`` plan as straight
    code: each node's delta rule of ``_RelQuant`` (the interpreted step, its
    oracle in the tests) with the node's places, indexes and enumeration
    orders worked out here. A join's enumeration from a changed input binds
    that input's places and then takes, each time, the generator with most
    places bound (its index on those places), checking each generator as
    soon as all of its places are bound."""

    def __init__(self, key: str, plan: tuple, root: tuple, wit=None):
        self.key, self.plan, self.root = key, plan, root
        self.indexes: list[tuple[int, tuple[int, ...]]] = []
        self.lines: list[str] = []
        # joins read by one once node alone (and not a witness's): the once does
        # their work, their sets are not kept (see _join)
        readers: dict[int, list[int]] = {}
        for i, node in enumerate(plan):
            for c in _children(node):
                readers.setdefault(c, []).append(i)
        kept = {root[0], *_witness_nodes(wit)}
        self.fused = {c: r[0] for c, r in readers.items()
                      if plan[c][0] == "join" and c not in kept and len(r) == 1
                      and plan[r[0]][0] == "once" and plan[r[0]][1]}
        # once (G and M), M a once of true sets (it only grows), no filter: a tuple u
        # of G needs only the tuples M gained since u was last joined (those before
        # made tuples the once holds already); M keeps, per key, its tuples in order
        self.seminaive: dict[int, tuple] = {}
        for c, o in self.fused.items():
            _, _, gens, filters, _ = plan[c]
            if len(gens) != 2 or filters:
                continue
            for (m, pm), (g, pg) in (gens, gens[::-1]):
                if plan[m][0] == "once" and plan[m][1] and m != g:
                    fixed = tuple(j for j, p in enumerate(pm) if p in pg)
                    self.seminaive[o] = (g, pg, m, pm, fixed)
                    break

    def _ix(self, node: int, pos: tuple[int, ...]) -> str:
        if (node, pos) not in self.indexes:
            self.indexes.append((node, pos))
        return f"x{node}_{'_'.join(map(str, pos)) or 'e'}"

    def _memonly(self, c: int) -> bool:
        node = self.plan[c]
        return node[0] == "prev" and not node[3]

    def _test(self, c: int, want: bool, key: str) -> str:
        """Generated test: the literal over node ``c`` meaning ``want`` at ``key``."""
        if self.plan[c][1] == "P":
            return f"_qrpw{self.key}_{c}(S, X, {key}) == {want!r}"
        if self.plan[c][1] == "G":
            node = self.plan[c]
            g = key_places(key, node[3])
            v = f"({g} not in s{node[6]} or {key} in s{c})"
            return v if want else f"(not {v})"
        if self._memonly(c):
            return f"(first or {key} in s{c})" if want else f"(not first and {key} not in s{c})"
        return f"{key} in s{c}" if want else f"{key} not in s{c}"

    def write(self) -> list[str]:
        body: list[str] = []
        for i, node in enumerate(self.plan):
            body.append(f"# node {i}: {node[0]}")
            body += getattr(self, "_" + node[0])(i, node)
        head = [f"def _qrstep{self.key}(self, env, I, C):",
                '    """One step of the relations (first_order.RelStepWriter)."""',
                "    S, X, A, D = self.sets, self.ix, self.aux, self.delta",
                "    first = self.n == 0"]
        head.append("    " + "".join(f"s{i}, " for i in range(len(self.plan))) + "= S")
        for node, pos in self.indexes:
            head.append(f"    {self._ix(node, pos)} = X[{node}][{pos!r}]")
        head.append("    " + " = ".join(f"d{i}" for i in range(len(self.plan))) + " = None")
        out = head + ["    " + line for line in body]
        out.append("    self.n += 1")
        out.append(f"    verdict = (() in s{self.root[0]}) == {self.root[1]!r}")
        out.append("    changed = verdict != self.result")
        out.append("    self.result = verdict")
        out.append("    return verdict, changed")
        return out

    def _apply(self, i: int, add: str, rem: str) -> list[str]:
        """Lines: node ``i`` gains ``add``, loses ``rem`` (both sets, maybe
        empty), its indexes follow, and ``d<i>`` is the delta if any."""
        if rem == "-":  # nothing can leave: only what comes is applied
            return self._apply_adds(i, add)
        out = [f"if {add} or {rem}:",
               f"    s{i} -= {rem}",
               f"    s{i} |= {add}"]
        for node, pos in list(self.indexes):
            if node != i:
                continue
            ix = self._ix(node, pos)
            if pos[:1] == ("log",):  # a growing node's tuples per key, in order
                out += [f"    for t in {add}:",
                        f"        k = {_key_expr('t', pos[1:])}",
                        f"        b = {ix}.get(k)",
                        "        if b is None:",
                        f"            {ix}[k] = [t]",
                        "        else:",
                        "            b.append(t)"]
                continue
            out += [f"    for t in {rem}:",
                    f"        k = {_key_expr('t', pos)}",
                    f"        b = {ix}[k]",
                    "        b.discard(t)",
                    "        if not b:",
                    f"            del {ix}[k]",
                    f"    for t in {add}:",
                    f"        k = {_key_expr('t', pos)}",
                    f"        b = {ix}.get(k)",
                    "        if b is None:",
                    f"            {ix}[k] = {{t}}",
                    "        else:",
                    "            b.add(t)"]
        out.append(f"    d{i} = ({add}, {rem})")
        return out

    def _apply_adds(self, i: int, add: str) -> list[str]:
        """``_apply`` where nothing leaves the set (``rem`` is empty)."""
        out = [f"if {add}:",
               f"    s{i} |= {add}"]
        for node, pos in list(self.indexes):
            if node != i:
                continue
            ix = self._ix(node, pos)
            log = pos[:1] == ("log",)
            out += [f"    for t in {add}:",
                    f"        k = {_key_expr('t', pos[1:] if log else pos)}",
                    f"        b = {ix}.get(k)",
                    "        if b is None:",
                    f"            {ix}[k] = {'[t]' if log else '{t}'}",
                    "        else:",
                    f"            b.{'append' if log else 'add'}(t)"]
        out.append(f"    d{i} = ({add}, _RQ_NONE)")
        return out

    # The nodes. Each writes its lines; _apply is written last of all (once every
    # index is known), so a node's lines hold a marker that ``finish`` expands.

    def _pred(self, i, node):
        _, _, p, arity, out, consts, eqs = node
        conds = [f"t[{a}] == {c!r}" for a, c in consts] + [f"t[{a}] == t[{b}]" for a, b in eqs]
        if arity == 1:
            new = "{(t,) for t in e}"
        elif not conds and out == tuple(range(arity)):
            new = "set(e)"  # the events are tuples of the atom's arity (checked on input)
        else:
            cond = (" if " + " and ".join(conds)) if conds else ""
            new = f"{{{_key_expr('t', out)} for t in e{cond}}}"
        return [f"e = I[{p}]",
                f"if e or s{i}:",
                f"    new = {new}",
                f"    if new != s{i}:",
                f"        add, rem = new - s{i}, s{i} - new",
                f"        @apply {i} add rem 8"]

    def _bool(self, i, node):
        return [f"if bool(C[{node[2]}]) != (() in s{i}):",
                f"    add, rem = ({{()}}, set()) if C[{node[2]}] else (set(), {{()}})",
                f"    @apply {i} add rem 4"]

    def _const(self, i, node):
        return []

    def _count(self, i, node):
        kids = node[2]
        cond = " or ".join(f"d{c} is not None" for c, _ in kids)
        out = [f"if {cond}:",
               f"    cnt, touched = A[{i}], set()"]
        for c, keep in kids:
            key = "t" if keep == tuple(range(len(keep))) and self._arity(c) == len(keep) \
                else _key_expr("t", keep)
            out += [f"    if d{c} is not None:",
                    f"        for t in d{c}[1]:",
                    f"            k = {key}",
                    "            cnt[k] -= 1",
                    "            touched.add(k)",
                    f"        for t in d{c}[0]:",
                    f"            k = {key}",
                    "            cnt[k] = cnt.get(k, 0) + 1",
                    "            touched.add(k)"]
        out += ["    add, rem = set(), set()",
                "    for k in touched:",
                "        if cnt[k] <= 0:",
                "            del cnt[k]",
                f"            if k in s{i}:",
                "                rem.add(k)",
                f"        elif k not in s{i}:",
                "            add.add(k)",
                f"    @apply {i} add rem 4"]
        return out

    def _arity(self, c: int) -> int:
        return self.arity[c]

    def _prev(self, i, node):
        c = node[2]
        return [f"last = A[{i}]",
                "if last is not None:",
                "    add, rem = last",
                f"    @apply {i} add rem 4",
                f"A[{i}] = d{c}"]

    def _once(self, i, node):
        if node[2] in self.fused:
            return self._join(node[2], self.plan[node[2]], into=i)
        return self._accumulate(i, node, node[1])

    def _hist(self, i, node):
        return self._accumulate(i, node, not node[1])

    def _accumulate(self, i, node, union):
        c = node[2]
        out = ["if first:",
               f"    add = set(s{c})",
               f"    @apply {i} add - 4",
               f"elif d{c} is not None:"]
        if union:
            return out + [f"    add = {{t for t in d{c}[0] if t not in s{i}}}",
                          f"    @apply {i} add - 4"]
        return out + [f"    add, rem = set(), {{t for t in d{c}[1] if t in s{i}}}",
                      f"    @apply {i} add rem 4"]

    def _since(self, i, node):
        _, pol, a, awant, apos, b = node
        test = self._test(a, awant, _key_expr("t", apos))
        ix = self._ix(i if pol else b, apos)
        out = ["if first:",
               f"    add, rem = set(s{b}), set()",
               f"    @apply {i} add rem 4",
               f"elif d{a} is not None or d{b} is not None:",
               f"    cands = [t for u in (d{a}[0] | d{a}[1]) for t in {ix}.get(u, ())] "
               f"if d{a} is not None else []"]
        if pol:
            out += [f"    if d{b} is not None:",
                    f"        add = {{t for t in d{b}[0] if t not in s{i}}}",
                    f"        cands += d{b}[1]",
                    "    else:",
                    "        add = set()",
                    f"    rem = {{t for t in cands if t in s{i} and t not in s{b} and not {test}}}"]
        else:
            out += [f"    if d{b} is not None:",
                    f"        rem = {{t for t in d{b}[1] if t in s{i}}}",
                    f"        cands += d{b}[0]",
                    "    else:",
                    "        rem = set()",
                    f"    add = {{t for t in cands if t not in s{i} and t in s{b} and not {test}}}"]
        return out + [f"    @apply {i} add rem 4"]

    def pw_functions(self) -> list[str]:
        """``_qrpw<key>_<node>(S, X, u)`` for each pointwise node: its value
        at ``u``, the runtime's ``_RelQuant._pw`` written out. A quantified
        variable takes the values its literals' sets hold at its place
        (given the places bound) and a value in no set (``_RQ_FREE``), at
        which every set test is false, as for every value outside the sets."""
        out = []
        for i, node in enumerate(self.plan):
            if node[0] != "pw":
                continue
            nfree = self.arity[i]
            lines = [f"def _qrpw{self.key}_{i}(S, X, u):",
                     f'    """Pointwise node {i} at u."""']
            used = sorted({c for c, _ in _pw_leaves(node[2])} |
                          {self.plan[c][6] for c, _ in _pw_leaves(node[2])
                           if self.plan[c][0] == "ghist"} |
                          {c[0] for c in _pw_cands(node[2])})
            for c in used:
                lines.append(f"    s{c} = S[{c}]")
            for c, _, bpos, _ in _pw_cands(node[2]):
                if bpos:
                    lines.append(f"    {self._ix(c, bpos)} = X[{c}][{bpos!r}]")
            lines.append("    " + "".join(f"v{j}, " for j in range(nfree)) + "= u")
            body, result = self._pw_expr(node[2], 1)
            lines += body
            lines.append(f"    return {result}")
            out += lines + ["", ""]
        return out

    def _pw_expr(self, e, depth) -> tuple[list[str], str]:
        """(lines, expression) of a pointwise expression; a quantifier is a
        loop (lines) leaving its value in a local."""
        pad = "    " * depth
        match e[0]:
            case "lit":
                _, c, want, slots = e
                key = "(" + "".join(f"v{j}, " for j in slots) + ")"
                if self.plan[c][1] == "G":
                    node = self.plan[c]
                    g = "(" + "".join(f"v{slots[p]}, " for p in node[3]) + ")"
                    v = f"({g} not in s{node[6]} or {key} in s{c})"
                    return [], v if want else f"(not {v})"
                return [], (f"({key} in s{c})" if want else f"({key} not in s{c})")
            case "not":
                lines, v = self._pw_expr(e[1], depth)
                return lines, f"(not {v})"
            case "and" | "or":
                lines, vs = [], []
                for x in e[1]:
                    more, v = self._pw_expr(x, depth)
                    if more:  # a quantifier inside: evaluated first, in order (no side effects)
                        lines += more
                    vs.append(v)
                return lines, "(" + f" {e[0]} ".join(vs) + ")"
            case "ex" | "all":
                _, slot, sub, cands = e
                name = f"q{slot}"
                lines = [f"{pad}c{slot} = {{_RQ_FREE}}"]
                for c, at, bpos, bslots in cands:
                    if bpos:
                        key = "(" + "".join(f"v{j}, " for j in bslots) + ")"
                        rows = f"{self._ix(c, bpos)}.get({key}, ())"
                    else:
                        rows = f"s{c}"
                    lines.append(f"{pad}c{slot}.update(t[{at}] for t in {rows})")
                want = e[0] == "ex"
                lines.append(f"{pad}{name} = {not want!r}")
                lines.append(f"{pad}for v{slot} in c{slot}:")
                more, v = self._pw_expr(sub, depth + 1)
                lines += more
                lines += [f"{pad}    if {v} == {want!r}:",
                          f"{pad}        {name} = {want!r}",
                          f"{pad}        break"]
                return lines, name
        raise AssertionError(e)

    def _ghist(self, i, node):
        """The runtime's rule (``_RelQuant._ghist``) written out: new values
        of the guard bring B's tuples there, a tuple of S goes where A turned
        true (and was in G before) or B turned false, if A holds and B not."""
        _, _, a, apos, b, bpos, g = node
        n = len(set(apos) | set(bpos))
        shared = tuple(j for j, p in enumerate(bpos) if p in apos)
        parts = [f"u[{apos.index(p)}]" if p in apos else f"w[{bpos.index(p)}]" for p in range(n)]
        t = "(" + "".join(x + ", " for x in parts) + ")"
        if shared:
            key = "(" + "".join(f"u[{apos.index(bpos[j])}], " for j in shared) + ")"
            rows = f"{self._ix(b, shared)}.get({key}, ())"
        else:
            rows = f"s{b}"
        # an unchanged A, B and G leave S as it is (the rule reads only their deltas)
        return [f"if first or d{a} is not None or d{b} is not None or d{g} is not None:",
                f"    fresh = d{g}[0] if d{g} is not None else ()",
                f"    add = {{{t} for u in fresh for w in {rows}}}",
                "    rem = set()",
                "    if not first:",
                "        cands = set()",
                f"        if d{a} is not None:",
                f"            for u in d{a}[0]:",
                "                if u not in fresh:",
                f"                    old = {self._ix(i, apos)}.get(u)",
                "                    if old:",
                "                        cands |= old",
                f"        if d{b} is not None:",
                f"            for w in d{b}[1]:",
                f"                old = {self._ix(i, bpos)}.get(w)",
                "                if old:",
                "                    cands |= old",
                "        for t in cands:",
                f"            if {_key_expr('t', apos)} in s{a} and "
                f"{_key_expr('t', bpos)} not in s{b}:",
                "                rem.add(t)",
                f"    add -= s{i}",
                f"    @apply {i} add rem 4"]

    def _pw(self, i, node):
        for c, _, bpos, _ in _pw_cands(node[2]):
            if bpos:
                self._ix(c, bpos)
        return []

    def _sources(self, c: int):
        """Where a guarded or pointwise node's value may have changed: (node,
        ((place in that node's tuples, place in ``c``'s), ...)) for each
        input whose delta shows it; an empty tuple of places means anywhere."""
        node = self.plan[c]
        if node[0] == "ghist":
            n = len(set(node[3]) | set(node[5]))
            return [(c, tuple((j, j) for j in range(n))),
                    (node[6], tuple((j, p) for j, p in enumerate(node[3])))]
        out = []
        nfree = self.arity[c]
        for lc, slots in _pw_leaves(node[2]):
            out.append((lc, tuple((j, x) for j, x in enumerate(slots) if x < nfree)))
            inner = self.plan[lc]
            if inner[0] == "ghist":
                out.append((inner[6], tuple((j, slots[p]) for j, p in enumerate(inner[3])
                                            if slots[p] < nfree)))
        return out

    def _enum(self, gens, filters, bound: dict[int, str], depth: int, sink: str,
              unless: str | None = None) -> list[str]:
        """Lines (at indent ``depth``) adding to ``sink`` every tuple that
        extends the places in ``bound`` (place -> local name) and that the
        generators hold; ``filters`` are tested at the end, and so is
        ``unless`` (a set the tuple must not be in)."""
        pad = "    " * depth
        bound = dict(bound)
        out: list[str] = []
        todo = list(gens)
        while True:
            # a generator with every place bound is a test, as early as can be
            ready = [g for g in todo if all(p in bound for p in g[1])]
            for c, pos in ready:
                todo.remove((c, pos))
                key = "(" + "".join(f"{bound[p]}, " for p in pos) + ")"
                out.append(f"{pad}if {key} in s{c}:")
                pad += "    "
            if not todo:
                break
            c, pos = max(todo, key=lambda g: sum(p in bound for p in g[1]))
            todo.remove((c, pos))
            fixed = tuple(j for j, p in enumerate(pos) if p in bound)
            u = f"u{depth}_{len(out)}"
            if fixed:
                key = "(" + "".join(f"{bound[pos[j]]}, " for j in fixed) + ")"
                out.append(f"{pad}for {u} in {self._ix(c, fixed)}.get({key}, ()):")
            else:
                out.append(f"{pad}for {u} in s{c}:")
            pad += "    "
            for j, p in enumerate(pos):
                if p not in bound:
                    bound[p] = f"{u}[{j}]"
        t = "(" + "".join(f"{bound[p]}, " for p in range(len(bound))) + ")"
        tests = [self._test(c, want, "(" + "".join(f"{bound[p]}, " for p in pos) + ")")
                 for c, want, pos in filters]
        if unless is not None:
            tests.insert(0, f"{t} not in {unless}")
        if tests:
            out.append(f"{pad}if {' and '.join(tests)}:")
            pad += "    "
        out.append(f"{pad}{sink}.add({t})")
        return out

    def _join(self, i, node, into=None):
        """A join's lines; with ``into`` (a once node, the join's only
        reader), the once's lines instead, the join kept nowhere: a tuple
        enters ``once J`` when it enters J, so only the inputs' changes that
        can make a tuple of J (a generator's new tuples, a filter turned true,
        anything for a guarded or pointwise filter) are sought, and the new
        tuples of J that once holds already are left."""
        if i in self.fused and into is None:
            return [f"# read by node {self.fused[i]} alone, which does its work"]
        _, _, gens, filters, nvars = node
        memonly = any(self._memonly(c) for c, _, _ in filters)
        full = "first" + (" or self.n == 1" if memonly else "")
        closed = [c for c, _, pos in filters if not pos]
        # where a guarded or pointwise filter changed: (node, its places, the join's)
        partial = []
        for c, _, pos in filters:
            if self.plan[c][1] in ("G", "P") and pos:
                for src, places in self._sources(c):
                    if places:
                        partial.append((src, tuple(j for j, _ in places),
                                        tuple(pos[x] for _, x in places)))
                    else:
                        closed.append(src)
        if closed:
            full += "".join(f" or d{c} is not None" for c in dict.fromkeys(closed))
        o = i if into is None else into
        out = [f"if {full}:",
               "    new = set()"]
        out += self._enum(gens, filters, {}, 1, "new")
        if into is not None:
            out += [f"    add = new - s{o}",
                    f"    @apply {o} add - 4"]
        else:
            out += [f"    add, rem = new - s{i}, s{i} - new",
                    f"    @apply {i} add rem 4"]
        # (node, its places, the join's places, which side of its delta)
        inputs = [(c, tuple(range(len(pos))), pos, "[0]" if into is not None else None)
                  for c, pos in gens]
        inputs += [(c, tuple(range(len(pos))), pos,
                    None if into is None else ("[0]" if want else "[1]"))
                   for c, want, pos in filters if pos and self.plan[c][1] not in ("G", "P")]
        inputs += [(c, js, pos, None) for c, js, pos in partial]
        cond = " or ".join(dict.fromkeys(f"d{c} is not None" for c, _, _, _ in inputs)) \
            or "False"
        out += [f"elif {cond}:",
                "    cands = set()"]
        for c, js, pos, side in inputs:
            names = {p: f"u[{j}]" for j, p in zip(js, pos, strict=True)}
            key = "u" if js == tuple(range(self.arity[c])) else \
                "(" + "".join(f"u[{j}], " for j in js) + ")"
            changed = f"d{c}[0] | d{c}[1]" if side is None else f"d{c}{side}"
            if into is not None and into in self.seminaive and c == self.seminaive[into][0]:
                out += self._seminaive(into, nvars)
                continue
            out += [f"    if d{c} is not None:",
                    f"        for u in {changed}:"]
            if into is not None:
                pass  # no set of its own to look in
            elif sorted(pos) == list(range(nvars)):  # the tuple itself: no index
                t = "(" + "".join(f"{names[p]}, " for p in range(nvars)) + ")"
                out += [f"            if {t} in s{i}:",
                        f"                cands.add({t})"]
            else:
                out += [f"            old = {self._ix(i, pos)}.get({key})",
                        "            if old:",
                        "                cands |= old"]
            if into is not None:  # the tuples made here are J's now: checked as made
                out += self._enum(gens, filters, names, 3, "cands", unless=f"s{o}")
            else:
                out += self._enum(gens, (), names, 3, "cands")
        checks = [f"{_key_expr('t', pos)} in s{c}" for c, pos in gens]
        checks += [self._test(c, want, _key_expr("t", pos)) for c, want, pos in filters]
        if into is not None:
            out += ["    add = cands",
                    f"    @apply {o} add - 4"]
            return out
        out += [f"    new = {{t for t in cands if {' and '.join(checks)}}}",
                f"    add, rem = new - s{i}, (cands - new) & s{i}",
                f"    @apply {i} add rem 4"]
        return out

    def _seminaive(self, o: int, nvars: int) -> list[str]:
        """Lines: G's new tuples joined with what M gained since each was
        last joined (``seminaive``), into ``cands`` unless once holds them."""
        g, pg, m, pm, fixed = self.seminaive[o]
        log = self._ix(m, ("log",) + fixed)
        key = "(" + "".join(f"u[{pg.index(pm[j])}], " for j in fixed) + ")"
        t = "(" + "".join(f"u[{pg.index(p)}], " if p in pg else f"w[{pm.index(p)}], "
                          for p in range(nvars)) + ")"
        return [f"    if d{g} is not None:",
                f"        done = A[{o}]",
                f"        for u in d{g}[0]:",
                f"            b = {log}.get({key}, ())",
                "            for w in b[done.get(u, 0):]:",
                f"                t = {t}",
                f"                if t not in s{o}:",
                "                    cands.add(t)",
                "            done[u] = len(b)"]

    def finish(self, arity: list[int]) -> list[str]:
        """The whole function, the ``@apply`` markers expanded."""
        self.arity = arity
        lines = self.write()
        out = []
        for line in lines:
            stripped = line.lstrip()
            if stripped.startswith("@apply"):
                _, i, add, rem, _ = stripped.split()
                pad = line[:len(line) - len(stripped)]
                out += [pad + x for x in self._apply(int(i), add, rem)]
            else:
                out.append(line)
        return out
