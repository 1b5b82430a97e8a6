"""The mission planner: plans on hand-made maps whose optimum is known, and against brute
force over goal orders, realised step by step on the generated mission monitor."""

from __future__ import annotations

import itertools
import math
import random
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from hypothesis import event, given, settings
from hypothesis import strategies as st
from regex_cases import regex_trees, spec_text

from rvspec.codegen.compile import load_spec_text
from rvspec.nav.mission.layer import MissionLayer, NearestChooser, make_leg_times
from rvspec.nav.mission.planner import HYSTERESIS, LegTimes, PlanChooser
from rvspec.nav.model.scenario import GraphSpec, ScenarioError, load_scenario
from rvspec.nav.monitors import MissionMonitor, RouteMonitor
from rvspec.nav.route.routes import RoutePlanner
from rvspec.nav.sim.simulate import Simulation

PRELUDE = "goal inside\ndef reach(L) = (outside(L))*; inside(L)\n"


def missions(text: str):
    return load_spec_text(f"{PRELUDE}mission M = {text}\n", "t.rv")


class Walker:
    """Steps a mission monitor as a robot would: travel (outside every location), then one
    step inside the goal (a second step inside it when it is the same location again)."""

    def __init__(self, module, locations, here, travel_steps=8):
        self.monitor = module.Monitor()
        self.locations = tuple(locations)
        self.here = here
        self.travel_steps = travel_steps
        self.status = None  # of the last step; None before the first

    def copy(self):
        twin = Walker.__new__(Walker)
        twin.__dict__.update(self.__dict__)
        twin.monitor = self.monitor.copy()
        return twin

    def step(self, inside=None):
        return self.monitor.step(_observation(self.locations, inside))["M"]

    def go(self, goal, cost=None):
        """Travel to `goal`; returns the leg's cost (None: no route)."""
        c = 0.0 if cost is None else cost(self.here, goal)
        if c is None:
            return None
        if goal != self.here:
            for _ in range(self.travel_steps):
                self.step()
        status = self.step(goal)
        self.here = goal
        self.status = status
        return c


_OBSERVATIONS: dict = {}


def _observation(locations, inside):
    key = (locations, inside)
    if key not in _OBSERVATIONS:
        _OBSERVATIONS[key] = {"inside": frozenset([inside] if inside else ()),
                              "outside": frozenset(x for x in locations if x != inside)}
    return _OBSERVATIONS[key]


def metric(table, symmetric, nodes):
    """Shortest-path costs over the legs of `table` (a route between two locations may pass
    a third): what a route layer's lengths look like. None where there is no way."""
    d = {(a, b): 0.0 if a == b else None for a in nodes for b in nodes}
    for (a, b), c in table.items():
        if c is not None:
            d[(a, b)] = c if d[(a, b)] is None else min(d[(a, b)], c)
            if symmetric:
                d[(b, a)] = c if d[(b, a)] is None else min(d[(b, a)], c)
    for k in nodes:
        for a in nodes:
            for b in nodes:
                if d[(a, k)] is not None and d[(k, b)] is not None:
                    via = d[(a, k)] + d[(k, b)]
                    if d[(a, b)] is None or via < d[(a, b)]:
                        d[(a, b)] = via
    return lambda a, b: d[(a, b)]


def costs_from(table, symmetric=True):
    def cost(a, b):
        if a == b:
            return 0.0
        key = (a, b) if (a, b) in table or not symmetric else (b, a)
        return table.get(key)
    return cost


# ------------------------------------------------------------ by hand

M1 = "(reach(C); (reach(B) | reach(D)); reach(A))*"
# after C, B is nearer than D, but the round through D is shorter: 2 + 2 + 3 against 1 + 10 + 3
BY_HAND = {("C", "B"): 1.0, ("C", "D"): 2.0, ("B", "A"): 10.0, ("D", "A"): 2.0,
           ("A", "C"): 3.0, ("B", "D"): 9.0, ("A", "B"): 9.0, ("A", "D"): 9.0}


def test_the_nearest_goal_is_not_the_best_round():
    walker = Walker(missions(M1), "ABCD", "A")
    walker.go("C")
    cost = costs_from(BY_HAND)
    assert walker.monitor.goals("M") == {"B", "D"}
    assert min(["B", "D"], key=lambda g: cost("C", g)) == "B"  # what the nearest would take
    choice = PlanChooser().choose(walker.monitor, "M", "C", cost)
    # the way to the start of a round (C), then one turn of the cycle
    assert (choice.goal, choice.plan, choice.cost) == ("D", ("D", "A", "C") * 2, 7.0)


def test_a_forbidden_door_changes_the_cost_and_the_plan():
    walker = Walker(missions(M1), "ABCD", "A")
    walker.go("C")
    table = dict(BY_HAND)
    chooser = PlanChooser()
    assert chooser.choose(walker.monitor, "M", "C", costs_from(table)).goal == "D"
    table[("D", "A")] = 20.0  # the short way from D to A is forbidden: a detour
    choice = chooser.choose(walker.monitor, "M", "C", costs_from(table))
    assert (choice.goal, choice.plan, choice.cost) == ("B", ("B", "A", "C") * 2, 14.0)
    assert len(chooser.timings) == 2  # the cost change made it search again


ND_ROUTES = "property ND = (visit(A) and once visit(D)) -> (!visit(X) since visit(D))\n"


