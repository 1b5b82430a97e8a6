"""Parse tree -> unresolved IR (``SpecFile``), keeping a span on every node.

Only what the text says is decided here: operator structure, intervals and
literals. Whether a name is a definition, a signal or a variable is the
resolution pass's business.
"""

from __future__ import annotations

from lark import Token, Transformer, Tree, v_args
from lark.exceptions import VisitError

from . import ir
from .errors import SpecError
from .parser import parse


def build(text: str, file: str = "<spec>") -> ir.SpecFile:
    """Parse spec text into a SpecFile of unresolved items."""
    tree = parse(text, file)
    try:
        return _Builder(file, text).transform(tree)
    except VisitError as e:
        # Lark wraps what a transformer callback raises; a SpecError is the
        # user's error and must reach them as such (not as an internal error).
        if isinstance(e.orig_exc, SpecError):
            raise e.orig_exc from None
        raise


RESERVED = frozenset({
    "forall", "exists", "not", "previously", "pre", "once", "historically", "always", "never",
    "since", "and", "or", "implies", "iff", "true", "false", "abs", "in", "def", "property",
    "mission", "domain", "goal"})


def _is_op(x) -> bool:
    return isinstance(x, Token) and x.type not in ("NAME", "NUMBER", "INT", "STRING", "UNIT")


