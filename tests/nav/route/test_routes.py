"""The route layer with the compiled route monitor (specs/routes.rv), and goal choice."""

from __future__ import annotations

import itertools
import random

import networkx as nx
import pytest

from rvspec.nav.mission.layer import choose_goal
from rvspec.nav.model.scenario import GraphSpec
from rvspec.nav.monitors import RouteMonitor, load_spec_module
from rvspec.nav.route.routes import RoutePlanner, build_graph


@pytest.fixture(scope="module")
def planner(office):
    module = load_spec_module(office.route_spec, "specs.route", "properties", str(office.path))
    return RoutePlanner(office.graph, RouteMonitor(module, ("ND",)))


def test_shortest_d_to_a_uses_d6a(office):
    g = build_graph(office.graph)
    first = next(nx.shortest_simple_paths(g, "D", "A", weight="length"))
    assert first == ["D", "D1", "N13", "N15", "D6A", "A"]


def test_nd_pushes_d_to_a_through_d6b(planner):
    route = planner.plan("D", "A")
    assert route == ["D", "D1", "N13", "N15", "N09", "N11", "D6B", "A"]
    assert planner.rejected[("D", "A")] >= 1


def test_nd_does_not_touch_other_legs(planner, office):
    g = build_graph(office.graph)
    for source, target in [("B", "A"), ("C", "A"), ("A", "D"), ("D", "B")]:
        shortest = next(nx.shortest_simple_paths(g, source, target, weight="length"))
        assert planner.plan(source, target) == shortest


def test_route_monitor_sees_the_past_of_the_leg(planner):
    mon = planner.checker.fresh()
    assert not planner.checker.violations(mon, "D")
    # after visiting D, a continuation through D6A into A is rejected
    assert not planner.checker.accepts(["D1", "N13", "N15", "D6A", "A"], mon)
    assert planner.checker.accepts(["D1", "N13", "N15", "N09", "N11", "D6B", "A"], mon)
    # checking does not advance the monitor
    assert planner.checker.accepts(["D6A", "A"], planner.checker.fresh())


def test_every_accepted_route_is_a_path_of_the_graph(planner, office):
    g = build_graph(office.graph)
    for s, t in itertools.permutations(["A", "B", "C", "D"], 2):
        route = planner.plan(s, t)
        assert route[0] == s and route[-1] == t
        assert all(g.has_edge(a, b) for a, b in itertools.pairwise(route))


def test_goal_choice_nearest_and_ties(planner):
    rng = random.Random(0)
    goal, route = choose_goal(frozenset({"B", "D"}), "C", planner, rng)
    assert goal == "D"  # C -> D is shorter than C -> B
    assert route[-1] == "D"

    # a star of equal spokes: every goal equally far, the seeded generator decides
    star = GraphSpec({"X": (0.0, 0.0), "A": (2.0, 0.0), "B": (0.0, 2.0), "C": (-2.0, 0.0)},
                     (("X", "A"), ("X", "B"), ("X", "C")))
    flat = RoutePlanner(star, planner.checker)
    picks = [choose_goal(frozenset({"A", "B", "C"}), "X", flat, random.Random(seed))[0] for seed in range(30)]
    assert set(picks) == {"A", "B", "C"}
    again = [choose_goal(frozenset({"A", "B", "C"}), "X", flat, random.Random(seed))[0] for seed in range(30)]
    assert picks == again
    assert choose_goal(frozenset(), "C", planner, rng) is None