@pytest.mark.parametrize("nd, best", [(False, ("A", "D") * 2), (True, ("B", "D") * 2)])
def test_with_the_route_planner_and_an_nd_like_route_spec(nd, best):
    """D-X-A is the short way (10) from D to A, D-Y-A the long one (18.9); B is 12 from D.
    Without ND the round D A D costs 20, against 24 for D B D; ND forbids X from D to A,
    so D A D costs 28.9 and D B D is the best round."""
    graph = GraphSpec(
        nodes={"D": (0.0, 0.0), "X": (5.0, 0.0), "A": (10.0, 0.0), "Y": (5.0, 8.0),
               "B": (0.0, -12.0)},
        edges=tuple(e for a, b in [("D", "X"), ("X", "A"), ("D", "Y"), ("Y", "A"), ("D", "B")]
                    for e in [(a, b), (b, a)]))
    spec = ND_ROUTES if nd else "property ND = true\n"
    routes = RoutePlanner(graph, RouteMonitor(load_spec_text(spec, "r.rv"), ("ND",)))

    def route_cost(a, b):
        route = routes.plan(a, b)
        return None if route is None else routes.length(route)

    walker = Walker(missions("(reach(D); (reach(A) | reach(B)))*"), "ABD", "D")
    walker.go("D")
    choice = PlanChooser().choose(walker.monitor, "M", "D", route_cost)
    assert choice.plan == best
    expected = 12.0 * 2 if nd else 20.0
    assert choice.cost == pytest.approx(expected)
    assert route_cost("D", "A") == pytest.approx(2 * math.hypot(5, 8) if nd else 10.0)


def test_a_one_shot_choice_visits_exactly_one_branch():
    module = load_spec_text(PRELUDE + "mission M = (reach(P2) | reach(P3)); reach(DEPOT)\n", "t.rv")
    # P3 is nearer, but P2 then the depot is shorter: 5 + 2 against 3 + 10
    cost = costs_from({("H", "P2"): 5.0, ("H", "P3"): 3.0, ("P2", "DEPOT"): 2.0,
                       ("P3", "DEPOT"): 10.0, ("P2", "P3"): 4.0})
    walker = Walker(module, ["P2", "P3", "DEPOT"], "H")
    chooser = PlanChooser()
    visited = []
    while True:
        choice = chooser.choose(walker.monitor, "M", walker.here, cost)
        if choice is None:
            break
        if not visited:
            assert (choice.plan, choice.cost) == (("P2", "DEPOT"), 7.0)
        walker.go(choice.goal)
        visited.append(choice.goal)
        assert len(visited) < 5
    assert visited == ["P2", "DEPOT"]
    assert walker.status.matched
    # the branch not taken is still pending (P3 is a goal), which is what made the nearest
    # goal choice visit both branches; the plan is done once the mission is accepted
    assert walker.monitor.goals("M") == {"P3"}
    assert len(chooser.timings) == 2  # planned once, followed; at its end a search finds it accepted
    # staying at the depot, the match is over and the pending P3 branch could match again;
    # the mission is done all the same
    assert not walker.step("DEPOT").matched
    assert chooser.choose(walker.monitor, "M", "DEPOT", cost) is None
    assert PlanChooser().choose(walker.monitor, "M", "DEPOT", cost).goal == "P3"  # a new chooser


def test_a_location_entered_on_the_way_makes_it_plan_again():
    walker = Walker(missions(M1), "ABCD", "A")
    walker.go("C")
    chooser = PlanChooser()
    cost = costs_from(BY_HAND)
    assert chooser.choose(walker.monitor, "M", "C", cost).goal == "D"
    walker.go("B")  # not planned: the robot passed through B on its way
    choice = chooser.choose(walker.monitor, "M", "B", cost)
    assert len(chooser.timings) == 2
    assert (choice.goal, choice.cost) == ("A", 7.0)  # A completes the round; D is not needed
    walker.go("A")
    assert walker.status.rounds == 1
    # entering A was planned: the plan goes on without another search
    assert chooser.choose(walker.monitor, "M", "A", cost).plan == ("C", "D", "A", "C")
    assert len(chooser.timings) == 2


class CostTable:
    """Route costs that can change during a run: `cost_version` says when (the protocol the
    mission layer reads, see rvspec.nav.mission.layer)."""

    def __init__(self, table):
        self.table = dict(table)
        self.cost_version = 0
        self.asked = 0

    def cost(self, a, b):
        self.asked += 1
        return costs_from(self.table)(a, b)

    def change(self, leg, cost):
        self.table[leg] = cost
        self.cost_version += 1


class LayerWalker:
    """A mission layer driven as the navigator drives it: next_goal before every control
    step, the monitor stepped after it; travelling takes `travel_steps` steps outside every
    location, then one step inside the goal."""

    def __init__(self, text, locations, here, chooser, travel_steps=30):
        self.events = []
        module = missions(text) if not text.startswith("goal") else load_spec_text(text, "t.rv")
        self.layer = MissionLayer(MissionMonitor(module, "M"), chooser,
                                  lambda kind, **data: self.events.append((kind, data)))
        self.locations = tuple(locations)
        self.here = here
        self.travel_steps = travel_steps
        self.asks = 0

    def ask(self, costs):
        return self.layer.next_goal(lambda: self.here, costs.cost)

    def step(self, inside=None):
        self.layer.observe(_observation(self.locations, inside))

    def drive(self, costs, legs, before_step=None):
        """Follow the layer's goals for `legs` legs; the goals entered, in order."""
        entered = []
        for _ in range(legs):
            goal = self.ask(costs)
            if goal is None:
                break
            for k in range(self.travel_steps):
                if before_step:
                    before_step(len(entered), k)
                goal = self.ask(costs)
                self.step()
            self.step(goal)
            self.here = goal
            entered.append(goal)
        return entered

    def kinds(self, kind):
        return [data for k, data in self.events if k == kind]


