"""``rvspec lint``: findings with their places, and the exploration that
decides properties, checked against the reference semantics by brute force."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from strategies import bool_atoms, formula_text

from rvspec.cli import main
from rvspec.codegen.compile import analyse
from rvspec.lang import lint
from rvspec.lang.passes import desugar
from rvspec.semantics import reference

SPECS = Path(__file__).resolve().parents[2] / "specs"


def findings(text: str) -> list[str]:
    found, _ = lint.lint_text(text, "t.rv")
    return [f.format() for f in found]


@pytest.mark.parametrize("text, expected", [
    # the paper's printed SP: `once` includes the present step
    ("property SP = forall X. visit(X) -> not once visit(X)\n",
     "t.rv:1:25: warning: property SP fails at every step where its antecedent 'visit(X)' "
     "holds: it can hold only on traces where the antecedent never does"),
    ("property U = p and not p\n", "t.rv:1:10: warning: property U can never hold: every "
     "trace violates it at its first step"),
    ("property Q = previously p and not once p\n", "t.rv:1:10: warning: property Q can never "
     "hold: every trace violates it at its first step"),
    ("property V = historically[0:3] p -> once p\n", "t.rv:1:10: warning: property V holds on "
     "every trace: it checks nothing"),
    ("property W = once[2:] p -> once p\n", "t.rv:1:10: warning: property W holds on every "
     "trace: it checks nothing"),
    ("property A = (x > 5 and x < 3) -> x > 1\n", "t.rv:1:15: warning: property A: its "
     "antecedent 'x > 5 and x < 3' can never hold, so the property holds vacuously"),
    ("property N = forall X in {a, b}. close(X) -> not once[0:2] close(X)\nproperty M = close(a)\n",
     "t.rv:1:34: warning: property N fails at every step where its antecedent 'close(X)' "
     "holds: it can hold only on traces where the antecedent never does"),
])
def test_property_findings(text, expected):
    assert expected in findings(text)


@pytest.mark.parametrize("text", [
    "property SP = forall X. visit(X) -> not previously once visit(X)\n",
    "property R = p since[1:3] q\nproperty S = p -> q\nproperty T = q -> p\n",
    "property H = (x > 3 and x < 5) -> previously p\nproperty I = p\n",
])
def test_sensible_properties_give_no_property_finding(text):
    assert not [f for f in findings(text) if "property" in f]


def test_name_findings():
    text = ("property OWE = inside(eastway) -> once inside(eastway)\n"
            "property Z = inside(eastwya) or inside(D6A) or inside(D6a) or inside(D6A)\n")
    out = findings(text)
    assert "t.rv:2:21: warning: constant 'eastwya' is close to 'eastway' (used 2 times): " \
           "a typo?" in out
    assert "t.rv:2:55: warning: constant 'D6a' is close to 'D6A' (used 2 times): a typo?" in out
    # one-letter and two-letter constants, and declared values, are not compared
    assert findings("property P = inside(A) or inside(B) or inside(R1) or inside(R2)\n") == []
    out = findings("property CA = never dangerously_clsoe(obstacles)\n")
    assert out == ["t.rv:1:21: warning: input 'dangerously_clsoe' is read only once: a typo? "
                   "(declare the spec's inputs, e.g. 'input x: number', to have every name "
                   "checked)"]


def test_undecided_properties_are_noted_not_reported():
    found, notes = lint.lint_text("input p: bool, x: number\nproperty T = once[1s:2s] p\n"
                                  "property A = abs(x - 1) > 2 -> p\n", "t.rv")
    assert found == []
    assert notes == ["t.rv:2:10: note: T: not decided: a time interval (the trace's clock is "
                     "not explored)", "t.rv:3:10: note: A: not decided: a comparison with "
                     "arithmetic or between two signals"]


def test_cli_exit_status_and_the_suite_is_clean(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["lint", *(str(p) for p in sorted(SPECS.glob("*.rv")))])
    assert result.exit_code == 0 and result.output == ""
    sp = tmp_path / "sp.rv"
    sp.write_text("property SP = forall X. visit(X) -> not once visit(X)\n")
    result = runner.invoke(main, ["lint", str(sp)])
    assert result.exit_code == 1 and result.output.startswith(f"{sp}:1:25: warning: ")
    bad = tmp_path / "bad.rv"
    bad.write_text("goal insde\nmission M = inside(A)\n")
    result = runner.invoke(main, ["lint", str(bad)])
    assert result.exit_code == 2 and "did you mean 'inside'?" in result.output


# ------------------------------------------------------------------ the exploration


SIGNALS = ("p", "q")


def brute_force(formula, length: int) -> tuple[bool, bool]:
    """Whether some trace of at most ``length`` steps over p, q makes the
    formula true (false) at some step, by the reference semantics."""
    ever_true = ever_false = False
    for n in range(1, length + 1):
        for trace in itertools.product(
                [{"p": a, "q": b} for a in (False, True) for b in (False, True)], repeat=n):
            last = reference.evaluate(formula, list(trace))[-1]
            ever_true |= last
            ever_false |= not last
            if ever_true and ever_false:
                return True, True
    return ever_true, ever_false


@settings(max_examples=20)
@given(formula_text(bool_atoms(SIGNALS), seconds=False, max_leaves=4))
def test_exploration_agrees_with_the_reference(text):
    """What some trace of up to 5 steps shows (a step where the formula is
    true, one where it is false), the exploration finds; without step windows
    (whose states take longer to reach) the two agree exactly."""
    formula = analyse(f"property P = {text}\n", "t.rv").properties[0].formula
    formula = desugar.fold_constants(formula)
    got = lint._explore([formula])
    got = (got[0][0], got[1][0])
    expected = brute_force(formula, 5)
    assert got[0] >= expected[0] and got[1] >= expected[1], text
    if "[" not in text:
        assert got == expected, text
