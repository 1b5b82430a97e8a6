"""Generated mission monitors: against Python's re, against the reference, and
the paper's four missions along region traces."""

from __future__ import annotations

import json
import pickle
import re
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import example, given, settings
from hypothesis import strategies as st
from regex_cases import SYMBOLS, Viability, leaf_count, re_pattern, regex_trees, spec_text

from rvspec.cli import main
from rvspec.codegen.compile import analyse, compile_source, load_spec, load_spec_text
from rvspec.errors import SpecError
from rvspec.semantics import regex_reference

ROOT = Path(__file__).resolve().parents[2]
MISSIONS_SPEC = ROOT / "specs" / "missions.rv"
DATA = Path(__file__).resolve().parents[1] / "data"


def mission_module(text: str, prelude: str = ""):
    return load_spec_text(f"{prelude}mission M = {text}\n", "t.rv")


def run(module, trace, mission="M"):
    mon = module.Monitor()
    return mon.goals(mission), [mon.step(state)[mission] for state in trace]


# ------------------------------------------------------------ against Python's re

NESTED = [("star", ("opt", ("atom", 0))),
          ("plus", ("seq", ("star", ("seq", ("atom", 0), ("star", ("atom", 1)))), ("atom", 2))),
          ("star", ("seq", ("opt", ("atom", 0)), ("opt", ("atom", 1)))),
          ("seq", ("opt", ("atom", 0)), ("plus", ("alt", ("atom", 1), ("star", ("atom", 0)))))]


@settings(max_examples=120, deadline=None)
@given(regex_trees(3), st.text(SYMBOLS, max_size=8))
@example(("opt", ("atom", 0)), "aa")
@example(NESTED[0], "aaba")
@example(NESTED[1], "abbcaac")
@example(NESTED[2], "abbaab")
@example(NESTED[3], "abaab")
def test_signals_against_python_re(tree, word):
    """Boolean signals a/b/c, exactly one true per step: matched on every
    prefix as re.fullmatch, alive iff the prefix can still be completed."""
    module = mission_module(spec_text(tree, list(SYMBOLS)))
    pattern = re.compile(re_pattern(tree))
    viable = Viability(pattern.pattern, leaf_count(tree))
    trace = [{x: x == ch for x in SYMBOLS} for ch in word]
    goals, statuses = run(module, trace)
    assert goals == frozenset()
    for i, status in enumerate(statuses):
        prefix = word[:i + 1]
        assert status.matched == bool(pattern.fullmatch(prefix)), prefix
        assert status.alive == viable(prefix), prefix
        assert status.goals == frozenset()


@settings(max_examples=120, deadline=None)
@given(regex_trees(3), st.text(SYMBOLS, max_size=8))
@example(NESTED[1], "abbcab")
@example(NESTED[3], "bab")
def test_goals_against_python_re(tree, word):
    """Goal predicates at(a)/at(b)/at(c): the goals are the symbols after
    which the prefix can still be completed."""
    module = mission_module(spec_text(tree, [f"at({x})" for x in SYMBOLS]), "goal at\n")
    pattern = re.compile(re_pattern(tree))
    viable = Viability(pattern.pattern, leaf_count(tree))
    goals, statuses = run(module, [{"at": frozenset(ch)} for ch in word])
    assert goals == viable.next_symbols("")
    for i, status in enumerate(statuses):
        prefix = word[:i + 1]
        assert status.matched == bool(pattern.fullmatch(prefix)), prefix
        assert status.goals == (viable.next_symbols(prefix) if viable(prefix) else frozenset())


# ------------------------------------------------------------ against the reference

ATOMS = ["a", "b", "a and not b", "once a", "previously b", "at(p)", "at(q)",
         "at(r) and not a", "b since at(p)", "true"]
STATES = st.fixed_dictionaries({"a": st.booleans(), "b": st.booleans(),
                                "at": st.frozensets(st.sampled_from("pqr"))})