def test_the_mission_layer_plans_once_per_goal_change_not_per_step():
    """Over a run of many control steps the planner searches once, at the start: every later
    goal follows the plan (the monitor moves as planned), and the chooser is only asked when
    the goals change."""
    chooser = PlanChooser()
    walker = LayerWalker(M1, "ABCD", "A", chooser)
    costs = CostTable(BY_HAND)
    asked = []
    original = chooser.choose
    chooser.choose = lambda *a: (asked.append(1), original(*a))[1]
    entered = walker.drive(costs, 9)
    assert entered == ["C", "D", "A"] * 3
    assert len(chooser.timings) == 1  # one search in 9 legs of 31 control steps each
    assert len(asked) == 9  # asked once per goal change, not per step
    assert walker.layer.rounds == 3


def test_a_cost_change_mid_leg_makes_it_plan_again():
    """The short way from D to A is forbidden while the robot is on its way to D: the cost
    version changes, the layer asks again, the planner searches again and takes B instead;
    without a version change nothing is searched."""
    chooser = PlanChooser()
    walker = LayerWalker(M1, "ABCD", "A", chooser)
    costs = CostTable(BY_HAND)
    assert walker.drive(costs, 1) == ["C"]
    assert walker.ask(costs) == "D" and len(chooser.timings) == 1

    def forbid(leg, step):
        if leg == 0 and step == 5:
            costs.change(("D", "A"), 20.0)

    entered = walker.drive(costs, 3, before_step=forbid)
    assert entered == ["B", "A", "C"]
    assert len(chooser.timings) == 2
    plans = walker.kinds("plan")
    assert plans[-3]["goals"] == ["B", "A", "C"] * 2 and plans[-3]["cost"] == 14.0
    # the same route costs under a new version: asked again, followed, no search
    costs.cost_version += 1
    assert walker.ask(costs) == "B" and len(chooser.timings) == 2


def test_no_reachable_goal_is_searched_once_not_per_step():
    chooser = PlanChooser()
    walker = LayerWalker(M1, "ABCD", "A", chooser)
    costs = CostTable({})  # no way anywhere
    for _ in range(50):
        assert walker.ask(costs) is None
        walker.step()
    assert len(chooser.timings) == 1
    assert len(walker.kinds("no_route")) == 1
    costs.change(("A", "C"), 3.0)  # a way to C, but no round: C, then neither B nor D
    assert walker.ask(costs) is None and len(chooser.timings) == 2
    costs.change(("C", "D"), 2.0)
    costs.change(("D", "A"), 2.0)  # a round opens: planned again
    assert walker.ask(costs) == "C" and len(chooser.timings) == 3


@pytest.mark.parametrize("choice", ["plan", "nearest"])
def test_a_one_shot_mission_is_done_once_accepted(choice):
    """The mission layer ends a one-shot mission when it has matched and the chooser has
    nothing more to do: with plan at the depot (the pending P3 not visited), with nearest
    once both branches are used up. Rounds 1, one mission_done."""
    cost = CostTable({("H", "P2"): 5.0, ("H", "P3"): 3.0, ("P2", "DEPOT"): 2.0,
                      ("P3", "DEPOT"): 10.0, ("P2", "P3"): 4.0})
    chooser = PlanChooser() if choice == "plan" else NearestChooser(random.Random(0))
    walker = LayerWalker(PRELUDE + "mission M = (reach(P2) | reach(P3)); reach(DEPOT)\n",
                         ["P2", "P3", "DEPOT"], "H", chooser, travel_steps=5)
    entered = walker.drive(cost, 5)
    assert entered == (["P2", "DEPOT"] if choice == "plan" else ["P3", "P2", "DEPOT"])
    for _ in range(10):  # staying at the depot
        assert walker.ask(cost) is None
        walker.step("DEPOT")
    layer = walker.layer
    assert layer.done and layer.finished and layer.rounds == 1
    assert len(walker.kinds("mission_done")) == 1 and not walker.kinds("no_route")


def test_equal_plans_are_drawn_by_the_robots_generator_and_kept():
    """Two rounds of equal cost (via B or via D): robots with different seeds do not all take
    the same one, a seed always takes the same, and a re-plan (a goal entered on the way)
    keeps the goal already headed for when it is still among the best."""
    tie = {("C", "B"): 2.0, ("C", "D"): 2.0, ("B", "A"): 2.0, ("D", "A"): 2.0, ("A", "C"): 3.0,
           ("B", "D"): 9.0, ("A", "B"): 9.0, ("A", "D"): 9.0}
    walker = Walker(missions(M1), "ABCD", "A")
    walker.go("C")

    def first(seed):
        return PlanChooser(random.Random(seed)).choose(walker.monitor, "M", "C", costs_from(tie)).goal

    picks = [first(seed) for seed in range(20)]
    assert set(picks) == {"B", "D"}
    assert picks == [first(seed) for seed in range(20)]
    assert PlanChooser().choose(walker.monitor, "M", "C", costs_from(tie)).goal == "B"  # node order
    for seed in range(20):
        chooser = PlanChooser(random.Random(seed))
        goal = chooser.choose(walker.monitor, "M", "C", costs_from(tie)).goal
        # the cost of A -> C changes (both rounds alike): searched again, same goal kept
        again = chooser.choose(walker.monitor, "M", "C", costs_from({**tie, ("A", "C"): 4.0}))
        assert len(chooser.timings) == 2 and again.goal == goal and again.cost == 8.0


