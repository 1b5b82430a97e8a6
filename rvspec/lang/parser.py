"""Spec text -> Lark parse tree, with syntax errors said in words."""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

import lark
from lark import Lark, Tree

from rvspec.errors import SpecError

# What each terminal is, for "expected ..." messages.
TERMINAL_WORDS = {
    "NAME": "a name",
    "NUMBER": "a number",
    "INT": "an integer",
    "STRING": "a string",
    "UNIT": "a unit (s or ms)",
    "LPAR": "'('",
    "RPAR": "')'",
    "LSQB": "'['",
    "RSQB": "']'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "COMMA": "','",
    "COLON": "':'",
    "DOT": "'.'",
    "EQUAL": "'='",
    "CMPOP": "a comparison",
    "PLUS": "'+'",
    "MINUS": "'-'",
    "STAR": "'*'",
    "SLASH": "'/'",
    "RSTAR": "'*'",
    "RPLUS": "'+'",
    "STAR_BRACES": "'{*}'",
    "QMARK": "'?'",
    "BAR": "'|'",
    "SEMI": "';'",
    "QUANT": "'forall' or 'exists'",
    "NOT": "'not'",
    "PREVIOUSLY": "'previously'",
    "ONCE": "'once'",
    "HISTORICALLY": "'historically'",
    "NEVER": "'never'",
    "SINCE": "'since'",
    "AND": "'and'",
    "OR": "'or'",
    "IMPLIES": "'implies'",
    "IFF": "'iff'",
    "TRUE": "'true'",
    "FALSE": "'false'",
    "ABS": "'abs'",
    "IN": "'in'",
    "DEF": "'def'",
    "PROPERTY": "'property'",
    "MISSION": "'mission'",
    "DOMAIN": "'domain'",
    "GOAL": "'goal'",
    "INPUT_KW": "'input'",
    "EVENT_KW": "'event'",
    "$END": "the end of the file",
}

ITEM_KEYWORDS = {"DEF", "PROPERTY", "MISSION", "DOMAIN", "GOAL", "INPUT_KW", "EVENT_KW"}
OPERAND_STARTS = {"NAME", "NUMBER", "LPAR", "MINUS", "NOT", "PREVIOUSLY", "ONCE",
                  "HISTORICALLY", "NEVER", "TRUE", "FALSE", "ABS", "QUANT"}
# The deepest nesting of operators an expression may have (after definitions
# are inlined). Every compiler stage walks expressions recursively and the
# generated module must stay within what Python's own parser accepts; a spec
# nested deeper is refused with this limit named, instead of a RecursionError.
MAX_NESTING = 200

BINARY_OPERATORS = {"AND", "OR", "IMPLIES", "IFF", "SINCE", "CMPOP", "PLUS", "MINUS",
                    "STAR", "SLASH", "BAR", "SEMI", "RSTAR", "RPLUS", "QMARK", "STAR_BRACES"}


@functools.cache
def grammar_text() -> str:
    """The grammar shipped in the package (``grammar/`` in a source checkout)."""
    try:
        return resources.files("rvspec.lang.grammar").joinpath("rvspec.lark").read_text("utf-8")
    except ModuleNotFoundError:
        checkout = Path(__file__).resolve().parents[2] / "grammar" / "rvspec.lark"
        return checkout.read_text("utf-8")


@functools.cache
def _parser() -> Lark:
    return Lark(
        grammar_text(),
        parser="lalr",
        lexer="contextual",
        propagate_positions=True,
        maybe_placeholders=False,
    )


def parse(text: str, file: str = "<spec>") -> Tree:
    """Parse spec text; raise SpecError at the offending place."""
    try:
        tree = _parser().parse(text)
    except lark.UnexpectedCharacters as e:
        raise _error(text, file, e.line, e.column,
                     f"unexpected character {text[e.pos_in_stream]!r}",
                     e.allowed) from None
    except lark.UnexpectedToken as e:
        tok = e.token
        if tok.type == "$END":
            line, col = _end_position(text)
            return_what = "unexpected end of file"
        else:
            line, col = tok.line, tok.column
            return_what = f"unexpected {_describe_token(tok)}"
        raise _error(text, file, line, col, return_what, e.expected) from None
    except lark.UnexpectedEOF as e:
        line, col = _end_position(text)
        raise _error(text, file, line, col, "unexpected end of file", e.expected) from None
    _check_nesting(tree, text, file)
    return tree


def _check_nesting(tree: Tree, text: str, file: str) -> None:
    """Refuse parse trees nested deeper than MAX_NESTING (an iterative walk:
    the later stages recurse, this one must not)."""
    stack = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING + 1:  # start and the item add one level each
            meta = node.meta
            raise SpecError(f"expression nested more than {MAX_NESTING} levels deep: "
                            "rvspec limits nesting to keep compiling bounded; split it or "
                            "write it flatter", file, getattr(meta, "line", None),
                            getattr(meta, "column", None), source=text)
        for child in node.children:
            if isinstance(child, Tree):
                stack.append((child, depth + 1))


def _describe_token(tok) -> str:
    if tok.type in ("NAME", "NUMBER", "INT", "STRING"):
        return f"{TERMINAL_WORDS[tok.type][2:] if tok.type != 'INT' else 'integer'} {tok.value!r}"
    return repr(str(tok.value))


def _end_position(text: str) -> tuple[int, int]:
    stripped = text.rstrip()
    lines = stripped.split("\n")
    return len(lines), len(lines[-1]) + 1