@settings(max_examples=200, deadline=None)
@given(regex_trees(len(ATOMS), max_leaves=8), st.lists(STATES, max_size=8), st.integers(0, 8))
@example(("plus", ("seq", ("atom", 5), ("opt", ("atom", 6)))), [{"a": False, "b": False,
         "at": frozenset("pq")}] * 4, 2)
def test_overlapping_atoms_against_the_reference(tree, trace, cut):
    """Several atoms true at once, past operators in atoms, properties in the
    same module: every status field equals the reference's; a copy taken at
    ``cut`` goes on exactly like the original; reset starts over."""
    body = spec_text(tree, ATOMS)
    # A goal predicate must be read (a 'goal' naming nothing is a typo).
    goal = "goal at\n" if "at(" in body else ""
    text = f"{goal}property P = once b\nmission M = {body}\n"
    spec = analyse(text, "t.rv")
    initial, expected = regex_reference.statuses(spec.missions[0].regex, trace,
                                                 spec.goal_predicates)
    module = load_spec_text(text, "t.rv")
    mon = module.Monitor()
    assert mon.goals("M") == initial.goals
    got, copies = [], []
    for i, state in enumerate(trace):
        if i == cut:
            copies.append(mon.copy())
        got.append(mon.step(state)["M"])
    assert [tuple(s) for s in got] == [(e.matched, e.alive, e.goals, e.rounds)
                                       for e in expected]
    if copies:
        assert [copies[0].step(s)["M"] for s in trace[cut:]] == got[cut:]
    mon.reset()
    assert mon.goals("M") == initial.goals
    assert [mon.step(s)["M"] for s in trace] == got


@pytest.mark.parametrize("text, word, rounds", [
    ("(a; b)*", "ababa", [0, 1, 1, 2, 2]),
    ("(a; b)+", "abab", [0, 1, 1, 2]),
    ("c; (a; b)*", "cabab", [0, 0, 1, 1, 2]),
    ("(a; b?)*", "aabab", [1, 2, 2, 3, 3]),
    ("((a; b)*)*", "abab", [0, 1, 1, 2]),
    ("(a; b)*; c", "ababc", [0, 0, 0, 0, 0]),
    ("(a; b)*", "abb", [0, 1, 0]),
])
def test_rounds_by_hand(text, word, rounds):
    module = mission_module(text)
    _, statuses = run(module, [{x: x == ch for x in SYMBOLS} for ch in word])
    assert [s.rounds for s in statuses] == rounds


# ------------------------------------------------------------ the paper's missions

REGIONS = "ABCD"


def region(inside: str | None) -> dict:
    """A step of a region trace: inside one location (or none), outside the rest."""
    return {"inside": [inside] if inside else [],
            "outside": [r for r in REGIONS if r != inside]}


@pytest.fixture(scope="module")
def missions():
    return load_spec(MISSIONS_SPEC)


def goal_sequence(module, mission, places):
    mon = module.Monitor()
    out = [("start", "".join(sorted(mon.goals(mission))))]
    for place in places:
        s = mon.step(region(place))[mission]
        assert s.alive
        out.append((place or "-", "".join(sorted(s.goals)), s.matched, s.rounds))
    return out


# Each row: where the robot is ("-" for none of A-D, e.g. the corridor or R4),
# the goals after that step, matched, rounds. Note that an alternative not
# taken stays pending: after C then B, M1's run through reach(D) is still
# alive (the robot has been outside D all along), so D stays a goal until D is
# visited, and a visit to D later completes that pending round.

def test_m1_from_r4(missions):
    assert goal_sequence(missions, "M1", [None, "C", None, "B", None, "A", None, "C",
                                          None, "D", None, "A"]) == [
        ("start", "C"),
        ("-", "C", False, 0),
        ("C", "BD", False, 0),
        ("-", "BD", False, 0),
        ("B", "AD", False, 0),
        ("-", "AD", False, 0),
        ("A", "CD", True, 1),
        ("-", "CD", False, 1),
        ("C", "BD", False, 1),
        ("-", "BD", False, 1),
        ("D", "AB", False, 1),
        ("-", "AB", False, 1),
        ("A", "BC", True, 2),
    ]