def test_a_dead_mission_gets_no_goal():
    walker = Walker(load_spec_text("goal inside\nmission M = inside(A); inside(B)\n", "t.rv"),
                    "AB", "H")
    walker.go("A")
    walker.go("B")  # a step outside both kills the run
    assert not walker.status.alive
    assert PlanChooser().choose(walker.monitor, "M", "B", costs_from({("A", "B"): 1.0})) is None


# ------------------------------------------------------------ measured leg times

# H to A is 10 long through door X, H to B 12 long through no door: by length the round
# H A H (20) beats H B H (24); once a door is measured to cost k seconds at speed 1, H A H
# costs 20 + 2 k, so with k = 5 the round through B (24) is the better one.
DOORS_GRAPH = GraphSpec(
    nodes={"H": (0.0, 0.0), "X": (5.0, 0.0), "A": (10.0, 0.0), "Y": (0.0, 6.0), "B": (0.0, 12.0),
           "Z": (20.0, 20.0)},  # Z: no way there
    edges=tuple(e for a, b in [("H", "X"), ("X", "A"), ("H", "Y"), ("Y", "B")] for e in [(a, b), (b, a)]))
DOORS_MISSION = "((reach(A) | reach(B)); reach(H))*"


def doors_map():
    routes = RoutePlanner(DOORS_GRAPH, RouteMonitor(load_spec_text("property ND = true\n", "r.rv"), ("ND",)))
    return SimpleNamespace(routes=routes, doors={"X"})


def test_leg_times_measure_the_time_lost_per_door():
    navmap = doors_map()
    times = LegTimes(navmap, speed=2.0)
    assert times.cost("H", "A") == 5.0 and times.cost("H", "B") == 6.0  # length / speed
    version = times.cost_version
    assert not times.record("H", "B", 30.0)  # no door on the way: nothing to learn from
    assert times.cost_version == version and times.door_time == 0.0
    assert times.record("H", "A", 5.0 + 3.0)  # 3 s lost at X
    assert times.door_time == 3.0 and times.cost("H", "A") == 8.0 and times.cost("A", "H") == 8.0
    assert times.cost_version != version
    assert times.record("A", "H", 5.0 + 5.0)  # 5 s lost: 8 s over two door passages
    assert times.door_time == 4.0 and times.cost("H", "B") == 6.0
    version = times.cost_version
    assert not times.record("A", "H", 5.0 + 4.0)  # the same mean: no new costs
    assert times.cost_version == version
    times.record("H", "A", 0.0)  # faster than the speed allows (a shorter way taken): never below 0
    times.record("H", "A", 0.0)
    assert times.door_time == pytest.approx(max(0.0, (3 + 5 + 4 - 5 - 5) / 5))
    assert times.cost("H", "Z") is None and not times.record("H", "Z", 9.0)
    navmap.routes = RoutePlanner(DOORS_GRAPH, navmap.routes.checker)  # a replaced route planner
    assert times.cost_version != version
    with pytest.raises(ValueError):
        LegTimes(navmap, speed=0.0)


def drive_timed(layer, here, true_time, legs):
    """Drive a mission layer with a clock: each leg takes `true_time(a, b)` seconds (steps of
    1 s outside every location, then a step inside the goal); the goals entered, in order."""
    locations = ("A", "B", "H")
    now, entered = 0.0, []
    for _ in range(legs):
        where = (lambda at: lambda: at)(here)
        goal = layer.next_goal(where, None, now)
        if goal is None:
            break
        for _ in range(int(true_time(here, goal)) - 1):
            assert layer.next_goal(where, None, now) == goal  # no goal change mid-leg
            now += 1.0
            layer.observe(_observation(locations, None), now)
        now += 1.0
        layer.observe(_observation(locations, goal), now)
        here = goal
        entered.append(goal)
    return entered


def test_a_door_measured_slow_makes_the_round_without_it_better():
    """The known optimum by hand (DOORS_GRAPH): planned by length at first (through A), the
    first leg measures 5 s lost at door X, and from then on the round through B is taken:
    planned twice in all (at the start, after that measurement), never per step."""
    navmap = doors_map()
    events = []
    chooser = PlanChooser()
    layer = MissionLayer(MissionMonitor(missions(DOORS_MISSION), "M"), chooser,
                         lambda kind, **data: events.append((kind, data)), leg_times=LegTimes(navmap, 1.0))

    def true_time(a, b):  # length at speed 1, plus 5 s at the door
        return navmap.routes.length(navmap.routes.plan(a, b)) + 5 * ("X" in navmap.routes.plan(a, b))

    assert drive_timed(layer, "H", true_time, 6) == ["A", "H", "B", "H", "B", "H"]
    assert layer.leg_times.door_time == 5.0
    assert len(chooser.timings) == 2
    plans = [d for k, d in events if k == "plan"]
    assert plans[0] == {"goals": ["A", "H", "A"], "cost": 20.0}
    # re-planned at A once the door was measured: H, then the round through B
    assert plans[1] == {"goals": ["H", "B", "H", "B"], "cost": 24.0}
    legs = [d for k, d in events if k == "leg_time"]
    assert legs[0] == {"source": "H", "goal": "A", "seconds": 15.0, "door_time": 5.0}


