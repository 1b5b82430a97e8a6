"""Parse tree -> unresolved IR (``SpecFile``), keeping a span on every node.

Only what the text says is decided here: operator structure, intervals and
literals. Whether a name is a definition, a signal or a variable is the
resolution pass's business.
"""

from __future__ import annotations

import sys
import unicodedata

from lark import Token, Transformer, Tree, v_args
from lark.exceptions import VisitError

from rvspec.errors import SpecError
from rvspec.lang import ir
from rvspec.lang.parser import parse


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
    "mission", "domain", "goal", "input", "event"})
SIGNAL_TYPES = {"number": "number", "bool": "bool", "boolean": "bool"}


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
        # A declaration item holds several inputs: they are items of their own.
        flat = [x for item in items for x in (item if isinstance(item, tuple) else (item,))]
        return ir.SpecFile(self.file, tuple(flat), span=self._span(meta))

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
        for n in names:
            self._check_name(n, "parameter")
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
        for n in names:
            self._check_name(n, "goal predicate")
        return ir.GoalDecl(tuple(str(n) for n in names), span=self._span(meta))

    def declaration(self, meta, ch):
        return tuple(c for c in ch if isinstance(c, ir.InputDecl))

    def declared_signal(self, meta, ch):
        name, kind = ch
        self._check_name(name, "input")
        if str(kind) not in SIGNAL_TYPES:
            raise self._error(self._tok_span(kind), f"unknown input type '{kind}': a signal "
                              "is a number or a bool; a predicate is written name(domain, ...)")
        return ir.InputDecl(str(name), SIGNAL_TYPES[str(kind)], span=self._tok_span(name))

    def declared_predicate(self, meta, ch):
        name, *types = ch
        self._check_name(name, "input")
        for t in types:
            self._check_name(t, "domain")
        return ir.InputDecl(str(name), "predicate", tuple(str(t) for t in types),
                            span=self._tok_span(name))

    def value_set(self, meta, values):
        return tuple(values)

    def const_name(self, meta, ch):
        self._check_name(ch[0], "constant")
        return ir.Value(str(ch[0]), span=self._tok_span(ch[0]))

    def const_int(self, meta, ch):
        return ir.Value(_integer(ch[0], self.file, self.text), span=self._tok_span(ch[0]))

    def const_string(self, meta, ch):
        return ir.Value(_unquote(ch[0], self.file, self.text), span=self._tok_span(ch[0]))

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
        self._check_name(ch[0], "variable")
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
        self._check_name(ch[0], "signal")
        return ir.Name(str(ch[0]), span=self._tok_span(ch[0]))

    def apply(self, meta, ch):
        self._check_name(ch[0], "predicate")
        return ir.Apply(str(ch[0]), tuple(ch[1]), span=self._span(meta))

    def args(self, meta, ch):
        return ch

    def arg_name(self, meta, ch):
        self._check_name(ch[0], "constant or variable")
        return ir.Ident(str(ch[0]), span=self._tok_span(ch[0]))

    def arg_int(self, meta, ch):
        return ir.Value(_integer(ch[0], self.file, self.text), span=self._tok_span(ch[0]))

    def arg_string(self, meta, ch):
        return ir.Value(_unquote(ch[0], self.file, self.text), span=self._tok_span(ch[0]))

    def __default__(self, data, children, meta):  # pragma: no cover - grammar/builder drift
        raise AssertionError(f"no builder for parse-tree node {data!r}")


_SIMPLE_ESCAPES = {"\\": "\\", "'": "'", '"': '"', "n": "\n", "t": "\t", "r": "\r",
                   "a": "\a", "b": "\b", "f": "\f", "v": "\v"}
_OCTAL = "01234567"
_HEX_ESCAPES = {"x": 2, "u": 4, "U": 8}


def _unquote(tok: Token, file: str, text: str) -> str:
    """The value of a quoted string: Python's escapes, the text between them
    kept exactly as written (non-ASCII included); a bad escape is an error at
    its place."""
    body = str(tok)[1:-1]
    if "\\" not in body:
        return body
    out: list[str] = []
    i = 0
    while i < len(body):
        c = body[i]
        if c != "\\":
            out.append(c)
            i += 1
            continue
        # The token is on one line (strings cannot span lines): column of the backslash.
        where = (file, tok.line, tok.column + 1 + i)
        e = body[i + 1]  # the grammar guarantees a character after a backslash
        if e in _SIMPLE_ESCAPES:
            out.append(_SIMPLE_ESCAPES[e])
            i += 2
        elif e in _OCTAL:
            n = 1
            while n < 3 and body[i + 1 + n: i + 2 + n] and body[i + 1 + n] in _OCTAL:
                n += 1
            out.append(chr(int(body[i + 1: i + 1 + n], 8)))
            i += 1 + n
        elif e in _HEX_ESCAPES:
            n = _HEX_ESCAPES[e]
            digits = body[i + 2: i + 2 + n]
            if len(digits) != n or any(d not in "0123456789abcdefABCDEF" for d in digits):
                raise SpecError(f"bad escape '\\{e}': it needs {n} hexadecimal digits", *where,
                                source=text)
            code = int(digits, 16)
            if code > 0x10FFFF:
                raise SpecError(f"bad escape '\\{e}{digits}': beyond the last Unicode code "
                                "point U+10FFFF", *where, source=text)
            out.append(chr(code))
            i += 2 + n
        elif e == "N":
            end = body.find("}", i)
            if not body.startswith("{", i + 2) or end < 0:
                raise SpecError("bad escape '\\N': write '\\N{NAME}'", *where, source=text)
            name = body[i + 3: end]
            try:
                out.append(unicodedata.lookup(name))
            except KeyError:
                raise SpecError(f"bad escape '\\N{{{name}}}': no Unicode character has that "
                                "name", *where, source=text) from None
            i = end + 1
        else:
            raise SpecError(f"unknown escape '\\{e}' (write '\\\\' for a backslash)", *where,
                            source=text)
    return "".join(out)


def _integer(tok: Token, file: str, text: str) -> int:
    limit = sys.get_int_max_str_digits() or 4300
    if len(str(tok)) > limit:
        raise SpecError(f"integer constant of {len(str(tok))} digits: the limit is {limit}",
                        file, tok.line, tok.column, source=text)
    return int(tok)


__all__ = ["build", "Tree"]
