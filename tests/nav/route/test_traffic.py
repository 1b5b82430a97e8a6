"""Traffic: narrow edges found from the map geometry, reservations one way at a time, waiting
outside the passage, detours around opposed passages, and no circular wait."""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml

from rvspec.nav.model.scenario import load_scenario, parse_scenario, scale_lengths
from rvspec.nav.model.world import World
from rvspec.nav.monitors import RouteMonitor, load_spec_module
from rvspec.nav.navigator import NavMap
from rvspec.nav.route.routes import RouteLayer
from rvspec.nav.route.traffic import Reservations, edge_key, narrow_edges, passing_width

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def _navmap(scenario):
    module = load_spec_module(scenario.route_spec, "specs.route", "properties", str(scenario.path))
    return NavMap(scenario, World.from_scenario(scenario), RouteMonitor(module, scenario.route_spec.names))


@pytest.fixture(scope="module")
def warehouse():
    return _navmap(load_scenario(SCENARIOS / "warehouse.yaml"))


def _two_halls(width: float, scale: float = 1.0):
    """Two 20 x 20 halls joined by a 30 long corridor of `width`, nodes in the halls only."""
    y0, y1 = 10 - width / 2, 10 + width / 2
    data = yaml.safe_load((SCENARIOS / "warehouse.yaml").read_text())
    data["map"] = {
        "bounds": [0, 0, 70, 20],
        "walls": [[[20, y1], [20, 20], [0, 20], [0, 0], [20, 0], [20, y0]],
                  [[20, y1], [50, y1]], [[20, y0], [50, y0]],
                  [[50, y1], [50, 20], [70, 20], [70, 0], [50, 0], [50, y0]]],
        "rooms": {"WESTBAY": [[0, 0], [20, 0], [20, 20], [0, 20]], "EASTBAY": [[50, 0], [70, 0], [70, 20], [50, 20]]},
        "locations": {"L1": {"center": [8, 15], "radius": 3}, "L2": {"center": [8, 5], "radius": 3},
                      "R1": {"center": [62, 15], "radius": 3}, "R2": {"center": [62, 5], "radius": 3}},
    }
    data["graph"] = {
        "nodes": {"L1": "location", "L2": "location", "R1": "location", "R2": "location",
                  "W": [14, 10], "E": [56, 10]},
        "twoway": [["L1", "W"], ["L2", "W"], ["R1", "E"], ["R2", "E"], ["W", "E"]],
    }
    data["robots"] = [{"name": "K1", "start": [4, 15, 90], "mission": "SHUTTLE_1"}]
    if scale != 1.0:
        data = scale_lengths(data, scale)
    return parse_scenario(data, file=str(SCENARIOS / "warehouse.yaml"), base_dir=SCENARIOS)


@pytest.mark.parametrize("scale", [1.0, 0.1])
def test_a_passage_is_narrow_below_the_passing_width_in_any_unit(scale):
    limit = passing_width(1.25, 0.25)
    for width, narrow in ((4.0, True), (limit - 0.2, True), (limit + 0.2, False)):
        scenario = _two_halls(width, scale)
        world = World.from_scenario(scenario)
        r = scenario.robots[0].radius
        found = narrow_edges(world, scenario.graph.edges, world.doors(r), r, scenario.planner.safety_margin)
        assert (frozenset(("W", "E")) in found) is narrow, (width, scale)
        assert len(found) == int(narrow)  # the edges within the halls are open


def test_the_warehouse_aisles_are_narrow_and_the_office_has_none(warehouse, office):
    aisles = {frozenset((f"A{k}W", f"A{k}E")) for k in range(4)}
    assert warehouse.narrow_edges == aisles
    assert _navmap(office).narrow_edges == frozenset()