def test_without_measured_doors_the_length_decides():
    """The same map with doors that cost nothing: the round through A stays, one search."""
    navmap = doors_map()
    chooser = PlanChooser()
    layer = MissionLayer(MissionMonitor(missions(DOORS_MISSION), "M"), chooser, lambda *a, **k: None,
                         leg_times=LegTimes(navmap, 1.0))
    true_time = lambda a, b: navmap.routes.length(navmap.routes.plan(a, b))  # noqa: E731
    assert drive_timed(layer, "H", true_time, 6) == ["A", "H"] * 3
    assert len(chooser.timings) == 1


@pytest.mark.parametrize("worse, flips", [(0.5 * HYSTERESIS, False), (2 * HYSTERESIS, True)])
def test_a_cost_change_within_the_hysteresis_keeps_the_plan(worse, flips):
    """Rounds via B (cost 10) and via D (10.1): the plan goes via B. Then B's round gets
    dearer than D's, by less than the hysteresis (kept: no turning back for a small change of
    a measured cost) or by more (the plan changes). Either way one search per change."""
    table = {("C", "B"): 4.0, ("B", "A"): 3.0, ("C", "D"): 4.1, ("D", "A"): 3.0, ("A", "C"): 3.0}
    walker = Walker(missions(M1), "ABCD", "A")
    walker.go("C")
    chooser = PlanChooser()
    assert chooser.choose(walker.monitor, "M", "C", costs_from(table)).goal == "B"
    via_d = 10.1
    table[("C", "B")] = via_d * (1 + worse) - 6.0  # the round via B now costs this
    choice = chooser.choose(walker.monitor, "M", "C", costs_from(table))
    assert len(chooser.timings) == 2
    if flips:
        assert (choice.goal, choice.cost) == ("D", pytest.approx(via_d))
    else:
        assert (choice.goal, choice.cost) == ("B", pytest.approx(via_d * (1 + worse)))
    # back and forth by small amounts around the equal point: the plan never turns back
    for k in range(6):
        table[("C", "B")] = 4.1 + (0.02 if k % 2 else -0.02)
        again = chooser.choose(walker.monitor, "M", "C", costs_from(table))
        assert again.goal == choice.goal
    assert len(chooser.timings) == 8


# ------------------------------------------------------------ against brute force

LOCATIONS = "ABC"


def _realise(walker, word, cost):
    """Walk `word` from `walker`'s state (a copy); (walker after it, total cost or None)."""
    w = walker.copy()
    total = 0.0
    for goal in word:
        c = w.go(goal, cost)
        if c is None:
            return w, None
        total += c
    return w, total


def _words(max_len):
    for n in range(1, max_len + 1):
        yield from itertools.product(LOCATIONS, repeat=n)


def _rounds_per_turn(walker, cycle, cost, settle, turns):
    """Average rounds per turn of `cycle` after `settle` turns; None if a leg has no route or
    the mission dies."""
    w = walker.copy()
    marks = []
    for turn in range(settle + turns + 1):
        w, c = _realise(w, cycle, cost)
        if c is None or not w.status.alive:
            return None
        if turn >= settle:
            marks.append(w.status.rounds)
    return (marks[-1] - marks[0]) / turns


def _brute_one_shot(walker, n_goals, cost, nullable):
    if (walker.status.matched if walker.status else nullable):
        return "accepted"
    best = None
    for word in _words(n_goals):
        w, c = _realise(walker, word, cost)
        if c is not None and w.status.matched and (best is None or c < best):
            best = c
    return best


def _brute_per_round(walker, n_goals, cost):
    """The least cost per round over prefixes (up to n_goals - 1 goals) and cycles (up to
    n_goals goals: a simple cycle of the product has at most that many)."""
    best = None
    for prefix in [()] + list(_words(n_goals - 1)):
        start, c = _realise(walker, prefix, cost)
        if c is None or start.status and not start.status.alive:
            continue
        for cycle in _words(n_goals):
            loop = cost(cycle[-1], cycle[0])
            if loop is None:
                continue
            rounds = _rounds_per_turn(start, cycle, cost, settle=n_goals, turns=6)
            if not rounds:
                continue
            legs = sum(cost(a, b) for a, b in itertools.pairwise(cycle)) + loop
            ratio = legs / rounds
            if best is None or ratio < best:
                best = ratio
    return best


