"""The traffic schedule: priority that ages, conflicts between itineraries, the turn rule on a
real map, the liveness bound on random traffic (and the starvation it prevents), and the
scenario check of the argument's assumptions."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from rvspec.nav.model.scenario import ScenarioError, load_scenario, parse_scenario
from rvspec.nav.model.world import World
from rvspec.nav.monitors import RouteMonitor, load_spec_module
from rvspec.nav.navigator import NavMap
from rvspec.nav.route.routes import RouteLayer
from rvspec.nav.route.schedule import (
    DOOR,
    EDGE,
    WAIT,
    Itinerary,
    Schedule,
    Slot,
    conflicting,
    location_capacity,
)
from rvspec.nav.route.traffic import Reservations

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def _navmap(scenario):
    module = load_spec_module(scenario.route_spec, "specs.route", "properties", str(scenario.path))
    return NavMap(scenario, World.from_scenario(scenario), RouteMonitor(module, scenario.route_spec.names))


# --- priority ------------------------------------------------------------------------------


def test_priority_ages_with_the_time_since_a_new_location_ties_by_scenario_order():
    s = Schedule(("a", "b", "c"), 1.0)
    assert s.ranking() == ["a", "b", "c"]  # all started at 0: the scenario order
    s.reached("a", 10.0)
    assert s.ranking() == ["b", "c", "a"]
    s.reached("b", 12.0)
    assert s.ranking() == ["c", "a", "b"]
    assert s.outranks("c", "a") and not s.outranks("a", "c") and not s.outranks("a", "a")


def test_a_robot_that_gives_way_ranks_right_after_the_one_it_lets_go():
    s = Schedule(("a", "b", "c", "d"), 1.0)
    for r, t in (("a", 1.0), ("b", 2.0), ("c", 3.0), ("d", 4.0)):
        s.reached(r, t)
    s.defer("a", "c")
    assert s.ranking() == ["b", "c", "a", "d"]
    s.defer("d", "b")  # d already ranks after b: unchanged
    assert s.ranking() == ["b", "c", "a", "d"]
    # equal times: the scenario order would put the deferring robot first; it still goes after
    s2 = Schedule(("a", "b"), 1.0)
    s2.defer("a", "b")
    assert s2.ranking() == ["b", "a"]


# --- conflicts -----------------------------------------------------------------------------


def test_slots_conflict_on_the_same_resource_another_way_in_overlapping_windows():
    a = Slot("D1", DOOR, ("D1", 1), 0.0, 10.0)
    assert conflicting(a, Slot("D1", DOOR, ("D1", -1), 5.0, 15.0), 1.0)
    assert not conflicting(a, Slot("D1", DOOR, ("D1", 1), 5.0, 15.0), 1.0), "the same way: they follow"
    assert not conflicting(a, Slot("D1", DOOR, ("D1", -1), 10.0, 15.0), 1.0), "one after the other"
    assert not conflicting(a, Slot("D2", DOOR, ("D2", -1), 0.0, 15.0), 1.0)
    w = Slot("wait@0,0", WAIT, None, 0.0, 5.0, (0.0, 0.0))
    assert conflicting(w, Slot("wait@0.5,0", WAIT, None, 1.0, 2.0, (0.5, 0.0)), 1.0), "one waiting place"
    assert not conflicting(w, Slot("wait@2,0", WAIT, None, 1.0, 2.0, (2.0, 0.0)), 1.0)


def test_blockers_are_the_robots_that_outrank_it_and_conflict_with_its_window():
    s = Schedule(("hi", "me", "lo"), 1.0)
    s.publish(Itinerary("hi", (Slot("X~Y", EDGE, ("Y", "X"), 8.0, 20.0),), 0.0))
    s.publish(Itinerary("lo", (Slot("X~Y", EDGE, ("Y", "X"), 0.0, 20.0),), 0.0))
    ways = {"X~Y": ("X", "Y")}
    assert [c.over for c in s.blockers("me", ways, 0.0, 10.0)] == ["hi"], "lo does not outrank it"
    assert s.blockers("me", ways, 0.0, 7.9) == [], "through before hi gets there"
    assert s.blockers("me", {"X~Y": ("Y", "X")}, 0.0, 10.0) == [], "the same way"
    assert [o for o, _, _ in s.conflicts("hi")] == []  # hi and lo go the same way
    s.publish(Itinerary("me", (Slot("X~Y", EDGE, ("X", "Y"), 0.0, 10.0),), 0.0))
    assert sorted(o for o, _, _ in s.conflicts("me")) == ["hi", "lo"]


# --- the turn rule on a real map -----------------------------------------------------------


def _layer(navmap, name, route, index, events):
    layer = RouteLayer(navmap, name, 1.25, lambda kind, **d: events.append((name, kind, d)), 5.0)
    layer.goal = route[-1]
    layer.leg_monitor = navmap.route_monitor.fresh()
    layer.set_route(route, "test", index=index)
    return layer


def test_tjunction_a_robot_joining_a_corridor_waits_for_the_robot_waiting_longer_the_other_way():
    """The starvation of a queue by robots joining a run from another corridor: the robot at
    W waits for J-W; a robot coming from S, going S-J-W, would join nobody's queue at J-W
    (its run starts at S-J). The schedule ranks the one waiting longer first, wherever the
    other queues."""
    navmap = _navmap(load_scenario(SCENARIOS / "tjunction.yaml"))
    events = []
    west = _layer(navmap, "T1", ["WA", "W", "J", "E", "EA"], 1, events)  # from the west hall
    south = _layer(navmap, "T3", ["SA", "S", "J", "W", "WA"], 1, events)  # from the south hall
    navmap.schedule.reached("T1", 10.0)
    navmap.schedule.reached("T3", 50.0)  # T1 has waited longer for a new location
    now = 60.0
    for layer in (west, south):
        layer.now = now
    w_at = (navmap.nodes["W"][0] - 2.0, navmap.nodes["W"][1])
    s_at = (navmap.nodes["S"][0], navmap.nodes["S"][1] - 2.0)
    west.publish(*w_at)
    south.publish(*s_at)
    assert navmap.schedule.outranks("T1", "T3")
    # the lower-priority robot is near its entry first, with the run free of holders
    south.target(*s_at)
    assert south.waiting and not navmap.reservations.held_by("T3")
    kinds = [(r, k) for r, k, _ in events]
    assert ("T3", "conflict") in kinds and ("T3", "negotiation") in kinds
    conflict = next(d for r, k, d in events if k == "conflict")
    assert conflict["over"] == "T1" and conflict["resource"] == "J~W"
    # the higher one takes the run; once it has passed (its itinerary moved on), the other may
    west.target(*w_at)
    assert not west.waiting and navmap.reservations.holds("J~W", "T1")
    navmap.schedule.withdraw("T1")
    navmap.reservations.release_all("T1")
    south.target(*s_at)
    assert not south.waiting and navmap.reservations.holds("J~W", "T3")


def test_itineraries_list_the_route_with_windows_in_order_and_waiting_places():
    navmap = _navmap(load_scenario(SCENARIOS / "office.yaml"))
    route = navmap.routes.plan("A", "B")
    layer = _layer(navmap, "G1", route, 1, [])
    layer.now = 5.0
    x, y = navmap.nodes["A"]
    it = layer.itinerary(x, y)
    assert [s.resource for s in it.slots] == route[1:]
    assert [s.kind for s in it.slots] == [DOOR if n in navmap.doors else "node" for n in route[1:]]
    assert any(s.kind == DOOR for s in it.slots)
    starts = [s.start + (navmap.door_claim_distance / layer.speed if s.kind == DOOR else 0) for s in it.slots]
    assert starts == sorted(starts) and starts[0] > 5.0
    assert it.ends_at == "B"
    layer.waiting, layer.wait_at, layer.wait_until = "back", (70.0, 12.0), 30.0
    it = layer.itinerary(x, y)
    assert it.slots[0].kind == WAIT and it.slots[0].end == 30.0 and it.slots[1].start >= 30.0 - 3


# --- liveness on random traffic ------------------------------------------------------------


def _traffic(n_robots: int, n_resources: int, seed: int, scheduled: bool, ticks: int = 3000,
             against: bool = False, urgent_after: float = 0.0) -> dict[str, int]:
    """An abstract fleet on the real `Schedule` and `Reservations`: resources (one-lane
    passages) each taking `length` ticks to pass; each robot passes random resources a
    random way, one after another, waiting at a waiting place of its own in between; robots
    ask in a random (adversarial) order each tick. With `scheduled`, a robot claims only on
    its turn, the route layer's rule (`RouteLayer._turn`): no robot waiting for the same
    resource goes before it, it came first among them or is urgent, and no itinerary of a
    robot that goes before it conflicts; without, whenever nobody holds the passage the other
    way. `against`: robot
    r0 always goes one way, the others always the other, and r0 asks last. Returns each robot's longest time
    between two passes."""
    rng = random.Random(seed)
    names = tuple(f"r{k}" for k in range(n_robots))
    length = {f"P{j}": rng.randint(2, 6) for j in range(n_resources)}
    sch, res = Schedule(names, 1.0, urgent_after), Reservations()
    arrived: dict[str, int] = dict.fromkeys(names, 0)  # when each began to wait
    def pick(r):
        if against:
            return "P0", -1 if r == "r0" else 1
        return rng.choice(sorted(length)), rng.choice((1, -1))
    want = {r: pick(r) for r in names}
    inside: dict[str, int] = {}  # robot -> ticks left in its passage
    last = dict.fromkeys(names, 0)
    longest = dict.fromkeys(names, 0)
    for now in range(ticks):
        for r, left in list(inside.items()):
            if left > 1:
                inside[r] = left - 1
                continue
            del inside[r]
            res.release_all(r)
            longest[r] = max(longest[r], now - last[r])
            last[r] = now
            sch.reached(r, float(now))
            want[r] = pick(r)
            arrived[r] = now
        order = [r for r in names if r not in inside]
        rng.shuffle(order)
        if against:  # the worst order for r0: served last
            order.sort(key=lambda r: r == "r0")
        for r in order:
            p, way = want[r]
            sch.publish(Itinerary(r, (Slot(p, EDGE, (p, way), now, now + length[p]),), float(now)))
        for r in order:
            p, way = want[r]
            ways = {p: (p, way)}
            if scheduled:
                waiting = [o for o in names if o not in inside and want[o][0] == p]
                first = min(waiting, key=lambda o: (arrived[o], names.index(o)))
                if any(sch.goes_before(o, r, now) for o in waiting) or (first != r and not sch.urgent(r, now)) \
                        or sch.blockers(r, ways, now, now + length[p]):
                    continue
            if res.claim_ways(ways, r):
                inside[r] = length[p]
                sch.withdraw(r)
    for r in names:
        if r not in inside:
            longest[r] = max(longest[r], ticks - last[r])
    return longest


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 12), st.integers(1, 3), st.integers(0, 10_000), st.sampled_from([0.0, 20.0]))
def test_no_robot_waits_longer_than_the_bound_under_the_schedule(n_robots, n_resources, seed, urgent_after):
    """The bound of docs/traffic.md on the abstract fleet: once urgent, a robot waits at most
    for every other robot to pass once (each then ranks below it), each pass at most the
    longest passage, plus its own pass: urgent_after + n x (longest + 1) ticks."""
    longest = _traffic(n_robots, n_resources, seed, scheduled=True, ticks=600, urgent_after=urgent_after)
    assert max(longest.values()) <= urgent_after + n_robots * (6 + 1) + 1


def test_without_the_schedule_a_robot_can_wait_forever():
    """Seven robots going one way through one passage, one the other way, claims given
    whenever the passage is free of robots going the other way: the seven keep joining each
    other's claim, and the eighth starves (the failure the schedule is there for, so the
    bound above is a test that can fail). Under the schedule, it gets through in bound."""
    for seed in range(3):
        unscheduled = _traffic(8, 1, seed, scheduled=False, ticks=1500, against=True)
        assert unscheduled["r0"] >= 1400, unscheduled
        for urgent_after in (0.0, 40.0):
            scheduled = _traffic(8, 1, seed, scheduled=True, ticks=1500, against=True, urgent_after=urgent_after)
            assert max(scheduled.values()) <= urgent_after + 8 * 7 + 1, scheduled


# --- what the scenario check refuses -------------------------------------------------------


def test_every_shipped_scenario_meets_the_assumptions():
    for path in sorted(SCENARIOS.glob("*.yaml")):
        _navmap(load_scenario(path))  # raises ScenarioError otherwise


def _office(edit) -> Exception:
    data = yaml.safe_load((SCENARIOS / "office.yaml").read_text())
    edit(data)
    scenario = parse_scenario(data, file=str(SCENARIOS / "office.yaml"), base_dir=SCENARIOS)
    with pytest.raises(ScenarioError) as info:
        _navmap(scenario)
    return info.value


def test_the_check_refuses_a_location_in_a_lane_or_at_a_door_with_its_key_path():
    def lane(d):
        d["map"]["locations"]["B"]["center"] = [75, 30]  # in the westway
    e = _office(lane)
    assert "office.yaml: map.locations.B: its centre lies in the one-way lane" in str(e)

    def door(d):
        d["map"]["locations"]["D"]["center"] = [9, 38.5]  # next to D1
        d["map"]["locations"]["D"]["radius"] = 2
    e = _office(door)
    assert "map.locations.D:" in str(e) and "door D1" in str(e)


def test_the_check_refuses_a_graph_an_itinerary_cannot_go_on_from():
    def one_way_out(d):
        d["graph"]["nodes"]["X"] = [80, 50]
        d["graph"].setdefault("directed", []).append(["N10", "X"])
    e = _office(one_way_out)
    assert "graph: node X has no way back to node" in str(e)


def test_the_check_refuses_more_robots_than_the_locations_hold():
    cap = 4 * location_capacity(5, 1.25 + 0.25)

    def crowd(d):
        base = d["robots"][0]
        # in R6, 3.2 apart (clear of each other with the margins)
        d["robots"] = [dict(base, name=f"G{k}", start=[57 + (k % 14) * 3.2, 2.5 + 3.2 * (k // 14), 0])
                       for k in range(cap + 1)]
    e = _office(crowd)
    assert f"office.yaml: robots: {cap + 1} robots, but the locations hold at most {cap}" in str(e)
