"""The grammar and parser: precedence, associativity, synonyms, syntax errors.

Precedence (loosest first, issue 2): iff, implies (right associative), or, and,
since (right associative), unary (not, previously, once, historically, never),
comparisons (chained), + -, * /, unary minus. Each case parses a formula and
compares the unresolved IR with the structure written out by hand (spans do
not take part in IR equality).

Syntax error messages are golden files (tests/golden/parser_*.txt); regenerate
them with RVSPEC_REGEN_GOLDEN=1 (see tests/conftest.py).
"""

from __future__ import annotations

import pytest
from lark import Tree

from rvspec.errors import SpecError
from rvspec.lang import ir
from rvspec.lang.build import build
from rvspec.lang.parser import parse

p, q, r, s = (ir.Name(n) for n in "pqrs")
x, y, z = (ir.Name(n) for n in "xyz")


def N(v):
    return ir.Number(float(v))


def formula(text: str):
    spec = build(f"property P = {text}\n")
    (item,) = spec.items
    return item.body


def And(*a):
    return ir.And(tuple(a))


def Or(*a):
    return ir.Or(tuple(a))


def Cmp(op, a, b):
    return ir.RawCompare(op, a, b)


PRECEDENCE = {
    # iff is the loosest and left associative
    "p iff q implies r": ir.Iff(p, ir.Implies(q, r)),
    "p implies q iff r": ir.Iff(ir.Implies(p, q), r),
    "p iff q iff r": ir.Iff(ir.Iff(p, q), r),
    "p <-> q -> r <-> s": ir.Iff(ir.Iff(p, ir.Implies(q, r)), s),
    # implies is right associative and looser than or
    "p implies q implies r": ir.Implies(p, ir.Implies(q, r)),
    "p -> q -> r": ir.Implies(p, ir.Implies(q, r)),
    "(p -> q) -> r": ir.Implies(ir.Implies(p, q), r),
    "p or q -> r and s": ir.Implies(Or(p, q), And(r, s)),
    # or looser than and; both flatten
    "p or q and r": Or(p, And(q, r)),
    "p and q or r": Or(And(p, q), r),
    "p or q or r": Or(p, q, r),
    "p && q && r": And(p, q, r),
    "p || q && r || s": Or(p, And(q, r), s),
    # and looser than since; since right associative
    "p and q since r": And(p, ir.Since(q, r)),
    "p since q and r": And(ir.Since(p, q), r),
    "p since q since r": ir.Since(p, ir.Since(q, r)),
    "p or q since r": Or(p, ir.Since(q, r)),
    # unary binds tighter than since and the Boolean connectives
    "not p since q": ir.Since(ir.Not(p), q),
    "not p and q": And(ir.Not(p), q),
    "once p since q": ir.Since(ir.Once(p), q),
    "p since historically q": ir.Since(p, ir.Historically(q)),
    "previously p or q": Or(ir.Previously(p), q),
    "never p and q": And(ir.Historically(ir.Not(p)), q),
    "not not p": ir.Not(ir.Not(p)),
    "not once pre p": ir.Not(ir.Once(ir.Previously(p))),
    # comparisons bind tighter than unary operators
    "not x < 3": ir.Not(Cmp("<", x, N(3))),
    "once x >= y": ir.Once(Cmp(">=", x, y)),
    "x < 1 and y > 2": And(Cmp("<", x, N(1)), Cmp(">", y, N(2))),
    # chained comparisons are conjunctions of neighbours
    "75 < x < 105": And(Cmp("<", N(75), x), Cmp("<", x, N(105))),
    "0 <= x < y != 3": And(Cmp("<=", N(0), x), Cmp("<", x, y), Cmp("!=", y, N(3))),
    # arithmetic: * / tighter than + -, both left associative, unary minus tightest
    "x + y * 2 < 3": Cmp("<", ir.Arith("+", x, ir.Arith("*", y, N(2))), N(3)),
    "x - y - z > 0": Cmp(">", ir.Arith("-", ir.Arith("-", x, y), z), N(0)),
    "x / y / 2 > 0": Cmp(">", ir.Arith("/", ir.Arith("/", x, y), N(2)), N(0)),
    "x * y + z > 0": Cmp(">", ir.Arith("+", ir.Arith("*", x, y), z), N(0)),
    "(x + y) * z > 0": Cmp(">", ir.Arith("*", ir.Arith("+", x, y), z), N(0)),
    "-x * y > 0": Cmp(">", ir.Arith("*", ir.Neg(x), y), N(0)),
    "- -x > 0": Cmp(">", ir.Neg(ir.Neg(x)), N(0)),
    "x - -1 > 0": Cmp(">", ir.Arith("-", x, ir.Neg(N(1))), N(0)),
    "abs(x - y) > 1": Cmp(">", ir.Abs(ir.Arith("-", x, y)), N(1)),
    # atoms
    "at(a, 2, \"b c\")": ir.Apply("at", (ir.Ident("a"), ir.Value(2), ir.Value("b c"))),
    "true or false": Or(ir.BoolConst(True), ir.BoolConst(False)),
}