INSTANCES = dict(
    # half of them repeated as a whole, a quarter one-shot ending in a goal, the rest as drawn
    tree=st.tuples(st.sampled_from(["star", "plus", "then", "as drawn"]),
                   regex_trees(3, max_leaves=2), st.integers(0, 2))
    .map(lambda t: t[1] if t[0] == "as drawn" else ("seq", t[1], ("atom", t[2]))
         if t[0] == "then" else (t[0], t[1])),
    table=st.fixed_dictionaries({(a, b): st.integers(1, 11).map(lambda c: None if c > 9 else float(c))
                                 for a in LOCATIONS + "H" for b in LOCATIONS if a != b}),
    symmetric=st.booleans(),
    before=st.lists(st.sampled_from(LOCATIONS), max_size=2))


@settings(max_examples=25, deadline=None)
@given(**INSTANCES)
def test_planner_against_brute_force(tree, table, symmetric, before):
    """Random missions of reach(A|B|C) with ; | * + ? and random costs (shortest ways over
    random legs, symmetric or not, some missing): the plan's cost is the least over all goal
    orders (one-shot: cost to acceptance; with a final repetition: cost per round), from the
    monitor's state after a random walk; and the plan, walked, does what it says."""
    check_against_brute_force(tree, table, symmetric, before)


@pytest.mark.deep
@settings(max_examples=400, deadline=None)
@given(**INSTANCES)
def test_planner_against_brute_force_deep(tree, table, symmetric, before):
    check_against_brute_force(tree, table, symmetric, before)


def check_against_brute_force(tree, table, symmetric, before):
    check_plan_against_brute_force(tree, metric(table, symmetric, LOCATIONS + "H"), before)


# random small maps: locations A, B, C, the start H and two waypoints W, X, some of them
# doors, on a grid (jittered so that no two routes tie), two-way edges drawn at random
MAP_NODES = LOCATIONS + "HWX"
TIMED_MAPS = dict(
    tree=INSTANCES["tree"],
    points=st.lists(st.tuples(st.integers(0, 9), st.integers(0, 9)), min_size=6, max_size=6, unique=True),
    edges=st.sets(st.sampled_from(list(itertools.combinations(MAP_NODES, 2))), min_size=4),
    doors=st.sets(st.sampled_from(list(MAP_NODES)), max_size=3),
    door_time=st.sampled_from([0.0, 2.5, 7.0]),
    before=INSTANCES["before"])


@settings(max_examples=15, deadline=None)
@given(**TIMED_MAPS)
def test_planner_with_leg_times_against_brute_force(tree, points, edges, doors, door_time, before):
    """LegTimes on random small maps: each cost is the shortest route's length over the speed
    plus door_time per door on it (checked against networkx and a count of its own), and the
    planner's plan under these costs is the best over all goal orders (brute force)."""
    import networkx as nx

    nodes = {n: (x + 0.013 * k, y + 0.029 * k * k) for k, (n, (x, y)) in enumerate(zip(MAP_NODES, points, strict=True))}
    graph = GraphSpec(nodes=nodes, edges=tuple(e for a, b in sorted(edges) for e in [(a, b), (b, a)]))
    routes = RoutePlanner(graph, RouteMonitor(load_spec_text("property ND = true\n", "r.rv"), ("ND",)))
    times = LegTimes(SimpleNamespace(routes=routes, doors=doors), speed=2.0)
    times.door_time = door_time
    g = nx.Graph()
    g.add_weighted_edges_from((a, b, math.dist(nodes[a], nodes[b])) for a, b in edges)
    for a in LOCATIONS + "H":
        for b in LOCATIONS:
            c = times.cost(a, b)
            if a == b:
                assert c == door_time * (a in doors)
            elif a not in g or b not in g or not nx.has_path(g, a, b):
                assert c is None
            else:
                route = nx.shortest_path(g, a, b, weight="weight")
                expected = nx.path_weight(g, route, "weight") / 2.0 + door_time * sum(n in doors for n in route)
                assert c == pytest.approx(expected)
    check_plan_against_brute_force(tree, times.cost, before)


def check_plan_against_brute_force(tree, cost, before):
    module = missions(spec_text(tree, [f"reach({x})" for x in LOCATIONS]))
    data = module.MISSION_AUTOMATA["M"]
    n_goals = sum(g is not None for g in data["goals"])
    walker = Walker(module, LOCATIONS, "H", travel_steps=data["positions"] + 1)
    for goal in before:
        walker.go(goal)
    if before and not walker.status.alive:
        assert PlanChooser().choose(walker.monitor, "M", walker.here, cost) is None
        return event("dead")
    choice = PlanChooser().choose(walker.monitor, "M", walker.here, cost)
    if data["repetition"] is None:
        best = _brute_one_shot(walker, n_goals, cost, data["nullable"])
        if best in (None, "accepted"):
            assert choice is None
            return event(f"one-shot: {best or 'no way'}")
        assert choice is not None and choice.cost == pytest.approx(best)
        done, c = _realise(walker, choice.plan, cost)
        assert done.status.matched and c == pytest.approx(best)
        return event("one-shot: planned")
    best = _brute_per_round(walker, n_goals, cost)
    if best is None:
        assert choice is None
        return event("repeated: no cycle")
    assert choice is not None and choice.cost == pytest.approx(best)
    # the lasso walked: its cycle gives the rounds it promised
    k = len(choice.plan)
    for split in range(k):
        start, c = _realise(walker, choice.plan[:split], cost)
        cycle = choice.plan[split:]
        if cycle and cost(cycle[-1], cycle[0]) is not None:
            rounds = _rounds_per_turn(start, cycle, cost, settle=n_goals, turns=6)
            if rounds:
                legs = sum(cost(a, b) for a, b in itertools.pairwise(cycle)) + cost(cycle[-1], cycle[0])
                if legs / rounds == pytest.approx(best):
                    break
    else:
        pytest.fail(f"no split of the plan {choice.plan} gives {best} per round")
    event("repeated: planned")