def _error(text, file, line, col, what, expected) -> SpecError:
    expected = set(expected or ())
    unclosed = _unclosed_bracket(text, line, col)
    # The LALR tables may list closing brackets that nothing opened: only the
    # closer of the innermost open bracket can really come next.
    open_closer = {"(": "RPAR", "[": "RSQB", "{": "RBRACE"}[unclosed[0]] if unclosed else None
    expected = {k for k in expected
                if k not in ("RPAR", "RSQB", "RBRACE") or k == open_closer}
    message = what
    notes: list[str] = []
    if unclosed is not None and ("RPAR" in expected or "RSQB" in expected
                                 or "RBRACE" in expected or _is_item_boundary(text, line, col)):
        ch, uline, ucol = unclosed
        closer = {"(": "')'", "[": "']'", "{": "'}'"}[ch]
        if _is_item_boundary(text, line, col):
            # Point where the closer is missing: the end of the unfinished item.
            line, col = _end_of_text_before(text, line, col)
            what = "unexpected end of the item"
        message = f"{what}: missing {closer} to close the {ch!r} at line {uline}, column {ucol}"
    elif expected:
        message = f"{what}; expected {_expected_words(expected)}"
    if unclosed is None and "RPAR" not in expected and _stray_closer(text, line, col):
        message = f"{what}: this ')' closes nothing"
    if _after_quantifier_word(text, line, col):
        message = (f"{what}: a quantifier stands at the start of a formula, after '->' "
                   "or '.', or in parentheses, e.g. 'a and (forall X. p(X))'")
    return SpecError(message, file, line, col, source=text, notes=tuple(notes))


def _expected_words(expected: set[str]) -> str:
    kinds = set(expected)
    words: list[str] = []
    if kinds & ITEM_KEYWORDS and kinds >= ITEM_KEYWORDS:
        words.append("a new item (def, property, mission, domain, goal, input or event)")
        kinds -= ITEM_KEYWORDS
    if len(kinds & OPERAND_STARTS) >= 4:
        words.append("a formula or expression")
        kinds -= OPERAND_STARTS
    if len(kinds & BINARY_OPERATORS) >= 4:
        words.append("an operator")
        kinds -= BINARY_OPERATORS
    seen = set(words)
    for k in sorted(kinds):
        w = TERMINAL_WORDS.get(k, k.lower())
        if w not in seen:
            seen.add(w)
            words.append(w)
    if len(words) == 1:
        return words[0]
    return ", ".join(words[:-1]) + " or " + words[-1]


def _scan_brackets(text: str, stop_line: int, stop_col: int):
    """Yield (char, line, col) for each bracket before the stop position,
    skipping comments and strings."""
    line, col = 1, 1
    i, n = 0, len(text)
    while i < n:
        if (line, col) >= (stop_line, stop_col):
            return
        c = text[i]
        if c == "#":
            while i < n and text[i] != "\n":
                i += 1
            continue
        if c in "\"'":
            j = i + 1
            while j < n and text[j] not in (c, "\n"):
                j += 2 if text[j] == "\\" else 1
            col += j + 1 - i
            i = j + 1
            continue
        if c == "{" and text.startswith("{*}", i):
            i += 3
            col += 3
            continue
        if c in "()[]{}":
            yield c, line, col
        if c == "\n":
            line, col = line + 1, 1
        else:
            col += 1
        i += 1


def _unclosed_bracket(text: str, line: int, col: int):
    """The innermost bracket opened before (line, col) in the current item
    and not closed, or None."""
    stack: list[tuple[str, int, int]] = []
    pairs = {")": "(", "]": "[", "}": "{"}
    for c, bl, bc in _scan_brackets(text, line, col):
        if c in "([{":
            stack.append((c, bl, bc))
        elif stack and stack[-1][0] == pairs[c]:
            stack.pop()
    return stack[-1] if stack else None


def _stray_closer(text: str, line: int, col: int) -> bool:
    lines = text.split("\n")
    return 1 <= line <= len(lines) and lines[line - 1][col - 1: col] == ")"


def _after_quantifier_word(text: str, line: int, col: int) -> bool:
    lines = text.split("\n")
    if not 1 <= line <= len(lines):
        return False
    before = lines[line - 1][: col - 1].rstrip().split()
    return bool(before) and before[-1] in ("forall", "exists")


def _end_of_text_before(text: str, line: int, col: int) -> tuple[int, int]:
    """The position just after the last character of code before (line, col)."""
    lines = text.split("\n")
    cur_line, cur_col = line, col
    while cur_line >= 1:
        src = lines[cur_line - 1] if cur_line <= len(lines) else ""
        code = _strip_comment(src[: cur_col - 1]).rstrip()
        if code:
            return cur_line, len(code) + 1
        cur_line -= 1
        cur_col = len(lines[cur_line - 1]) + 1 if cur_line >= 1 else 1
    return line, col


def _strip_comment(src: str) -> str:
    quote = None
    for i, c in enumerate(src):
        if quote:
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c == "#":
            return src[:i]
    return src


def _is_item_boundary(text: str, line: int, col: int) -> bool:
    lines = text.split("\n")
    if line > len(lines):
        return True
    rest = lines[line - 1][col - 1:]
    return rest == "" or rest.split(" ", 1)[0] in ("def", "property", "mission", "domain", "goal",
                                                   "input", "event")
