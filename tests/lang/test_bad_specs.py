"""Every spec-side row of issue 13: a located error (exit 2), or a module that
compiles and imports, in bounded time. Goldens hold the first line of each
error (``file:line:col: error: message``); the spec lines themselves can be
thousands of characters long."""

from __future__ import annotations

import time

import pytest
from click.testing import CliRunner

from rvspec.cli import main
from rvspec.codegen.compile import compile_source, load_source
from rvspec.errors import SpecError


def chain(op: str, n: int, item="p{}") -> str:
    return f" {op} ".join(item.format(i) for i in range(n))


BAD = {
    "not_800": "property P = " + "not " * 800 + "p",
    "bang_10k": "property P = " + "!" * 10000 + "p",
    "once_10k": "property P = " + "once " * 10000 + "p",
    "minus_10k": "property P = " + "-" * 10000 + "x > 0",
    "at_5k": "property P = " + "@" * 5000 + "p",
    "abs_300": "property P = " + "abs(" * 300 + "x" + ")" * 300 + " > 0",
    "since_5k": "property P = " + chain("since", 5000),
    "implies_5k": "property P = " + chain("->", 5000),
    "plus_5k": "property P = " + chain("+", 5000, "x{}") + " > 0",
    "definition_chain_300": "\n".join(["def d0 = p"] + [f"def d{i} = d{i - 1}"
                                                        for i in range(1, 300)])
                            + "\nproperty P = d299",
    "postfix_star_5k": "mission M = p" + "*" * 5000,
    "alternatives_500_starred": "mission M = (" + chain("|", 500, "inside(L{})") + ")*",
    "escape_x": 'property P = visit("\\x")',
    "escape_named": 'property P = visit("\\N{no such name}")',
    "escape_beyond_unicode": 'property P = visit("\\U00110000")',
    "integer_5000_digits": "property P = visit(" + "9" * 5000 + ")",
    "division_by_zero": "property P = x > 1 / 0",
    "goal_never_read": "goal insde\ndef reach(L) = (outside(L))*; inside(L)\nmission M = reach(A)",
    "goal_reserved_word": "goal not\nmission M = inside(A)",
    "argument_reserved_word": "property P = visit(since)",
}
# The issue's sizes of the three slowest to parse (seconds each): deep profile.
DEEP_BAD = {
    "abs_3k": "property P = " + "abs(" * 3000 + "x" + ")" * 3000 + " > 0",
    "definition_chain_3k": "\n".join(["def d0 = p"] + [f"def d{i} = d{i - 1}"
                                                       for i in range(1, 3000)])
                           + "\nproperty P = d2999",
    "alternatives_3k_starred": "mission M = (" + chain("|", 3000, "inside(L{})") + ")*",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_spec_is_a_located_error(name, golden, tmp_path):
    check_bad_spec(name, BAD[name], golden, tmp_path)


@pytest.mark.deep
@pytest.mark.parametrize("name", sorted(DEEP_BAD))
def test_bad_spec_at_the_issues_size(name, golden, tmp_path):
    check_bad_spec(name, DEEP_BAD[name], golden, tmp_path)


def check_bad_spec(name, text, golden, tmp_path):
    spec = tmp_path / f"{name}.rv"
    spec.write_text(text + "\n", encoding="utf-8")
    start = time.perf_counter()
    result = CliRunner().invoke(main, ["compile", str(spec), "-o", str(tmp_path)])
    elapsed = time.perf_counter() - start
    assert result.exit_code == 2, result.output
    first = result.output.splitlines()[0].replace(str(tmp_path) + "/", "")
    assert first.startswith(f"{name}.rv:") and ": error: " in first
    golden(f"bad_spec_{name}", first)
    # the offending line is shown around its column, however long it is
    assert all(len(line) < 180 for line in result.output.splitlines()[1:])
    assert elapsed < 20


def test_non_utf8_spec_is_located(tmp_path, golden):
    spec = tmp_path / "latin1.rv"
    spec.write_bytes("property P = p\nproperty Q = visit(\"Zürich\")\n".encode("latin-1"))
    result = CliRunner().invoke(main, ["compile", str(spec), "-o", str(tmp_path)])
    assert result.exit_code == 2
    golden("bad_spec_non_utf8", result.output.replace(str(tmp_path) + "/", "").rstrip("\n"))


def test_strings_keep_their_text_exactly():
    source = compile_source('property P = never visit("Zürich\\t") and visit("\\u00e9\\x41\\101")')
    module = load_source(source)
    assert module.PREDICATE_VALUES == {"visit": ("Zürich\t", "éAA")}
    assert module.Monitor().step({"visit": {"Zürich\t"}}) == {"P": False}


def test_two_specs_with_one_module_name(tmp_path):
    for name in ("a-b.rv", "a_b.rv"):
        (tmp_path / name).write_text("property P = p\n")
    result = CliRunner().invoke(main, ["compile", str(tmp_path / "a-b.rv"),
                                       str(tmp_path / "a_b.rv"), "-o", str(tmp_path / "gen")])
    assert result.exit_code == 2
    assert "would both be compiled to" in result.output and "a_b_monitor.py" in result.output
    assert not (tmp_path / "gen").exists()  # nothing written


def long_specs(n_and: int, n_or: int, n_cmp: int, n_domain: int) -> dict[str, str]:
    return {
        "and": "property P = " + chain("and", n_and),
        "or": "property P = " + chain("or", n_or),
        "comparisons": "property P = " + chain("<", n_cmp, "x{}"),
        "domain": "domain D = {" + ", ".join(f"v{i}" for i in range(n_domain)) + "}\n"
                  "property P = forall X in D. p(X)",
    }


def check_long_spec_compiles_and_runs(text: str):
    start = time.perf_counter()
    module = load_source(compile_source(text + "\n"))
    mon = module.Monitor()
    names = module.BOOLEAN_SIGNALS + module.NUMERIC_SIGNALS
    state = {n: (True if n in module.BOOLEAN_SIGNALS else float(i))
             for i, n in enumerate(sorted(names, key=lambda s: int(s[1:])))}
    state["p"] = {f"v{i}" for i in range(20000)}
    verdict = mon.step(state)["P"]
    assert verdict is True  # all true, increasing, every domain value present
    return time.perf_counter() - start


@pytest.mark.parametrize("kind", ["and", "or"])
def test_long_flat_specs_compile_and_import(kind):
    # Sizes past where the generated module used to fail to import (numpy's
    # '&' chains); the issue's full sizes are in the deep profile.
    elapsed = check_long_spec_compiles_and_runs(long_specs(1100, 1100, 0, 0)[kind])
    assert elapsed < 20


@pytest.mark.deep
@pytest.mark.parametrize("kind", ["and", "or", "comparisons", "domain"])
def test_long_flat_specs_at_the_issues_sizes(kind):
    elapsed = check_long_spec_compiles_and_runs(long_specs(3000, 5000, 3000, 10000)[kind])
    assert elapsed < 20


def test_nesting_limit_is_not_hit_by_reasonable_specs():
    text = "property P = " + "not " * 150 + "p\nproperty Q = " + chain("+", 150, "x{}") + " > 0"
    load_source(compile_source(text))
    with pytest.raises(SpecError, match="nested more than 200 levels"):
        compile_source("property P = " + "once " * 201 + "p")
