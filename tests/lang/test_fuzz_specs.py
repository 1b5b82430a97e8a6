"""A seeded fuzz of the compiler over the suite's specs: mutations of
specs/*.rv (characters and tokens deleted, duplicated, swapped, replaced) and
generated garbage. Whatever the input, the compiler either produces a module
that imports, or raises a SpecError placed at a line and column, in bounded
time: never another exception (the CLI's exit 3). What compiles is linted too.

The default profile runs CASES inputs; the deep profile (``pytest -m deep``)
runs DEEP_CASES with other seeds.
"""

from __future__ import annotations

import random
import re
import time
from pathlib import Path

import pytest

from rvspec.codegen.compile import compile_source, load_source
from rvspec.errors import SpecError
from rvspec.lang.lint import lint_text

SPECS = sorted((Path(__file__).resolve().parents[2] / "specs").glob("*.rv"))
CASES, DEEP_CASES = 60, 2000
PIECES = ["(", ")", "{", "}", "[", "]", ",", ";", "|", "*", "+", "?", "->", "<->", "!", "@",
          "not ", "once ", "since ", "forall X. ", "exists Y in {a}. ", "[1:2]", "[0.5s:]",
          " and ", " or ", "=", "==", "<", "1e999", "0", "/ 0", '"\\q"', '"\\u12"', "\x00",
          "ü", "\t", "\n", "#", "def ", "property ", "mission ", "domain ", "goal ", "input ",
          "event ", ": number", ": bool", "(region)", "X", "inside", "visit(", "9" * 30]


def mutate(rng: random.Random, text: str) -> str:
    tokens = re.findall(r"\w+|\s+|.", text)
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(tokens))
        op = rng.randrange(5)
        if op == 0:
            del tokens[i]
        elif op == 1:
            tokens.insert(i, tokens[rng.randrange(len(tokens))])
        elif op == 2:
            j = rng.randrange(len(tokens))
            tokens[i], tokens[j] = tokens[j], tokens[i]
        elif op == 3:
            tokens[i] = rng.choice(PIECES)
        else:
            tokens.insert(i, rng.choice(PIECES) * rng.choice((1, 2, 50)))
    return "".join(tokens)


def garbage(rng: random.Random) -> str:
    return "".join(rng.choice(PIECES + ["p", " ", "q(a)", "x > 1"]) for _ in range(rng.randint(1, 40)))


def inputs(seed: int, n: int):
    rng = random.Random(seed)
    texts = [p.read_text(encoding="utf-8") for p in SPECS]
    for k in range(n):
        yield k, (mutate(rng, rng.choice(texts)) if k % 4 else garbage(rng))


def run_one(text: str) -> None:
    start = time.perf_counter()
    try:
        load_source(compile_source(text, "fuzz.rv"))
        lint_text(text, "fuzz.rv")  # what compiles, lint decides or notes
    except SpecError as e:
        assert e.line is not None and e.column is not None, (text, e.format())
        assert e.format().startswith(f"fuzz.rv:{e.line}:{e.column}: error: ")
    assert time.perf_counter() - start < 20, text


def test_fuzz_specs():
    for _k, text in inputs(13, CASES):
        run_one(text)


@pytest.mark.deep
def test_fuzz_specs_deep():
    for seed in (1, 2, 3, 4):
        for _k, text in inputs(seed, DEEP_CASES // 4):
            run_one(text)