def test_reservations_one_way_at_a_time_all_or_nothing():
    res = Reservations()
    east, west = ("W", "E"), ("E", "W")
    assert res.claim_ways({"E~W": east, "E~X": ("E", "X")}, "a")
    assert res.claim_ways({"E~W": east}, "b")  # the same way: followers share
    assert not res.claim_ways({"E~W": west}, "c")
    assert not res.claim_ways({"Q~R": ("Q", "R"), "E~W": west}, "c")  # all or nothing
    assert res.held_by("c") == [] and "Q~R" not in res.holders
    assert res.opposed({"E~W": west}, "c") and not res.opposed({"E~W": east}, "c")
    res.release_all("a")
    assert not res.claim_ways({"E~W": west}, "c")  # b still in it
    res.release("E~W", "b")
    assert res.claim_ways({"E~W": west}, "c")
    # first come first served; a stuck robot lets the head of the queue go first, once
    assert [res.line_up("E~W", r) for r in ("x", "y", "z")] == [0, 1, 2]
    assert res.others_waiting("E~W", "s") and not res.others_waiting("Q~R", "s")
    res.let_next_go("E~W", "s")  # s held the passage (out of the queue) and got stuck
    assert res.queue["E~W"] == ["x", "s", "y", "z"]
    res.leave("x")
    assert res.line_up("E~W", "s") == 0
    res.let_next_go("Q~R", "s")
    assert res.queue["Q~R"] == ["s"]


def _layer(navmap, name, route, index):
    layer = RouteLayer(navmap, name, 1.25, lambda *a, **k: None)
    layer.goal = route[-1]
    layer.leg_monitor = navmap.route_monitor.fresh()
    layer.set_route(route, "test", index=index)
    return layer


def _aisle(navmap, k):
    world = navmap.world
    # the aisle between the shelf blocks (x 20..60), as wide as the free width across it
    y = navmap.nodes[f"A{k}W"][1]
    return shapely.box(20, y - 3, 60, y + 3), world


def test_head_on_at_an_aisle_one_goes_the_other_waits_outside(warehouse):
    east = _layer(warehouse, "E1", ["L2", "WH", "A1W", "A1E", "EH", "R2"], 2)
    west = _layer(warehouse, "W1", ["R2", "EH", "A1E", "A1W", "WH", "L2"], 2)
    # both near their ends of aisle 1 (within the claim distance), E1 first
    west_end, east_end = (14, 17), (66, 17)
    assert east.target(*west_end)[0] == "A1W" and not east.waiting
    name, point, _ = west.target(*east_end)
    assert west.waiting == "back"
    aisle, world = _aisle(warehouse, 1)
    assert not aisle.buffer(1.25 + 0.25).contains(shapely.Point(point)), "it waits outside the aisle"
    assert world.wall_clearance(*point) >= warehouse.wait_clearance
    assert point[0] > 60 and name.startswith("wait@")
    # the eastbound robot goes through; at the far end it lets go and the other may enter
    x, y = warehouse.nodes["A1W"]
    east.advance(x, y, set())
    assert east.sub_goal == "A1E" and warehouse.reservations.holds("A1E~A1W", "E1")
    assert west.target(*east_end)[1] == point  # still waiting
    x, y = warehouse.nodes["A1E"]
    east.advance(x, y, set())
    # at the far end it keeps the aisle while it clears the way out, then lets go
    assert east.sub_goal == "EH" and warehouse.reservations.held_by("E1") == ["A1E~A1W"]
    east.release_if_away(x + 0.5 * warehouse.door_claim_distance, y)
    assert west.target(*east_end)[1] == point
    east.release_if_away(x + 1.1 * warehouse.door_claim_distance, y)
    assert not warehouse.reservations.held_by("E1")
    assert west.target(*east_end)[0] == "A1E" and not west.waiting
    warehouse.reservations.release_all("W1")
    warehouse.reservations.leave("W1")