@v_args(meta=True)
class _Builder(Transformer):
    def __init__(self, file: str, text: str):
        super().__init__()
        self.file = file
        self.text = text

    # -- helpers

    def _span(self, meta) -> ir.Span | None:
        if getattr(meta, "empty", True):
            return None
        return ir.Span(self.file, meta.line, meta.column, meta.end_line, meta.end_column)

    def _tok_span(self, tok: Token) -> ir.Span:
        return ir.Span(self.file, tok.line, tok.column, tok.end_line, tok.end_column)

    def _error(self, span, message) -> SpecError:
        return SpecError.at(span, message, self.text)

    # -- items

    def start(self, meta, items):
        return ir.SpecFile(self.file, tuple(items), span=self._span(meta))

    def _check_name(self, tok: Token, what: str) -> None:
        if str(tok) in RESERVED:
            raise self._error(self._tok_span(tok), f"'{tok}' is a reserved word and cannot "
                              f"name a {what}")

    def definition(self, meta, ch):
        name = ch[0]
        self._check_name(name, "definition")
        params = ch[1] if len(ch) == 3 else ()
        body = ch[-1]
        if len(set(params)) != len(params):
            raise self._error(self._span(meta), f"definition '{name}' repeats a parameter name")
        return ir.Definition(str(name), tuple(params), body, span=self._tok_span(name))

    def def_params(self, meta, names):
        return tuple(str(n) for n in names)

    def property(self, meta, ch):
        self._check_name(ch[0], "property")
        return ir.PropertyDecl(str(ch[0]), ch[1], span=self._tok_span(ch[0]))

    def mission(self, meta, ch):
        self._check_name(ch[0], "mission")
        return ir.MissionDecl(str(ch[0]), ch[1], span=self._tok_span(ch[0]))

    def domain(self, meta, ch):
        self._check_name(ch[0], "domain")
        return ir.DomainDecl(str(ch[0]), ch[1], span=self._tok_span(ch[0]))

    def goal(self, meta, names):
        return ir.GoalDecl(tuple(str(n) for n in names), span=self._span(meta))

    def value_set(self, meta, values):
        return tuple(values)

    def const_name(self, meta, ch):
        return ir.Value(str(ch[0]), span=self._tok_span(ch[0]))

    def const_int(self, meta, ch):
        return ir.Value(int(ch[0]), span=self._tok_span(ch[0]))

    def const_string(self, meta, ch):
        return ir.Value(_unquote(ch[0]), span=self._tok_span(ch[0]))

    # -- regexes

    def re_alt(self, meta, ch):
        return ir.ReAlt(tuple(c for c in ch if not _is_op(c)), span=self._span(meta))

    def re_seq(self, meta, ch):
        return ir.ReSeq(tuple(c for c in ch if not _is_op(c)), span=self._span(meta))

    def re_star(self, meta, ch):
        return ir.ReStar(ch[0], span=self._span(meta))

    def re_plus(self, meta, ch):
        return ir.RePlus(ch[0], span=self._span(meta))

    def re_opt(self, meta, ch):
        return ir.ReOpt(ch[0], span=self._span(meta))

    # -- quantifiers

    def quant(self, meta, ch):
        kind, binders, body = str(ch[0]), ch[1], ch[2]
        span = self._span(meta)
        for name, domain, _ in reversed(binders):
            body = ir.Quantifier(kind, name, domain, body, span=span)
        return body

    def binders(self, meta, ch):
        return ch

    def binder(self, meta, ch):
        name = str(ch[0])
        domain = None
        if len(ch) == 2:
            d = ch[1]
            domain = ir.DomainRef(str(d), span=self._tok_span(d)) if isinstance(d, Token) else d
        return (name, domain, self._tok_span(ch[0]))

    # -- Boolean structure

    def iff(self, meta, ch):
        operands = [c for c in ch if not _is_op(c)]
        out = operands[0]
        for nxt in operands[1:]:
            out = ir.Iff(out, nxt, span=self._span(meta))
        return out

    def implies(self, meta, ch):
        return ir.Implies(ch[0], ch[2], span=self._span(meta))

    def or_(self, meta, ch):
        return ir.Or(tuple(c for c in ch if not _is_op(c)), span=self._span(meta))

    def and_(self, meta, ch):
        return ir.And(tuple(c for c in ch if not _is_op(c)), span=self._span(meta))

    def since(self, meta, ch):
        left, interval, right = ch[0], None, ch[-1]
        if len(ch) == 4:
            interval = ch[2]
        return ir.Since(left, right, interval, span=self._span(meta))

    def not_(self, meta, ch):
        return ir.Not(ch[1], span=self._span(meta))

    def previously(self, meta, ch):
        return ir.Previously(ch[1], span=self._span(meta))

    def once(self, meta, ch):
        return ir.Once(ch[-1], ch[1] if len(ch) == 3 else None, span=self._span(meta))

    def historically(self, meta, ch):
        return ir.Historically(ch[-1], ch[1] if len(ch) == 3 else None, span=self._span(meta))

    def never(self, meta, ch):
        span = self._span(meta)
        interval = ch[1] if len(ch) == 3 else None
        return ir.Historically(ir.Not(ch[-1], span=span), interval, span=span)

    # -- intervals

    def interval(self, meta, ch):
        span = self._span(meta)
        lo = ch[0]
        hi = ch[1] if len(ch) == 2 else None
        units = {u for (_, u) in ([lo] + ([hi] if hi else []))}
        if len(units) > 1:
            raise self._error(span, "an interval's bounds must both count steps or both "
                                    "measure time (give both a unit, or neither)")
        unit = units.pop()
        for v, _ in [lo] + ([hi] if hi else []):
            if v == float("inf"):
                raise self._error(span, "an interval bound must be finite "
                                        "(write [a:] for no upper bound)")
        if unit == "steps":
            for v, _ in [lo] + ([hi] if hi else []):
                if v != int(v):
                    raise self._error(span, f"a step bound must be a whole number, got {v:g} "
                                            "(add a unit, s or ms, to measure time)")
        lo_v, hi_v = lo[0], (hi[0] if hi else None)
        if hi_v is not None and hi_v < lo_v:
            raise self._error(span, f"empty interval: the lower bound {lo_v:g} exceeds "
                                    f"the upper bound {hi_v:g}")
        if unit == "steps":
            lo_v = int(lo_v)
            hi_v = None if hi_v is None else int(hi_v)
        return ir.Interval(lo_v, hi_v, unit, span=span)

    def bound(self, meta, ch):
        value = float(ch[0])
        if len(ch) == 1:
            return (value, "steps")
        return (value / 1000.0 if str(ch[1]) == "ms" else value, "seconds")

    # -- numeric

    def comparison(self, meta, ch):
        span = self._span(meta)
        parts: list = []
        for c in ch:
            parts.append(c)
        links = []
        for i in range(1, len(parts), 2):
            links.append(ir.RawCompare(str(parts[i]), parts[i - 1], parts[i + 1], span=span))
        return links[0] if len(links) == 1 else ir.And(tuple(links), span=span)

    def arith(self, meta, ch):
        out = ch[0]
        for i in range(1, len(ch), 2):
            out = ir.Arith(str(ch[i]), out, ch[i + 1], span=self._span(meta))
        return out

    term = arith

    def neg(self, meta, ch):
        return ir.Neg(ch[1], span=self._span(meta))

    def abs_(self, meta, ch):
        return ir.Abs(ch[1], span=self._span(meta))

    def number(self, meta, ch):
        return ir.Number(float(ch[0]), span=self._tok_span(ch[0]))

    def true(self, meta, ch):
        return ir.BoolConst(True, span=self._tok_span(ch[0]))

    def false(self, meta, ch):
        return ir.BoolConst(False, span=self._tok_span(ch[0]))

    def name(self, meta, ch):
        return ir.Name(str(ch[0]), span=self._tok_span(ch[0]))

    def apply(self, meta, ch):
        return ir.Apply(str(ch[0]), tuple(ch[1]), span=self._span(meta))

    def args(self, meta, ch):
        return ch

    def arg_name(self, meta, ch):
        return ir.Ident(str(ch[0]), span=self._tok_span(ch[0]))

    def arg_int(self, meta, ch):
        return ir.Value(int(ch[0]), span=self._tok_span(ch[0]))

    def arg_string(self, meta, ch):
        return ir.Value(_unquote(ch[0]), span=self._tok_span(ch[0]))

    def __default__(self, data, children, meta):  # pragma: no cover - grammar/builder drift
        raise AssertionError(f"no builder for parse-tree node {data!r}")


def _unquote(tok: Token) -> str:
    body = str(tok)[1:-1]
    return body.encode("utf-8").decode("unicode_escape") if "\\" in body else body


__all__ = ["build", "Tree"]
