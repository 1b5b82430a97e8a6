"""Name resolution and type checking: SpecFile -> Spec.

Decides what every name is (definition, Boolean or numeric signal, predicate,
quantified variable, constant), inlines definitions with their arguments,
wraps regex atoms, and rejects: unknown domains, wrong arity, recursion,
Booleans used as numbers and numbers as Booleans, regex operators inside
formulas, duplicate names, and a name used as two different kinds of input.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

from rvspec.errors import SpecError, did_you_mean
from rvspec.lang import ir
from rvspec.lang.parser import MAX_NESTING

BOOL, NUM, REGEX = "Boolean", "number", "regex"
ANY = "any"  # the argument type of a declared predicate that takes any value
# The kind resolution gives an input -> how a declaration spells it.
_DECLARED_KIND = {"Boolean signal": "bool", "numeric signal": "number"}


@dataclass
class _Scope:
    """What the names in the expression being resolved stand for."""

    args: dict[str, ir.Var | ir.Value] = field(default_factory=dict)  # definition parameters
    variables: frozenset[str] = frozenset()  # quantified variables in scope
    expanding: tuple[str, ...] = ()  # definitions being inlined, for recursion

    def bind_var(self, name: str) -> _Scope:
        args = {k: v for k, v in self.args.items() if k != name}
        return _Scope(args, self.variables | {name}, self.expanding)


def _counts_nesting(method):
    """A resolving method that counts one level of nesting around its work."""
    @functools.wraps(method)
    def counted(self, node, scope):
        self.enter(node)
        try:
            return method(self, node, scope)
        finally:
            self.depth -= 1
    return counted


class _Resolver:
    def __init__(self, spec: ir.SpecFile, text: str | None):
        self.spec = spec
        self.text = text
        self.definitions: dict[str, ir.Definition] = {}
        self.domains: dict[str, ir.DomainDecl] = {}
        self.goal_predicates: set[str] = set()
        # name -> (kind, span): kind is Boolean signal, numeric signal or predicate/arity.
        self.inputs: dict[str, tuple[str, ir.Span | None]] = {}
        self.depth = 0  # nesting of the expression being resolved
        # The declared inputs, by name; None when the spec declares none.
        self.declared: dict[str, ir.InputDecl] | None = None
        self.checking_definition = False  # parameters stand in for values
        self.kinds: dict[str, str | None] = {}  # definition -> the kind of its body

    def error(self, span, message, notes=()) -> SpecError:
        return SpecError.at(span, message, self.text, notes)

    def enter(self, node) -> None:
        """Count one level of nesting; past MAX_NESTING (definitions inlined
        count too) the spec is refused here, before anything recurses deeper."""
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise self.error(node.span, f"expression nested more than {MAX_NESTING} levels "
                             "deep (counting the definitions it uses, inlined): rvspec limits "
                             "nesting to keep compiling bounded; write it flatter")

    # ------------------------------------------------------------ items

    def run(self) -> ir.Spec:
        items_by_name: dict[str, ir.Node] = {}
        for item in self.spec.items:
            name = getattr(item, "name", None)
            if name is not None:
                if name in items_by_name:
                    first = items_by_name[name]
                    raise self.error(item.span, f"'{name}' is already declared",
                                     (f"first declared at {first.span}",))
                items_by_name[name] = item
            match item:
                case ir.Definition():
                    self.definitions[item.name] = item
                case ir.DomainDecl():
                    self.domains[item.name] = item
                case ir.GoalDecl():
                    self.goal_predicates.update(item.predicates)
                case ir.InputDecl():
                    if self.declared is None:
                        self.declared = {}
                    self.declared[item.name] = item
        self.check_declarations()
        properties, missions = [], []
        for item in self.spec.items:
            match item:
                case ir.PropertyDecl():
                    f = self.formula(item.body, _Scope())
                    properties.append(ir.Property(item.name, f, span=item.span))
                case ir.MissionDecl():
                    r = self.regex(item.body, _Scope())
                    missions.append(ir.Mission(item.name, r, span=item.span))
                case ir.Definition():
                    self.check_definition(item)
        for pred in sorted(self.goal_predicates):
            kind = self.inputs.get(pred)
            if kind is None:
                raise self.error(self._goal_span(pred), f"goal '{pred}' names a predicate that "
                                 f"no property or mission reads{did_you_mean(pred, self.inputs)}")
            if kind is not None and not kind[0].startswith("predicate"):
                raise self.error(self._goal_span(pred), f"goal '{pred}' must be a predicate "
                                 f"of one argument, but it is a {kind[0]}")
        declared = None if self.declared is None else tuple(self.declared.values())
        typed = sorted({t for d in declared or () for t in d.arg_types if t != ANY})
        domains = tuple((t, tuple(v.value for v in self.domains[t].values)) for t in typed)
        return ir.Spec(self.spec.path, tuple(properties), tuple(missions),
                       frozenset(self.goal_predicates), declared, domains,
                       span=self.spec.span)

    def check_declarations(self) -> None:
        """Each predicate argument type is a declared domain (or ``any``)."""
        for d in (self.declared or {}).values():
            for t in d.arg_types:
                if t != ANY and t not in self.domains:
                    raise self.error(d.span, f"input '{d.name}': unknown domain '{t}' for its "
                                     "arguments (declare it with 'domain {t} = {{...}}', or "
                                     f"write 'any'){did_you_mean(t, self.domains)}")

    def _goal_span(self, pred):
        for item in self.spec.items:
            if isinstance(item, ir.GoalDecl) and pred in item.predicates:
                return item.span
        return None

    def check_definition(self, d: ir.Definition) -> None:
        """Resolve an unused definition once, so its errors are not hidden."""
        scope = _Scope({p: ir.Value(p) for p in d.params}, frozenset(), (d.name,))
        kind = self.kind_of(d.body, scope)
        saved = dict(self.inputs)
        self.checking_definition = True
        try:
            if kind == REGEX:
                self.regex(d.body, scope)
            elif kind == NUM:
                self.numeric(d.body, scope)
            else:
                self.formula(d.body, scope)
        finally:
            self.checking_definition = False
        # Parameters were stand-in constants: they must not fix input kinds.
        self.inputs = saved

    # ------------------------------------------------------------ kinds

    def kind_of(self, node: ir.Node, scope: _Scope) -> str | None:
        """The kind an expression has syntactically; None if a bare signal
        (whose kind its use decides)."""
        if len(scope.expanding) > MAX_NESTING:
            raise self.error(self.definitions[scope.expanding[0]].span, f"definitions nested more than {MAX_NESTING} deep "
                             f"(through {', '.join(scope.expanding[:3])}, ...): rvspec limits "
                             "nesting to keep compiling bounded")
        match node:
            case ir.ReSeq() | ir.ReAlt() | ir.ReStar() | ir.RePlus() | ir.ReOpt():
                return REGEX
            case ir.Number() | ir.Arith() | ir.Neg() | ir.Abs():
                return NUM
            case ir.Name(name=n):
                if n in scope.args or n in scope.variables:
                    return "value"
                d = self.definitions.get(n)
                if d is not None and not d.params and n not in scope.expanding:
                    return self.definition_kind(d, scope)
                return None
            case ir.Apply(name=n):
                d = self.definitions.get(n)
                if d is not None and n not in scope.expanding:
                    return self.definition_kind(d, scope)
                return BOOL
        return BOOL

    def definition_kind(self, d: ir.Definition, scope: _Scope) -> str | None:
        """The kind of a definition's body (its parameters standing for values).
        It depends on the definition alone, so it is worked out once: a chain of
        definitions is then resolved in linear time, not quadratic."""
        if d.name not in self.kinds:
            inner = _Scope({p: ir.Value(p) for p in d.params}, frozenset(),
                           scope.expanding + (d.name,))
            self.kinds[d.name] = self.kind_of(d.body, inner)
        return self.kinds[d.name]

    # ------------------------------------------------------------ inputs

    def note_input(self, name: str, kind: str, span) -> None:
        if name == "time" and kind != "numeric signal":
            raise self.error(span, "'time' is the trace's clock: it can only be used as a "
                             "number")
        if self.declared is not None and name != "time":
            self.check_declared(name, kind, span)
        known = self.inputs.get(name)
        if known is None:
            self.inputs[name] = (kind, span)
            return
        if known[0] != kind:
            raise self.error(span, f"'{name}' is used here as a {kind}, but as a "
                             f"{known[0]} elsewhere", (f"first used at {known[1]}",))

    def check_declared(self, name: str, kind: str, span) -> None:
        """With declarations, every input is declared, as the kind it is used as."""
        d = self.declared.get(name)
        if d is None:
            raise self.error(span, f"'{name}' is not a declared input"
                             f"{did_you_mean(name, self.declared)}",
                             (f"declared inputs: {', '.join(sorted(self.declared)) or 'none'}",))
        if d.kind == "predicate":
            n = len(d.arg_types)
            ok = kind == f"predicate of {n} argument{'' if n == 1 else 's'}"
            spelt = f"a predicate {d.name}({', '.join(d.arg_types)})"
        else:
            ok = _DECLARED_KIND.get(kind) == d.kind
            spelt = f"a {d.kind} input"
        if not ok:
            raise self.error(span, f"'{name}' is used here as a {kind}, but declared as {spelt}",
                             (f"declared at {d.span}",))

    def check_arguments(self, pred: ir.Pred) -> None:
        """Constant arguments of a declared predicate lie in their domains."""
        d = (self.declared or {}).get(pred.name)
        if d is None or d.kind != "predicate" or self.checking_definition:
            return
        for i, (arg, t) in enumerate(zip(pred.args, d.arg_types, strict=False)):
            if t == ANY or not isinstance(arg, ir.Value):
                continue
            values = [v.value for v in self.domains[t].values]
            if arg.value not in values:
                raise self.error(arg.span or pred.span, f"{arg.value!r} is not in domain '{t}', "
                                 f"the type of argument {i + 1} of '{pred.name}'"
                                 f"{did_you_mean(str(arg.value), [str(v) for v in values])}",
                                 (f"domain '{t}' is declared at {self.domains[t].span}",))

    # ------------------------------------------------------------ formulas

    @_counts_nesting
    def formula(self, node: ir.Node, scope: _Scope) -> ir.Formula:
        match node:
            case ir.BoolConst():
                return node
            case ir.Name(name=n):
                return self.bool_name(node, n, scope)
            case ir.Apply():
                return self.apply(node, scope, BOOL)
            case ir.RawCompare():
                return self.compare(node, scope)
            case ir.Not(arg=a):
                return ir.Not(self.formula(a, scope), span=node.span)
            case ir.And(args=xs):
                return ir.And(tuple(self.formula(x, scope) for x in xs), span=node.span)
            case ir.Or(args=xs):
                return ir.Or(tuple(self.formula(x, scope) for x in xs), span=node.span)
            case ir.Implies(left=l, right=r):
                return ir.Implies(self.formula(l, scope), self.formula(r, scope), span=node.span)
            case ir.Iff(left=l, right=r):
                return ir.Iff(self.formula(l, scope), self.formula(r, scope), span=node.span)
            case ir.Previously(arg=a):
                return ir.Previously(self.formula(a, scope), span=node.span)
            case ir.Once(arg=a, interval=i):
                return ir.Once(self.formula(a, scope), i, span=node.span)
            case ir.Historically(arg=a, interval=i):
                return ir.Historically(self.formula(a, scope), i, span=node.span)
            case ir.Since(left=l, right=r, interval=i):
                return ir.Since(self.formula(l, scope), self.formula(r, scope), i,
                                span=node.span)
            case ir.Quantifier():
                return self.quantifier(node, scope)
            case ir.ReSeq() | ir.ReAlt() | ir.ReStar() | ir.RePlus() | ir.ReOpt():
                raise self.error(node.span, f"a regular expression ({_regex_word(node)}) is "
                                 "not a formula: regex operators belong in missions")
            case ir.Number() | ir.Arith() | ir.Neg() | ir.Abs():
                raise self.error(node.span, "a number is used here as a Boolean "
                                 "(compare it, e.g. x > 0)")
        raise self.error(node.span, f"unexpected {type(node).__name__} in a formula")

    def bool_name(self, node: ir.Name, n: str, scope: _Scope) -> ir.Formula:
        if n in scope.args or n in scope.variables:
            raise self.error(node.span, f"'{n}' is a value (a parameter or quantified "
                             "variable), not a formula; use it as a predicate's argument "
                             f"or compare it, e.g. {n} == c")
        d = self.definitions.get(n)
        if d is not None:
            return self.inline(d, (), node, scope, BOOL)
        if n in self.domains:
            raise self.error(node.span, f"'{n}' is a domain, not a formula")
        self.note_input(n, "Boolean signal", node.span)
        return ir.BoolSignal(n, span=node.span)

    def apply(self, node: ir.Apply, scope: _Scope, want: str):
        args = tuple(self.term(a, scope) for a in node.args)
        d = self.definitions.get(node.name)
        if d is not None:
            return self.inline(d, args, node, scope, want)
        if want == NUM:
            raise self.error(node.span, f"predicate '{node.name}' is a Boolean, used here "
                             "as a number")
        self.note_input(node.name, f"predicate of {len(args)} argument"
                        f"{'' if len(args) == 1 else 's'}", node.span)
        pred = ir.Pred(node.name, args, span=node.span)
        self.check_arguments(pred)
        return pred

    def term(self, node, scope: _Scope) -> ir.Var | ir.Value:
        if isinstance(node, ir.Value):
            return node
        n = node.name
        if n in scope.args:
            return scope.args[n]
        if n in scope.variables:
            return ir.Var(n, span=node.span)
        return ir.Value(n, span=node.span)

    def inline(self, d: ir.Definition, args, node, scope: _Scope, want: str):
        if d.name in scope.expanding:
            chain = " -> ".join(scope.expanding[scope.expanding.index(d.name):] + (d.name,))
            raise self.error(node.span, f"definition '{d.name}' is recursive ({chain})",
                             (f"'{d.name}' is defined at {d.span}",))
        if len(args) != len(d.params):
            raise self.error(node.span, f"'{d.name}' takes {len(d.params)} argument"
                             f"{'' if len(d.params) == 1 else 's'}, given {len(args)}",
                             (f"'{d.name}' is defined at {d.span}",))
        inner = _Scope(dict(zip(d.params, args, strict=True)), scope.variables,
                       scope.expanding + (d.name,))
        kind = self.kind_of(d.body, inner)
        if want == BOOL and kind == REGEX:
            raise self.error(node.span, f"'{d.name}' is a regular expression, used here as "
                             "a formula", (f"'{d.name}' is defined at {d.span}",))
        if want == BOOL and kind == NUM:
            raise self.error(node.span, f"'{d.name}' is a number, used here as a Boolean",
                             (f"'{d.name}' is defined at {d.span}",))
        if want == NUM and kind in (BOOL, REGEX):
            raise self.error(node.span, f"'{d.name}' is a {kind}, used here as a number",
                             (f"'{d.name}' is defined at {d.span}",))
        if want == REGEX:
            return self.regex(d.body, inner)
        if want == NUM:
            return self.numeric(d.body, inner)
        return self.formula(d.body, inner)

    def compare(self, node: ir.RawCompare, scope: _Scope) -> ir.Formula:
        l_val = self.is_value(node.left, scope)
        r_val = self.is_value(node.right, scope)
        if l_val or r_val:
            if node.op not in ("==", "!="):
                raise self.error(node.span, f"values can only be compared with == and !=, "
                                 f"not {node.op}")
            left = self.value_operand(node.left, scope)
            right = self.value_operand(node.right, scope)
            return ir.TermCompare(node.op, left, right, span=node.span)
        return ir.Compare(node.op, self.numeric(node.left, scope),
                          self.numeric(node.right, scope), span=node.span)

    def is_value(self, node, scope: _Scope) -> bool:
        return isinstance(node, ir.Name) and (node.name in scope.args
                                              or node.name in scope.variables)

    def value_operand(self, node, scope: _Scope):
        if isinstance(node, ir.Name):
            return self.term(ir.Ident(node.name, span=node.span), scope)
        if isinstance(node, ir.Number) and node.value == int(node.value):
            return ir.Value(int(node.value), span=node.span)
        raise self.error(node.span, "a variable can only be compared with another variable "
                         "or a constant")

    def quantifier(self, node: ir.Quantifier, scope: _Scope) -> ir.Quantifier:
        domain = node.domain
        if isinstance(domain, ir.DomainRef):
            decl = self.domains.get(domain.name)
            if decl is None:
                known = ", ".join(sorted(self.domains)) or "none is declared"
                raise self.error(domain.span, f"unknown domain '{domain.name}' "
                                 f"(known domains: {known})")
            domain = decl.values
        if domain is not None:
            domain = tuple(self.term(v, scope) if isinstance(v, ir.Ident) else v for v in domain)
        body = self.formula(node.body, scope.bind_var(node.var))
        return ir.Quantifier(node.kind, node.var, domain, body, span=node.span)

    # ------------------------------------------------------------ numbers

    @_counts_nesting
    def numeric(self, node: ir.Node, scope: _Scope) -> ir.NumExpr:
        match node:
            case ir.Number():
                return node
            case ir.Arith(op=op, left=l, right=r):
                return ir.Arith(op, self.numeric(l, scope), self.numeric(r, scope),
                                span=node.span)
            case ir.Neg(arg=a):
                return ir.Neg(self.numeric(a, scope), span=node.span)
            case ir.Abs(arg=a):
                return ir.Abs(self.numeric(a, scope), span=node.span)
            case ir.Name(name=n):
                if n in scope.args or n in scope.variables:
                    raise self.error(node.span, f"'{n}' is a value (a parameter or "
                                     "quantified variable), not a number")
                d = self.definitions.get(n)
                if d is not None:
                    return self.inline(d, (), node, scope, NUM)
                self.note_input(n, "numeric signal", node.span)
                return ir.NumSignal(n, span=node.span)
            case ir.Apply():
                return self.apply(node, scope, NUM)
            case ir.BoolConst():
                raise self.error(node.span, "a Boolean is used here as a number")
            case ir.ReSeq() | ir.ReAlt() | ir.ReStar() | ir.RePlus() | ir.ReOpt():
                raise self.error(node.span, "a regular expression is used here as a number")
        raise self.error(node.span, "a Boolean is used here as a number")

    # ------------------------------------------------------------ regexes

    @_counts_nesting
    def regex(self, node: ir.Node, scope: _Scope) -> ir.Regex:
        match node:
            case ir.ReSeq(items=xs):
                return ir.ReSeq(tuple(self.regex(x, scope) for x in xs), span=node.span)
            case ir.ReAlt(items=xs):
                return ir.ReAlt(tuple(self.regex(x, scope) for x in xs), span=node.span)
            case ir.ReStar(item=x):
                return ir.ReStar(self.regex(x, scope), span=node.span)
            case ir.RePlus(item=x):
                return ir.RePlus(self.regex(x, scope), span=node.span)
            case ir.ReOpt(item=x):
                return ir.ReOpt(self.regex(x, scope), span=node.span)
            case ir.Name(name=n) if n in self.definitions:
                return self.regex_or_atom(self.definitions[n], (), node, scope)
            case ir.Apply(name=n) if n in self.definitions:
                args = tuple(self.term(a, scope) for a in node.args)
                return self.regex_or_atom(self.definitions[n], args, node, scope)
        return ir.ReAtom(self.formula(node, scope), span=node.span)

    def regex_or_atom(self, d, args, node, scope):
        inner = _Scope({p: a for p, a in zip(d.params, args, strict=False)}, scope.variables,
                       scope.expanding + (d.name,))
        if len(args) == len(d.params) and self.kind_of(d.body, inner) == REGEX:
            return self.inline(d, args, node, scope, REGEX)
        return ir.ReAtom(self.inline(d, args, node, scope, BOOL), span=node.span)


def _regex_word(node) -> str:
    return {ir.ReSeq: "';'", ir.ReAlt: "'|'", ir.ReStar: "'*'", ir.RePlus: "'+'",
            ir.ReOpt: "'?'"}[type(node)]


def resolve(spec: ir.SpecFile, text: str | None = None) -> ir.Spec:
    """Resolve names and check types; raise SpecError at the first problem."""
    return _Resolver(spec, text).run()