def test_an_opposed_aisle_is_detoured_once_and_not_flipped_back(warehouse):
    east = _layer(warehouse, "E2", ["L2", "WH", "A1W", "A1E", "EH", "R2"], 2)
    west = _layer(warehouse, "W2", ["R2", "EH", "A1E", "A1W", "WH", "L2"], 2)
    east.target(14, 17)  # E2 holds aisle 1 going east
    x, y = 66, 17
    before = warehouse.routes.length(west.route[west.index - 1:])
    assert west.detour(x, y, now=10.0, hold=16.0)
    assert ("A1E", "A1W") not in zip(west.route, west.route[1:], strict=False)
    g = warehouse.routes.graph
    assert warehouse.routes.length(west.route) <= before + g.edges["A1E", "A1W"]["length"] + 1e-9
    # the new route's aisle is opposed too (E2 turns into it): A1 is still avoided, so W2
    # does not flip back to it while the hold lasts
    aisle = next(e for e in zip(west.route, west.route[1:], strict=False) if frozenset(e) in warehouse.narrow_edges)
    warehouse.reservations.claim_ways({edge_key(*aisle): (aisle[1], aisle[0])}, "E3")
    west.detour(x, y, now=12.0, hold=16.0)
    assert ("A1E", "A1W") not in zip(west.route, west.route[1:], strict=False)
    for r in ("E2", "W2", "E3"):
        warehouse.reservations.release_all(r)
        warehouse.reservations.leave(r)


def test_no_circular_wait_among_random_claims(warehouse):
    # robots at random places on random routes through the aisles, stepped in random order:
    # a robot waits only while holding nothing, so the wait-for graph has no cycle
    rng = random.Random(4)
    nodes = warehouse.nodes
    routes = [["L1", "WH", f"A{k}W", f"A{k}E", "EH", "R1"] for k in range(4)]
    routes += [list(reversed(r)) for r in routes]
    navmap = _navmap(load_scenario(SCENARIOS / "warehouse.yaml"))
    seen_waits = 0
    for _trial in range(30):
        navmap.reservations = Reservations()
        layers = [_layer(navmap, f"R{i}", rng.choice(routes), 2) for i in range(6)]
        for _ in range(40):
            layer = rng.choice(layers)
            a, b = layer.route[layer.index - 1], layer.sub_goal
            t = rng.random()
            x, y = (nodes[a][0] + t * (nodes[b][0] - nodes[a][0]), nodes[a][1] + t * (nodes[b][1] - nodes[a][1]))
            if rng.random() < 0.3 and not layer.waiting:
                x, y = nodes[b]
            layer.advance(x, y, set())
            if layer.route:
                layer.target(x, y)
                layer.release_if_away(x, y)
            res = navmap.reservations
            waits = {}
            for other in layers:
                if other.waiting:
                    assert not res.held_by(other.name), "a waiting robot holds nothing"
                    run, _ = other.narrow_run()
                    waits[other.name] = {h for a, b in run for h in res.holders.get(edge_key(a, b), ())}
            for blockers in waits.values():
                assert not any(b in waits for b in blockers), "who it waits for is not waiting"
            seen_waits += len(waits)
    assert seen_waits > 50  # the check was exercised


def test_replanning_when_stuck_does_not_flip_between_two_routes(warehouse):
    layer = _layer(warehouse, "F1", ["L2", "WH", "A1W", "A1E", "EH", "R2"], 2)
    assert layer.replan(now=0.0, hold=16.0)
    first = layer.route[layer.index]
    assert first != "A1W"
    layer.index = layer.route.index(first)
    assert layer.replan(now=4.0, hold=16.0)
    # blocked on the second way too: not back to the first within the hold
    assert layer.route[layer.index] not in ("A1W", first)
    # once the hold is over the first way is open again
    layer.route, layer.index = ["L2", "WH", "A3W", "A3E", "EH", "R2"], 2
    layer.replan(now=30.0, hold=16.0)
    assert layer.route[layer.index] in ("A1W", "A2W")
    warehouse.reservations.release_all("F1")


def test_a_crowded_waypoint_counts_as_passed_near_it_with_a_clear_way_on(warehouse):
    r = warehouse.waypoint_radius
    layer = _layer(warehouse, "H1", ["L2", "WH", "A0W", "A0E", "EH", "R2"], 1)
    wx, wy = warehouse.nodes["WH"]
    layer.advance(wx + 2.2 * r, wy, set())  # too far from the hub
    assert layer.sub_goal == "WH"
    layer.advance(wx + 1.2 * r, wy, set())  # near it, the way to A0W clear
    assert layer.sub_goal == "A0W"
    # near A2W but with a shelf block between the robot and A2E: not passed
    layer = _layer(warehouse, "H2", ["L1", "WH", "A2W", "A2E", "EH", "R1"], 2)
    ax, ay = warehouse.nodes["A2W"]
    assert warehouse.reservations.claim_ways({"A2E~A2W": ("A2W", "A2E")}, "H2")
    layer.advance(ax, ay - 1.4 * r, set())
    assert layer.sub_goal == "A2W"
    layer.advance(ax + 1.2 * r, ay, set())
    assert layer.sub_goal == "A2E"
    for name in ("H1", "H2"):
        warehouse.reservations.release_all(name)
        warehouse.reservations.leave(name)