def test_m1_pending_alternative_completes_a_round(missions):
    # C, B, then D instead of A: the D alternative of the first round.
    assert goal_sequence(missions, "M1", ["C", None, "B", "D", "A"]) == [
        ("start", "C"),
        ("C", "BD", False, 0),
        ("-", "BD", False, 0),
        ("B", "AD", False, 0),
        ("D", "A", False, 0),
        ("A", "C", True, 1),
    ]


def test_m2_from_r4(missions):
    assert goal_sequence(missions, "M2", [None, "A", "A", None, "B", None, "C", None,
                                          "A"]) == [
        ("start", "A"),
        ("-", "A", False, 0),
        ("A", "B", False, 0),
        ("A", "B", False, 0),
        ("-", "B", False, 0),
        ("B", "C", False, 0),
        ("-", "C", False, 0),
        ("C", "A", True, 1),
        ("-", "A", False, 1),
        ("A", "B", False, 1),
    ]


def test_m3_from_r4(missions):
    assert goal_sequence(missions, "M3", [None, "A", None, "D", "B", None, "C", "D",
                                          "B", "C"]) == [
        ("start", "A"),
        ("-", "A", False, 0),
        ("A", "D", True, 0),
        ("-", "D", False, 0),
        ("D", "B", False, 0),
        ("B", "C", False, 0),
        ("-", "C", False, 0),
        ("C", "D", True, 1),
        ("D", "B", False, 1),
        ("B", "C", False, 1),
        ("C", "D", True, 2),
    ]


def test_m4_from_r4(missions):
    assert goal_sequence(missions, "M4", [None, "A", None, "B", None, "C", None, "A",
                                          "B", "D", "A"]) == [
        ("start", "A"),
        ("-", "A", False, 0),
        ("A", "B", False, 0),
        ("-", "B", False, 0),
        ("B", "CD", False, 0),
        ("-", "CD", False, 0),
        ("C", "AD", True, 1),
        ("-", "AD", False, 1),
        ("A", "BD", False, 1),
        ("B", "CD", False, 1),
        ("D", "AC", True, 2),
        ("A", "BC", False, 2),
    ]


def test_a_mission_dies_when_the_order_is_broken():
    module = load_spec_text("goal inside\ndef reach(L) = (outside(L))*; inside(L)\n"
                            "mission M = reach(A); inside(A); reach(B)\n", "t.rv")
    goals, statuses = run(module, [region(None), region("A"), region(None), region("B")])
    assert goals == {"A"}
    assert [(s.alive, s.goals) for s in statuses] == [
        (True, {"A"}), (True, {"A"}), (False, frozenset()), (False, frozenset())]


@pytest.mark.parametrize("name, mission", [("paper_m3.rv", "mission3"),
                                           ("paper_m4.rv", "mission4")])
def test_paper_texts_of_m3_and_m4_are_rejected(name, mission):
    path = DATA / name
    text = path.read_text()
    with pytest.raises(SpecError) as info:
        load_spec(path)
    e = info.value
    opening = text.splitlines()[e.line - 1] if e.line else ""
    line_of_mission = next(i for i, s in enumerate(text.splitlines(), 1)
                           if s.startswith(f"mission {mission}"))
    col = text.splitlines()[line_of_mission - 1].index("(") + 1
    # Where the parser noticed, at or after the end of that mission, and the
    # parenthesis left open.
    assert e.file == str(path) and e.line >= line_of_mission, opening
    assert "missing ')'" in e.message
    assert f"line {line_of_mission}, column {col}" in e.message
    assert e.format().startswith(f"{path}:{e.line}:{e.column}: error: ")


# ------------------------------------------------------------ the check command