@pytest.mark.parametrize("text", list(PRECEDENCE))
def test_precedence_and_associativity(text):
    assert formula(text) == PRECEDENCE[text]


SYNONYMS = [
    ("not p", "!p"),
    ("p and q", "p && q"),
    ("p or q", "p || q"),
    ("p implies q", "p -> q"),
    ("p iff q", "p <-> q"),
    ("previously p", "pre p"),
    ("previously p", "@p"),
    ("historically p", "always p"),
    ("never p", "historically not p"),
    ("never[1:2] p", "historically[1:2] !p"),
    ("x != 1", "x!=1"),
]


@pytest.mark.parametrize("a, b", SYNONYMS)
def test_synonyms_parse_alike(a, b):
    assert formula(a) == formula(b)


def test_keywords_need_a_word_boundary():
    # 'notp', 'once_x', 'pre2' are names, not keyword + name
    assert formula("notp and once_x or pre2") == Or(And(ir.Name("notp"), ir.Name("once_x")),
                                                    ir.Name("pre2"))


def test_comments_and_whitespace_are_ignored():
    assert formula("p # a comment\n  and\tq") == And(p, q)


def test_parse_returns_a_tree():
    tree = parse("def d = p\nproperty P = d\n")
    assert isinstance(tree, Tree)
    assert [c.data for c in tree.children] == ["definition", "property"]


# ---------------------------------------------------------------- syntax errors


SYNTAX_ERRORS = {
    "eof_after_operator": "property P = p and\n",
    "juxtaposed_names": "property P = p q\n",
    "unexpected_character": "property P = p $ q\n",
    "missing_equals": "property P p\n",
    "unclosed_paren": "property P = (p and (q or r)\nproperty Q = p\n",
    "stray_close_paren": "property P = p and q)\n",
    "unclosed_bracket": "property P = once[1:2 p\n",
    "unterminated_string": "property P = at(\"abc)\n",
    "empty_arguments": "property P = at()\n",
    "unit_without_number": "property P = once[s:2s] p\n",
    "eof_in_definition": "def d =\n",
    "tab_alignment": "property P =\tp and\t)\n",
}


@pytest.mark.parametrize("name", list(SYNTAX_ERRORS))
def test_syntax_error_golden(name, golden):
    with pytest.raises(SpecError) as e:
        build(SYNTAX_ERRORS[name], f"{name}.rv")
    golden(f"parser_{name}", e.value.format())


def test_expected_is_said_in_words():
    with pytest.raises(SpecError) as e:
        build("property P = p and\n")
    assert "expected a formula or expression" in e.value.message
    assert "NAME" not in e.value.message and "LPAR" not in e.value.message


def test_closing_bracket_is_not_expected_when_none_is_open():
    with pytest.raises(SpecError) as e:
        build("property P = p q\n")
    assert "')'" not in e.value.message
    with pytest.raises(SpecError) as e:
        build("property P = (p q\n")
    assert "')'" in e.value.message


@pytest.mark.parametrize("text, line, col", [
    ("property P = p and\n", 1, 19),
    ("\n\nproperty P = (p\n\n", 3, 16),
    ("property P = p\nproperty Q = q $\n", 2, 16),
])
def test_error_positions(text, line, col):
    with pytest.raises(SpecError) as e:
        build(text, "f.rv")
    assert (e.value.file, e.value.line, e.value.column) == ("f.rv", line, col)