def test_a_robot_with_no_place_to_wait_follows_the_holders_going_its_way():
    # office8: robots queueing for door D2 from the one-way lane under it (no place to wait
    # off the lanes) stood in the way of the robots holding D2 going their way, which the
    # robot heading the queue (coming out of R2) waited for: nobody moved for 550 s
    office = _navmap(load_scenario(SCENARIOS / "office.yaml"))
    res = office.reservations
    lane_spot = (74.0, 31.8)  # in the westway, under D2, within the claim distance
    holder = _layer(office, "H", ["N10", "D2", "B"], 1)
    assert holder.target(71.0, 31.8)[0].startswith("D2") and not holder.waiting
    assert res.holds("D2", "H")
    res.line_up("D2", "Q")  # comes out of R2: first in the queue
    follower = _layer(office, "J", ["N10", "D2", "B"], 1)
    follower.target(*lane_spot)
    assert follower._wait_point(office.doors["D2"], follower.passage[1], 1) is None, "no place off the lanes"
    assert not follower.waiting and res.holds("D2", "J"), "it follows the holder through"
    assert res.queue["D2"][0] == "Q", "the queue keeps its order"
    # the door free, the robot heading the queue goes first: the same robot waits
    res.release_all("H")
    res.release_all("J")
    later = _layer(office, "K", ["N10", "D2", "B"], 1)
    later.target(*lane_spot)
    assert later.waiting == "here" and not res.holds("D2", "K")


def test_a_door_onto_a_lane_is_claimed_and_waited_for_in_a_bay_off_the_lane():
    # D2 opens onto the westway, where no robot may wait: a robot coming along the lane from
    # N10 claims D2 at N10 and waits there, off the lanes, while robots come out of R2
    office = _navmap(load_scenario(SCENARIOS / "office.yaml"))
    res, world = office.reservations, office.world
    inbound = _layer(office, "I", ["D6B", "N10", "D2", "B"], 1)
    outbound = _layer(office, "O", ["B", "D2", "N08"], 1)
    assert inbound.bay_door() == 2 and inbound.waits_back(2)
    assert not outbound.waits_back(1), "the room side of D2 has a place to wait"
    for route in (["N12", "D1", "D"], ["N08", "D6A", "A"], ["N11", "D6B", "A"], ["A", "D6B", "N10"]):
        layer = _layer(office, "X", route, 1)
        assert not any(layer.waits_back(j) for j in range(len(route))), route
    assert outbound.target(72.5, 40.0)[0].startswith("D2") and res.holds("D2", "O")
    bay = (93.0, 29.5)  # near N10, east of the lanes
    name, point, _ = inbound.target(*bay)
    assert inbound.waiting == "back" and not res.held_by("I")
    assert world.lane_code(np.array([point[0]]), np.array([point[1]]))[0] == 0, "off the lanes"
    assert world.wall_clearance(*point) >= office.wait_clearance
    assert name.startswith("wait@") and math.dist(point, office.nodes["N10"]) < office.door_release_distance
    # out of R2 and clear of D2: the inbound robot claims D2 at the bay, not in the lane,
    # and keeps the claim on its way from N10 to the door (farther than the release distance)
    res.release_all("O")
    assert inbound.target(*bay)[0] == "N10" and not inbound.waiting and res.holds("D2", "I")
    inbound.advance(*office.nodes["N10"], set())
    assert inbound.sub_goal == "D2"
    x, y = office.nodes["N10"]
    assert math.dist((x, y), office.doors["D2"].position) > office.door_release_distance
    inbound.release_if_away(x, y)
    assert res.holds("D2", "I")
    # a robot coming out of R2 now waits in R2
    again = _layer(office, "P", ["B", "D2", "N08"], 1)
    again.target(72.5, 40.0)
    assert again.waiting == "back" and not res.held_by("P")