def test_check_prints_matched_death_and_goals(tmp_path):
    trace = tmp_path / "regions.jsonl"
    trace.write_text("".join(json.dumps(region(x)) + "\n"
                             for x in [None, "C", None, "B", None, "A"]))
    result = CliRunner().invoke(main, ["check", str(MISSIONS_SPEC), "--trace", str(trace),
                                       "--goals"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[0] == f"{trace}: 6 steps"
    assert lines[1].startswith("  M1: matched, 1 round  (")
    assert lines[2] == "    goals: {C}@0 -> {B,D}@2 -> {A,D}@4 -> {C,D}@6"
    assert lines[3].startswith("  M2: alive, not matched, 0 rounds")
    assert lines[4] == "    goals: {A}@0 -> {B}@6"

    spec = tmp_path / "order.rv"
    spec.write_text("goal inside\nmission Order = inside(A); inside(B)\n")
    result = CliRunner().invoke(main, ["check", str(spec), "--trace", str(trace), "--goals",
                                       "--format", "json"])
    assert result.exit_code == 1, result.output
    report = json.loads(result.output)
    [m] = report["missions"]
    assert (m["mission"], m["matched"], m["alive"], m["died_step"], m["died_line"]) == (
        "Order", False, False, 0, 1)
    assert m["goals"] == [{"step": 0, "goals": ["A"]}, {"step": 1, "goals": []}]


# ------------------------------------------------------------ the module's API


def test_status_objects(missions):
    mon = missions.Monitor()
    s = mon.step(region("A"))["M2"]
    assert isinstance(s, missions.MissionStatus)
    assert (s.matched, s.alive, s.goals, s.rounds) == (False, True, frozenset("B"), 0)
    assert s == missions.MissionStatus(False, True, frozenset("B"), 0)
    assert repr(s) == "MissionStatus(matched=False, alive=True, goals=frozenset({'B'}), rounds=0)"
    with pytest.raises(AttributeError):
        s.matched = True
    assert pickle.loads(pickle.dumps(s)) == s
    assert missions.MISSIONS == ("M1", "M2", "M3", "M4")


def test_one_status_class_for_every_mission(missions):
    source = compile_source(MISSIONS_SPEC.read_text(), str(MISSIONS_SPEC))
    assert source.count("MissionStatus = ") == 1
    assert source.count("def goals(") == 1
    statuses = missions.Monitor().step(region(None))
    assert {type(statuses[m]) for m in missions.MISSIONS} == {missions.MissionStatus}


def test_goals_follow_the_monitor_and_its_copies(missions):
    mon = missions.Monitor()
    mon.step(region("C"))
    twin = mon.copy()
    assert mon.goals("M1") == twin.goals("M1") == {"B", "D"}
    twin.step(region("B"))
    assert twin.goals("M1") == {"A", "D"}
    assert mon.goals("M1") == {"B", "D"}
    mon.reset()
    assert mon.goals("M1") == {"C"}
    with pytest.raises(KeyError, match="no mission named 'M9'"):
        mon.goals("M9")


def test_spec_constants_reach_the_code_only_as_literals():
    goal = "x'); raise SystemExit('\"\\n"
    quoted = '"' + goal.replace("\\", "\\\\").replace('"', '\\"') + '"'
    module = load_spec_text(f"goal inside\nmission M = (inside({quoted}); inside(B))*\n", "t.rv")
    mon = module.Monitor()
    assert mon.goals("M") == {goal}
    assert mon.step({"inside": {goal}})["M"].goals == {"B"}
    assert mon.step({"inside": {"B"}})["M"].goals == {goal}


def test_mission_code_is_straight_line(missions):
    source = compile_source(MISSIONS_SPEC.read_text(), str(MISSIONS_SPEC))
    step = source[source.index("    def step("):source.index("    def run(")]
    mission_part = step[step.index("# mission M1 ("):]
    assert not re.search(r"\b(for|while)\b", mission_part)
    assert "follow" not in mission_part


# ------------------------------------------------------------ the automaton as plain data


def _goals_from_state(data, state):
    """The goals the trace can enter next, computed from the plain data alone."""
    nxt = (data["first"] if not state.started
           else frozenset().union(*(data["follow"][p] for p in state.active)))
    return frozenset(data["goals"][p] for p in nxt if data["goals"][p] is not None)


def _rounds_from_state(data, state):
    rep = data["repetition"]
    if rep is None:
        return 0
    return max((c + (p in rep["last"]) for p, c in state.counts), default=0)


@settings(max_examples=60, deadline=None)
@given(regex_trees(len(ATOMS), max_leaves=8), st.lists(STATES, max_size=8))
def test_automaton_data_and_state_against_glushkov_and_the_monitor(tree, trace):
    """MISSION_AUTOMATA is glushkov.automaton's analysis; mission_state after
    every step gives back, through that data alone, the monitor's own goals,
    matched, alive and rounds."""
    from rvspec.codegen.missions import formula_text, goal_of
    from rvspec.semantics import glushkov

    body = spec_text(tree, ATOMS)
    text = ("goal at\n" if "at(" in body else "") + f"mission M = {body}\n"
    spec = analyse(text, "t.rv")
    a = glushkov.automaton(spec.missions[0].regex)
    module = load_spec_text(text, "t.rv")
    data = module.MISSION_AUTOMATA["M"]
    assert data["positions"] == len(a.atoms)
    assert data["goals"] == tuple(goal_of(f, spec.goal_predicates) for f in a.atoms)
    assert data["atoms"] == tuple(formula_text(f) for f in a.atoms)
    assert (data["nullable"], data["first"], data["last"], data["follow"]) == (
        a.nullable, a.first, a.last, a.follow)
    if a.repetition is None:
        assert data["repetition"] is None
    else:
        rep = data["repetition"]
        assert (rep["positions"], rep["first"], rep["last"]) == (
            a.repetition.positions, a.repetition.first, a.repetition.last)
        assert set(rep["back_edges"]) == {(q, p) for q in a.repetition.last
                                          for p in a.repetition.first if p in a.follow[q]}
    mon = module.Monitor()
    state = mon.mission_state("M")
    assert state == (False, frozenset(), ())
    assert _goals_from_state(data, state) == mon.goals("M")
    for step in trace:
        status = mon.step(step)["M"]
        state = mon.mission_state("M")
        assert isinstance(state, module.MissionState)
        assert state.started
        assert _goals_from_state(data, state) == status.goals == mon.goals("M")
        assert bool(state.active & data["last"]) == status.matched
        assert bool(state.active) == status.alive
        assert _rounds_from_state(data, state) == status.rounds
        assert {p for p, _ in state.counts} == state.active & (
            data["repetition"]["positions"] if data["repetition"] else frozenset())


def test_automaton_data_of_m1_by_hand(missions):
    data = missions.MISSION_AUTOMATA["M1"]
    assert data["atoms"][:2] == ("outside(C)", "inside(C)")
    assert data["goals"] == (None, "C", None, "B", None, "D", None, "A")
    assert data["repetition"]["back_edges"] == ((7, 0), (7, 1))
    mon = missions.Monitor()
    mon.step(region("C"))
    assert mon.mission_state("M1") == (True, frozenset({1}), ((1, 0),))
    with pytest.raises(KeyError, match="no mission named 'M9'"):
        mon.mission_state("M9")


def test_formula_text_reads_back_as_the_same_formula():
    from rvspec.codegen.missions import formula_text

    atoms = ['a and not (b or c)', 'x + 2 * y > -3', 'once[0:10] a', 'b since[1:] a',
             'historically[0.5s:2s] (a -> b)', 'at("two words") <-> at(p)', 'previously at(3)',
             'abs(x - 1) <= y / 2', 'exists X in {p, q}. at(X)']
    for text in atoms:
        goal = "goal at\n" if "at(" in text else ""
        spec = analyse(f"{goal}mission M = {text}\n", "t.rv")
        [f] = [r.formula for r in [spec.missions[0].regex]]
        again = analyse(f"{goal}mission M = {formula_text(f)}\n", "t.rv")
        assert again.missions[0].regex.formula == f, (text, formula_text(f))