# ------------------------------------------------------------ in the simulator

DELIVERY = Path(__file__).resolve().parents[3] / "scenarios" / "delivery.yaml"


def _deliver(goal_choice: str, limit: float) -> tuple[list[str], Simulation]:
    """Simulate the delivery scenario until the mission has no goal left (or `limit` s)."""
    sc = load_scenario(DELIVERY)
    sim = Simulation(replace(sc, planner=replace(sc.planner, goal_choice=goal_choice)))
    (robot,) = sim.robots
    while sim.time < limit:
        sim.step()
        if robot.reached and robot.reached[-1] == "DEPOT":
            break
    return robot.reached, sim


def test_the_delivery_plans_p2_then_the_depot_and_a_door_forbidden_mid_run():
    """The plan goes for P2 (not P3, the nearer pick-up point); then door D5, P2's only way
    in, is forbidden mid-run (the map's route planner replaced by one without it): the
    mission layer plans again from where the robot is and heads for P3. Costs are travel
    times (leg_cost: time): before any leg is measured, route length over the speed."""
    sc = load_scenario(DELIVERY)
    sim = Simulation(sc)
    for _ in range(5):
        sim.step()
    plans = [e for e in sim.events if e["event"] == "plan"]
    (robot,) = sim.robots
    speed = robot.spec.max_speed
    assert [(p["goals"], round(p["cost"] * speed)) for p in plans] == [(["P2", "DEPOT"], 157)]
    assert robot.goal == "P2"
    chooser = robot.navigator.mission.chooser
    assert len(chooser.timings) == 1
    graph = sc.graph
    sim.map.routes = RoutePlanner(GraphSpec(graph.nodes, tuple(e for e in graph.edges if "D5" not in e)),
                                  sim.route_monitor)
    for _ in range(5):
        sim.step()
    plans = [e for e in sim.events if e["event"] == "plan"]
    assert [p["goals"] for p in plans[1:]] == [["P3", "DEPOT"]]
    # its cost: from where the robot is (it has moved on since the first plan)
    here = robot.navigator._here(robot.pose)
    routes = sim.map.routes
    assert plans[1]["cost"] == pytest.approx((routes.cost(here, "P3") + routes.cost("P3", "DEPOT")) / speed,
                                             abs=1e-3)
    assert robot.goal == "P3" and robot.navigator.route.route[-1] == "P3"
    assert len(chooser.timings) == 2


@pytest.mark.deep
def test_the_one_shot_delivery_visits_exactly_one_branch():
    reached, sim = _deliver("plan", 120)
    assert reached == ["P2", "DEPOT"]
    for _ in range(25):  # at the depot, and staying: no new goal
        sim.step()
    assert sim.robots[0].goal is None and sim.robots[0].reached == ["P2", "DEPOT"]
    # the plan is followed as it goes (one search, then one that finds the mission accepted)
    assert [e["goals"] for e in sim.events if e["event"] == "plan"] == [["P2", "DEPOT"], ["DEPOT"]]
    assert len(sim.robots[0].navigator.mission.chooser.timings) == 2
    assert [e['event'] for e in sim.events].count('mission_done') == 1


@pytest.mark.deep
def test_the_nearest_goal_delivery_visits_both_branches():
    reached, _ = _deliver("nearest", 200)
    assert reached == ["P3", "P2", "DEPOT"]


def test_the_default_goal_choice_is_the_documented_one():
    """The default is one constant (the one line to change); a scenario without the key gets
    it, and docs/scenario.md and docs/navigation.md name the same one."""
    from rvspec.nav.model.scenario import GOAL_CHOICE_DEFAULT, PlannerSpec, parse_scenario

    data = yaml.safe_load(DELIVERY.read_text())
    del data["planner"]["goal_choice"]
    sc = parse_scenario(data, file=str(DELIVERY), base_dir=DELIVERY.parent)
    assert sc.planner.goal_choice == GOAL_CHOICE_DEFAULT
    assert PlannerSpec.__dataclass_fields__["goal_choice"].default == GOAL_CHOICE_DEFAULT
    root = DELIVERY.parents[1]
    docs = (root / "docs" / "scenario.md").read_text()
    assert f"| `goal_choice` | `{GOAL_CHOICE_DEFAULT}` |" in docs
    navigation = (root / "docs" / "navigation.md").read_text()
    assert f"by default (`planner.goal_choice: {GOAL_CHOICE_DEFAULT}`)" in navigation


@pytest.mark.parametrize("given, message", [
    ("goal_choice: nearst", r"planner.goal_choice: expected 'nearest' or 'plan', got 'nearst'"),
    ("goal_choice: plan\n  leg_cost: seconds", r"planner.leg_cost: expected 'time' or 'length', got 'seconds'")])
def test_the_mission_keys_are_checked(tmp_path, given, message):
    text = DELIVERY.read_text().replace("  goal_choice: plan", "  " + given)
    text = text.replace("../specs/", f"{DELIVERY.parent.parent}/specs/")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(ScenarioError, match=r"bad.yaml: " + message):
        load_scenario(bad)