def test_a_robot_crosses_from_a_bay_only_behind_the_robots_already_in_the_door():
    # The notch under D2 takes one robot at a time, and a robot in the westway cannot turn
    # back: a robot crossing from the bay at N10 while another going the same way is still on
    # its way to the door would push that one past the notch (office8 seed 2: 124.4 s). So
    # the second waits in the bay until the robots holding D2 its way are in the door.
    office = _navmap(load_scenario(SCENARIOS / "office.yaml"))
    res = office.reservations
    first = _layer(office, "F", ["D6B", "N10", "D2", "B"], 1)
    second = _layer(office, "S", ["D6B", "N10", "D2", "B"], 1)
    bay = (93.0, 29.5)  # near N10, east of the lanes
    assert first.target(*bay)[0] == "N10" and res.holds("D2", "F")
    second.target(*bay)
    assert second.waiting == "back" and not res.holds("D2", "S"), "F holds D2 and is not in it"
    first.advance(*office.nodes["N10"], set())
    assert first.sub_goal == "D2"
    # F in the notch, nearer the door than the approach point: in the door's passage
    first.target(72.5, 35.3 - 0.9 * first.door_offset)
    assert first.passage[2] == 1 and res.entered["D2"] == {"F"}
    assert second.target(*bay)[0] == "N10" and not second.waiting and res.holds("D2", "S")
    # a release forgets that it was in
    res.release("D2", "F")
    assert res.entered["D2"] == set() and not res.before(["D2"], "S")


def test_a_robot_backing_off_in_a_lane_is_not_sent_against_it(office):
    # in the westway between N10 and D2, heading for D2: the nearest node in sight is N10,
    # behind it against the lane; backing off goes on the lane's way (N08)
    navmap = _navmap(office)
    here = (80.0, 31.6)
    assert navmap.nearest_node(*here, exclude="D2") == "N10"
    assert navmap.nearest_by_way(*here, exclude="D2") == "N08"


def test_a_robot_past_its_door_in_a_lane_gives_it_up_and_rejoins(office):
    # from the bay at N10 along the westway to D2, it missed the turn into the door and is now
    # west of it: it cannot turn back in the lane, so it releases D2 (robots in R2 wait for it)
    # and takes a new route from the next node on the lane's way
    navmap = _navmap(office)
    res = navmap.reservations
    layer = _layer(navmap, "L", ["D6B", "N10", "D2", "B"], 1)
    layer.target(92.0, 30.0)
    assert res.holds("D2", "L")
    layer.advance(*navmap.nodes["N10"], set())
    assert layer.sub_goal == "D2"
    layer.target(80.0, 32.5)  # on its way, still in the lane east of the door
    assert not layer.rejoin(80.0, 32.5) and res.holds("D2", "L")
    assert not layer.rejoin(72.5, 33.0)  # at the door
    assert layer.rejoin(63.0, 30.5), "west of the door, its way back is a whole loop"
    assert not res.held_by("L")
    assert layer.route[0] == "N08" and layer.route[-2:] == ["D2", "B"] and "N10" in layer.route


def test_a_replan_does_not_use_a_door_as_a_corner(office):
    # stuck on N12 -> D4, the shortest way round is N12 D1 D4: into R1 through D1 and out
    # again, waiting in the door for the robots coming out; there is no other way, so the
    # re-plan fails (the robot backs off and comes again) rather than take that one
    navmap = _navmap(office)
    layer = _layer(navmap, "C", ["N14", "N12", "D4", "D5", "C"], 2)
    assert layer.turns_back_at_a_door(["N12", "D1", "D4"])
    assert not layer.turns_back_at_a_door(["D", "D1", "D4", "D5", "C"])
    assert not layer.turns_back_at_a_door(["N10", "D2", "B"])
    assert not layer.replan(now=0.0, hold=16.0)
    assert layer.route == ["N14", "N12", "D4", "D5", "C"]