def test_the_default_leg_cost_is_the_documented_one_and_reaches_the_mission_layer():
    from rvspec.nav.model.scenario import LEG_COST_DEFAULT, parse_scenario

    data = yaml.safe_load(DELIVERY.read_text())
    assert parse_scenario(data, file=str(DELIVERY), base_dir=DELIVERY.parent).planner.leg_cost == LEG_COST_DEFAULT
    assert f"| `leg_cost` | `{LEG_COST_DEFAULT}` |" in (DELIVERY.parents[1] / "docs" / "scenario.md").read_text()
    # what each setting gives the mission layer: measured times for plan, lengths otherwise
    navmap = doors_map()
    for choice, kind, measured in [("plan", "time", True), ("plan", "length", False), ("nearest", "time", False)]:
        assert isinstance(make_leg_times(kind, choice, navmap, 2.0), LegTimes) == measured
    sim = Simulation(load_scenario(DELIVERY))  # the navigator hands it on, with the robot's speed
    layer = sim.robots[0].navigator.mission
    assert layer.leg_times.speed == sim.robots[0].spec.max_speed and layer.leg_times.navmap is sim.map


# ------------------------------------------------------------ the comparison bench

def _result(seed, choice, rounds, stalls=None):
    return {"seed": seed, "choice": choice, "rounds": rounds, "order": list(rounds),
            "stalls": stalls or {}}


def test_goal_choice_bench_verdict_and_report(capsys):
    from bench.goal_choice import parse_seeds, report, verdict

    assert parse_seeds("1-3,7") == [1, 2, 3, 7] and parse_seeds("5") == [5]
    for bad in ("x", "3-1", "1-"):
        with pytest.raises(SystemExit, match="--seeds"):
            parse_seeds(bad)
    nearest = _result(7, "nearest", {"G1": 2, "G2": 4, "G3": 3, "G4": 3}, {"G1": (326.0, 78.0)})
    ok, fails = verdict(_result(7, "plan", {"G1": 3, "G2": 4, "G3": 4, "G4": 4}), nearest, "G1")
    assert ok and not fails  # 15 >= 1.25 * 12, G1 3 >= 1.5 * 2, none fewer
    ok, fails = verdict(_result(7, "plan", {"G1": 2, "G2": 2, "G3": 2, "G4": 2}), nearest, "G1")
    assert not ok and fails == ["total 8/12 < 1.25x", "G1 2/2 < 1.5x", "fewer: G2 2<4, G3 2<3, G4 2<3"]
    ok, fails = verdict(_result(7, "plan", {"G1": 4, "G2": 3, "G3": 4, "G4": 4}), nearest, "G1")
    assert fails == ["fewer: G2 3<4"]
    results = {(7, "plan"): _result(7, "plan", {"G1": 3, "G2": 4, "G3": 4, "G4": 4}, {"G2": (10.0, 50.0)}),
               (7, "nearest"): nearest}
    report(results, [7], "G1")
    out = capsys.readouterr().out
    assert "15/12 (1.25)" in out and "G2 50 s from 10 s" in out and "G1 78 s from 326 s" in out
    assert out.rstrip().splitlines()[-1].startswith("VERDICT: issue 10's criteria") and "met on 1 of 1" in out


def test_goal_choice_bench_refuses_a_bad_scenario(tmp_path, capsys):
    from bench.goal_choice import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    assert main([str(bad), "--seeds", "1"]) == 2
    assert "bad.yaml" in capsys.readouterr().err


def test_the_stall_diagnosis_accounts_for_every_second():
    """bench/plan_stalls.py: per robot, the legs' times add up to the run, each second in
    one kind (the delivery robot, 6 s)."""
    from bench.plan_stalls import diagnose

    result = diagnose(str(DELIVERY), 0, "plan", 6.0)
    (legs,) = result["legs"].values()
    total = sum(s for leg in legs for s in leg[2].values())
    assert total == pytest.approx(6.0)
    assert {kind for leg in legs for kind, _ in leg[2]} <= {"drive", "wait", "still", "yield", "done"}
    assert legs[0][1] == "start" and legs[-1][0] == "(end)"


@pytest.mark.deep
def test_goal_choice_bench_end_to_end(tmp_path, capsys):
    """Two short delivery runs, one process each; the outputs are written per seed and choice."""
    from bench.goal_choice import main

    assert main([str(DELIVERY), "--seeds", "7", "--duration", "3", "--jobs", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "VERDICT" in out and (tmp_path / "seed7-plan" / "events.jsonl").exists()
    assert (tmp_path / "seed7-nearest" / "metrics.json").exists()


def test_a_repeated_mission_with_no_way_on_is_not_done():
    """Matched at the end of a round, but no way to the next one: no_route, not done."""
    walker = LayerWalker("(reach(A); reach(B))*", "AB", "H", PlanChooser(), travel_steps=3)
    costs = CostTable({("H", "A"): 1.0, ("A", "B"): 1.0, ("B", "A"): 1.0})
    assert walker.drive(costs, 2) == ["A", "B"]
    assert walker.layer.rounds == 1
    costs.change(("B", "A"), None)  # the way back to A closes at the end of the round
    costs.change(("A", "B"), None)
    assert walker.ask(costs) is None
    assert not walker.layer.done and walker.kinds("no_route") and not walker.kinds("mission_done")
