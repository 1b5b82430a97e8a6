"""The route layer: simple paths over the connectivity graph, shortest first, checked by the
route monitor; the first route the monitor accepts gives the robot its sub-goals
(`RoutePlanner`), followed and passed door by door and narrow edge by narrow edge, taking turns
through `traffic.Reservations` in the order of the shared `schedule.Schedule` (`RouteLayer`)."""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np

from rvspec.nav.model.scenario import GraphSpec
from rvspec.nav.model.world import Door
from rvspec.nav.route.schedule import DOOR, EDGE, NODE, WAIT, Conflict, Itinerary, Slot
from rvspec.nav.route.traffic import edge_key


def build_graph(graph: GraphSpec) -> nx.DiGraph:
    """The directed graph with Euclidean edge lengths as `length`; a graph from GeoJSON (or
    made from the map) also gives each node its `metadata` and each edge its `properties`."""
    g = nx.DiGraph()
    for name, pos in graph.nodes.items():
        g.add_node(name, pos=pos, metadata=graph.metadata(name))
    for a, b in graph.edges:
        g.add_edge(a, b, length=math.dist(graph.nodes[a], graph.nodes[b]),
                   properties=graph.edge_properties.get((a, b), {}))
    return g


def route_length(g: nx.DiGraph, route: list[str]) -> float:
    return sum(g.edges[a, b]["length"] for a, b in itertools.pairwise(route))


class RoutePlanner:
    """Yen's k-shortest simple paths (networkx) filtered by a route monitor.

    `checker` has `accepts(nodes, monitor=None) -> bool` (see monitors.RouteMonitor); routes are
    fed to it one node per step, from a fresh monitor or after `monitor`'s past.
    """

    def __init__(self, graph: GraphSpec, checker, max_routes: int = 200):
        self.graph = build_graph(graph)
        self.checker = checker
        self.max_routes = max_routes
        self.rejected: dict[tuple[str, str], int] = {}
        self._cache: dict[tuple[str, str], list[str] | None] = {}

    def plan(self, source: str, target: str, monitor=None) -> list[str] | None:
        """The shortest simple route source -> target the monitor accepts, or None."""
        key = (source, target)
        if monitor is None and key in self._cache:
            return self._cache[key]
        route = None
        rejected = 0
        if source == target:
            route = [source] if self.checker.accepts([source], monitor) else None
        else:
            try:
                paths = nx.shortest_simple_paths(self.graph, source, target, weight="length")
                for path in itertools.islice(paths, self.max_routes):
                    if self.checker.accepts(path, monitor):
                        route = path
                        break
                    rejected += 1
            except nx.NetworkXNoPath:
                route = None
        if monitor is None:
            self._cache[key] = route
            self.rejected[key] = rejected
        return route

    def length(self, route: list[str]) -> float:
        return route_length(self.graph, route)

    def cost(self, source: str, target: str) -> float | None:
        """The length of the accepted route source -> target, None if there is none."""
        route = self.plan(source, target)
        return None if route is None else self.length(route)


def _wait_name(point: tuple[float, float]) -> str:
    """The distance field name of a wait point: the point itself, since the same door, side
    and place give different points for robots that came from different ways (the fields are
    cached by name; the wait points are finitely many)."""
    return f"wait@{point[0]:.9g},{point[1]:.9g}"


class RouteLayer:
    """One robot's route: the accepted route to its goal, the current sub-goal, and how it
    takes turns: doors (passed through a point on each side, one way at a time) and narrow
    edges (taken one way at a time, entered only with a claim, waited for off the way).

    Interface: `set_goal(goal, source)` plans the route; `advance(x, y, inside)` moves past
    the sub-goals the robot has reached; `target(x, y)` gives the point the trajectory layer
    steers to now, or None at the end of the route.
    """

    def __init__(self, navmap, name: str, radius: float, emit, max_speed: float = 1.0):
        self.map = navmap
        self.name = name
        self.emit = emit
        self.now = 0.0  # the time of the control step (set by the navigator)
        # the speed the itinerary's windows are worked out with: measured over the routes
        # driven (length over time, waits and detours included), from half the top speed
        self.max_speed = max_speed
        self.speed = 0.5 * max_speed
        self._leg: tuple[float, float] | None = None  # (start time, route length) of the route
        self.wait_at: tuple[float, float] | None = None  # the waiting place while waiting
        self._here = False  # whether wait_at is where it stopped (no place off the lanes)
        self.wait_until = 0.0  # when the wait is expected to end (the blockers' windows)
        self._conflicts: set[tuple[str, str]] = set()  # (robot yielded to, resource) reported
        spec = navmap.planner
        self.door_offset = radius + spec.safety_margin + navmap.door_clearance
        self.footprint = radius + spec.safety_margin  # the robot with its margin
        self.route: list[str] = []
        self.index = 0  # of the current sub-goal in route
        self.leg_monitor = None  # route monitor state of the current leg (real visits)
        self.passage: tuple | None = None  # (door, side, phase) while the sub-goal is a door
        self.waiting: bool | str = False  # for a door another robot passes: "here" or "back"
        self.goal: str | None = None
        self.violations = 0
        self.changed = False  # set when the sub-goal changes (the navigator resets its progress)
        # edges re-planned away from, and until when a re-plan avoids them (no flip-flop)
        self.avoid: dict[tuple[str, str], float] = {}
        # the door or narrow edge just passed, and the point (its door, its exit node) the robot
        # must get clear of before robots going the other way may claim it: they would drive
        # at its way out while it still stands there
        self.clearing: tuple[str, tuple[float, float]] | None = None

    @property
    def sub_goal(self) -> str | None:
        return self.route[self.index] if self.route else None

    def set_goal(self, goal: str, source: str) -> bool:
        """Plan the route to `goal` from graph node `source`; whether there is one."""
        route = self.map.routes.plan(source, goal)
        self.goal = goal
        if route is None:
            self.set_route([], "goal")
            return False
        self.leg_monitor = self.map.route_monitor.fresh()
        self.set_route(route, "goal")
        self._leg = (self.now, self.map.routes.length(route))
        return True

    def set_route(self, route: list[str], reason: str, index: int = 0) -> None:
        self.route = route
        self.index = index
        self.passage = None
        self.changed = True
        self.map.reservations.release_all(self.name)
        self.clearing = None
        self.wait_at, self._here = None, False
        if route:
            self.emit("route", reason=reason, goal=self.goal, route=route,
                      length=round(self.map.routes.length(route), 3))

    def advance(self, x: float, y: float, inside: set[str]) -> None:
        """Step past every sub-goal reached; each reached node is a visit for the route
        monitor (violations are reported as events)."""
        while self.route and self._reached(x, y, self.sub_goal, inside):
            node = self.sub_goal
            if self.index > 0 and frozenset((self.route[self.index - 1], node)) in self.map.narrow_edges:
                # through a narrow edge once at its far end (out of the passage, in the open);
                # the last of a run is kept until the robot is clear of its end
                key = edge_key(self.route[self.index - 1], node)
                nxt = self.route[self.index + 1] if self.index + 1 < len(self.route) else None
                if nxt is not None and frozenset((node, nxt)) in self.map.narrow_edges:
                    self.map.reservations.release(key, self.name)
                else:
                    self._clear(key, self.map.nodes[node])
            bad = self.map.route_monitor.violations(self.leg_monitor, node)
            if bad:
                self.violations += len(bad)
                self.emit("violation", layer="route", properties=bad, node=node)
            if self.index + 1 >= len(self.route):
                self.route = []  # the goal location itself; the mission layer moves on
                self._measure_speed()
                break
            self.index += 1
            self.changed = True

    def target(self, x: float, y: float) -> tuple[str, tuple[float, float], float] | None:
        """The point to steer to now: (field name, point, reach radius); None without route."""
        node = self.sub_goal
        if node is None:
            return None
        door = self.map.doors.get(node)
        if door is None:
            self.waiting = False
            turn = self._edge_turn(x, y)
            if turn is None:
                turn = self._bay_turn(x, y)
            if turn is not None:
                return turn
            self.wait_at, self._here = None, False
            return node, self.map.nodes[node], self.map.waypoint_radius
        if self.passage is None or self.passage[0] != node:
            self.passage = (node, self._approach_side(x, y, door), 0)
        _, side, phase = self.passage
        section = self.section()
        res = self.map.reservations
        holds = all(res.holds(d, self.name) for d in section)
        queued = self.name in res.queue.get(node, ())
        away = math.dist((x, y), door.position)
        # a robot heading for a door others pass the other way joins the queue well before it
        # (within the release distance) and waits at its place, off the way out of the door
        opposed = any(res.holders.get(d) and res.tag[d] != (node, side) for d in section)
        near = away <= self.map.door_claim_distance or queued or (
            opposed and away <= self.map.door_release_distance)
        place = 0
        wait = ()  # the wait point, once looked up
        if not holds and near and phase == 0:
            # on its turn (`_turn`): first come, first served at the door's queue, except that
            # urgent robots go before the robots they outrank, here and at every resource
            place = res.line_up(node, self.name)
            turn = self._turn(node, {d: (node, side) for d in section})
            if turn and res.claim(section, self.name, (node, side)):
                holds = True
                res.leave(self.name)
                self._conflicts.clear()
            elif (not turn and res.held_going(node, (node, side), self.name)
                  and (wait := self._wait_point(door, side, place)) is None
                  and res.claim(section, self.name, (node, side))):
                # (Kept under the schedule, docs/traffic.md.) No place to wait off the lanes:
                # waiting here would stand in the way of the
                # robots holding the door going this robot's way, which the robots ahead in
                # the queue (going the other way) wait for anyway; so it follows them. This
                # adds no wait (it holds nothing it waits for) and passes nobody going its
                # way; the queue keeps its order for the others.
                holds = True
                res.leave(self.name)
        self.waiting = phase == 0 and not holds and near
        if self.waiting:
            self._clear(None)
            if wait == () or wait is not None:
                wait = self._free_wait_point(door, side, place)
            if wait is None:
                return self._wait_here(x, y, f"{node}{side:+d}@wait")
            self.waiting = "back"
            self.wait_at, self._here = wait, False
            return _wait_name(wait), wait, 0.0
        self.wait_at, self._here = None, False
        # Steered to one point after another, the trajectory layer slows for each as for a
        # stop (its goal term scores where a rollout ends), which made every door a crawl
        # through two points 4.5 dm apart. So a robot holding the door that can go straight
        # through steers to the point behind it from afar and, once in the door, on to the
        # next node where the way there is straight, clear and off the one-way lanes (else to
        # the exit point, so it comes out straight before turning into a lane). The phases
        # keep their meaning for the traffic rules: the passage starts at the approach
        # point's distance from the door, as before.
        exit_point = door.side_point(-side, self.door_offset)
        if phase == 0 and holds and self._straight_through(x, y, door, side, exit_point):
            if door.offset(x, y) * side <= self.door_offset:
                self.passage = (node, side, 1)
                self.map.reservations.enter(node, self.name)
                self.changed = True
                phase = 1
            else:
                return f"{node}{-side:+d}@{self.door_offset:.6g}", exit_point, self.map.door_point_radius
        if phase == 1 and self.index + 1 < len(self.route):
            nxt = self.route[self.index + 1]
            if self.map.open_way(exit_point, self.map.nodes[nxt], self.footprint):
                return nxt, self.map.nodes[nxt], self.map.waypoint_radius
        side = side if phase == 0 else -side
        return (f"{node}{side:+d}@{self.door_offset:.6g}", door.side_point(side, self.door_offset),
                self.map.door_point_radius)

    # --- the schedule ----------------------------------------------------------------

    def _turn(self, first: str, ways: dict[str, tuple]) -> bool:
        """Whether it is this robot's turn to claim `ways` (resource -> way through), queued
        for at `first`: no robot queued there goes before it (urgent and outranking it), it
        is first in the queue or urgent itself, and no robot that goes before it has an
        itinerary through one of the resources another way within the claim's window (the
        conflicts are reported; the robot waits, its itinerary re-planned around them)."""
        sch, res = self.map.schedule, self.map.reservations
        queue = res.queue.get(first, [])
        if any(sch.goes_before(r, self.name, self.now) for r in queue):
            return False
        if queue and queue[0] != self.name and not sch.urgent(self.name, self.now):
            return False  # first come, first served among the robots that are not urgent
        found = sch.blockers(self.name, ways, self.now, self.now + self._pass_time(ways))
        if found:
            self._report(found)
            return False
        return True

    def _pass_time(self, ways) -> float:
        """How long this robot expects to hold `ways` from now: to the end of its last
        window on them, at least the way into a door and out again at its speed."""
        least = 2 * self.map.door_claim_distance / self.speed
        it = self.map.schedule.itineraries.get(self.name)
        ends = [s.end for s in it.slots if s.resource in ways] if it is not None else []
        return max([least] + [e - self.now for e in ends])

    def _report(self, found: list[Conflict]) -> None:
        """`conflict` and `negotiation` events for conflicts not reported since the robot's
        last claim; the expected end of the wait."""
        self.wait_until = max(c.theirs[1] for c in found)
        for c in found:
            key = (c.over, c.resource)
            if key in self._conflicts:
                continue
            self._conflicts.add(key)
            self.emit("conflict", resource=c.resource, over=c.over,
                      window=[round(t, 2) for t in c.window], theirs=[round(t, 2) for t in c.theirs])
            self.emit("negotiation", outcome="wait", yields_to=c.over, resource=c.resource,
                      until=round(c.theirs[1], 2), ranking=self.map.schedule.ranking())

    def _wait_here(self, x: float, y: float, name: str) -> tuple[str, tuple[float, float], float]:
        """Stop where it is (no place to wait off the lanes); its waiting place is where it
        began to wait (it comes to rest a little farther on)."""
        if not self._here:
            self.wait_at, self._here = (x, y), True
        self.waiting = "here"
        return name, (x, y), 0.0

    def _free_wait_point(self, door, side: int, place: int) -> tuple[float, float] | None:
        """The wait point for `place` in `door`'s queue, or the next ones out (up to two
        more) if another robot already waits there: waiting places are resources too (two
        queues can share a spot, as at a hub between passages)."""
        first = self._wait_point(door, side, place)
        point = first
        for k in range(place + 1, place + 3):
            if point is None or self.map.schedule.waiting_place_taken(self.name, point, self.now) is None:
                break
            point = self._wait_point(door, side, k)
        if point is None or self.map.schedule.waiting_place_taken(self.name, point, self.now) is not None:
            return first
        return point

    def _measure_speed(self) -> None:
        """At the end of a route: the speed it was driven at (length over time) averaged in."""
        if self._leg is None:
            return
        start, length = self._leg
        self._leg = None
        if self.now > start and length > 0:
            driven = min(self.max_speed, max(0.1 * self.max_speed, length / (self.now - start)))
            self.speed = 0.5 * (self.speed + driven)

    def itinerary(self, x: float, y: float) -> Itinerary:
        """What this robot expects to hold from now on: its waiting place while it waits,
        then every node, door (tagged as its section is claimed) and narrow edge of the rest
        of its route, each with a window from the straight distances at its measured speed;
        a door's or edge's window opens the claim distance before it and closes once the
        robot is that far past (the clearing)."""
        m, now, speed = self.map, self.now, self.speed
        lead = m.door_claim_distance / speed
        slots = []
        t = now
        if self.waiting and self.wait_at is not None:
            t = max(now + lead, self.wait_until)
            slots.append(Slot(_wait_name(self.wait_at), WAIT, None, now, t, self.wait_at))
        pos = (x, y)
        tag = None  # the way of the door section the route is in
        for i in range(self.index, len(self.route)):
            node = self.route[i]
            at = m.nodes[node]
            arrive = t + math.dist(pos, at) / speed
            prev = self.route[i - 1] if i > 0 else None
            if prev is not None and frozenset((prev, node)) in m.narrow_edges:
                slots.append(Slot(edge_key(prev, node), EDGE, (prev, node), t - lead, arrive + lead))
            door = m.doors.get(node)
            if door is not None:
                if tag is None or prev not in m.doors or frozenset((prev, node)) not in m.narrow:
                    if i == self.index and self.passage is not None and self.passage[0] == node:
                        side = self.passage[1]
                    else:
                        side = self._approach_side(*pos, door, i)
                    tag = (node, side)
                slots.append(Slot(node, DOOR, tag, arrive - lead, arrive + lead))
            else:
                tag = None
                slots.append(Slot(node, NODE, None, arrive, arrive))
            t, pos = arrive, at
        return Itinerary(self.name, tuple(slots), now, self.goal if self.route else None)

    def publish(self, x: float, y: float) -> None:
        """Put this robot's itinerary in the shared schedule; a `schedule` event when its
        resources changed (a new route, a sub-goal passed, a wait begun or over)."""
        it = self.itinerary(x, y)
        if self.map.schedule.publish(it):
            self.emit("schedule", goal=it.ends_at, speed=round(self.speed, 3),
                      itinerary=[[s.resource, s.kind, round(s.start, 1), round(s.end, 1)] for s in it.slots],
                      waiting=None if not self.waiting else [round(c, 2) for c in self.wait_at or ()])

    def _straight_through(self, x: float, y: float, door, side: int, exit_point) -> bool:
        """Whether the robot, in front of `door` on its `side` within the claim distance, has
        a straight way as wide as its footprint to the door's exit point."""
        if not 0.0 <= door.offset(x, y) * side <= self.map.door_claim_distance:
            return False
        return self.map.clear_way((x, y), exit_point, self.footprint)

    def _wait_point(self, door, side: int, place: int, came: str | None = None) -> tuple[float, float] | None:
        """Where the robot `place`-th in the queue of `door` waits: on its own side, off the
        door's axis (so the robot coming out has its way clear), farther out the later it
        came; None if that spot is in a one-way lane or too near a wall (it then stops where
        it is)."""
        m = self.map
        out = m.door_wait_distance + place * m.queue_spacing
        base = door.side_point(side, out)
        tangent = (-door.normal[1], door.normal[0])
        # robots coming out of the door tend to head where this one came from: wait on the
        # side away from that (else on the side with more room)
        if came is None and self.index > 0:
            came = self.route[self.index - 1]
        came = m.nodes[came] if came is not None else None
        best, best_value = None, -math.inf
        for lateral in (m.queue_spacing, -m.queue_spacing):
            p = (base[0] + lateral * tangent[0], base[1] + lateral * tangent[1])
            clear = m.world.wall_clearance(*p)
            inside = m.world.bounds[0] < p[0] < m.world.bounds[2] and m.world.bounds[1] < p[1] < m.world.bounds[3]
            if (not inside or clear < m.wait_clearance or not m.in_sight(p, base)
                    or m.world.lane_code(np.array([p[0]]), np.array([p[1]]))[0]):
                continue
            value = clear if came is None else math.dist(p, came) + 1e-3 * clear
            if value > best_value:
                best, best_value = p, value
        return best

    def narrow_run(self) -> tuple[list[tuple[str, str]], bool]:
        """The narrow edges (`NavMap.narrow_edges`) the robot is on or takes next, in route
        order, as one run to claim at once; and whether it has entered the run."""
        r, i = self.route, self.index
        if not r:
            return [], False
        narrow = self.map.narrow_edges
        entered = i > 0 and frozenset((r[i - 1], r[i])) in narrow
        start = i - 1 if entered else i
        run = []
        for a, b in itertools.pairwise(r[start:]):
            if frozenset((a, b)) not in narrow:
                break
            run.append((a, b))
        return run, entered

    def _edge_turn(self, x: float, y: float) -> tuple[str, tuple[float, float], float] | None:
        """For a robot about to take a run of narrow edges: claim the run when near its
        entry (head of the queue, nobody going the other way), else the point to wait at;
        None when it may go on (it holds the run, or is not near it yet)."""
        run, entered = self.narrow_run()
        if not run:
            return None
        res = self.map.reservations
        ways = {edge_key(a, b): (a, b) for a, b in run}
        if all(res.holds(k, self.name) for k in ways):
            return None
        if entered:
            # inside without a claim (a route that starts inside): claim what it can, and go
            # on either way, since waiting inside would block the passage for everyone
            res.claim_ways(ways, self.name)
            return None
        first = edge_key(*run[0])
        entry = self.map.nodes[run[0][0]]
        away = math.dist((x, y), entry)
        queued = self.name in res.queue.get(first, ())
        near = away <= self.map.door_claim_distance or queued or (
            res.opposed(ways, self.name) and away <= self.map.door_release_distance)
        if not near:
            return None
        place = res.line_up(first, self.name)
        if self._turn(first, ways) and res.claim_ways(ways, self.name):
            res.leave(self.name)
            self._conflicts.clear()
            return None
        self._clear(None)
        # wait as for a door at the entry whose far side is the passage
        wait = self._free_wait_point(self._mouth(run[0][0], run[0][1]), -1, place)
        if wait is None:
            return self._wait_here(x, y, f"{first}@wait")
        self.waiting = "back"
        self.wait_at, self._here = wait, False
        return _wait_name(wait), wait, 0.0

    def _mouth(self, entry: str, beyond: str) -> Door:
        """Node `entry` seen as a door whose far side (-1 is the near one) is the way on to
        `beyond`: where to wait before going from one to the other."""
        a, b = self.map.nodes[entry], self.map.nodes[beyond]
        length = math.dist(a, b)
        return Door(entry, a, ((b[0] - a[0]) / length, (b[1] - a[1]) / length), 0.0)

    # Kept under the schedule (docs/traffic.md): the bay is the waiting place of a door whose
    # side opens onto a one-way lane, and the schedule needs a waiting place off the lanes.
    def waits_back(self, index: int) -> bool:
        """Whether the door at route `index` is waited for at the route node before it (a
        *bay*): the door's side the robot comes from has no place to wait (it opens onto a
        one-way lane, as D2), and that node, not a door, has one on the way in from it. The
        robot then claims the door's section there and, once it holds it, crosses the lane
        to the door without stopping; without a claim it waits in the bay, off the lane.
        Read off the geometry once per door, side and node."""
        r = self.route
        if index <= 0 or index >= len(r) or r[index] not in self.map.doors or r[index - 1] in self.map.doors:
            return False
        door, before = self.map.doors[r[index]], r[index - 1]
        side = self._approach_side(*self.map.nodes[before], door, index)
        key = (r[index], side, before)
        bay = self.map.bays.get(key)
        if bay is None:
            bay = self.map.bays[key] = (self._wait_point(door, side, 0, came=before) is None
                                        and self._wait_point(self._mouth(before, r[index]), -1, 0) is not None)
        return bay

    def bay_door(self) -> int | None:
        """The route index of the door ahead waited for at the current sub-goal (see
        `waits_back`), or None."""
        i = self.index
        if not self.route or self.sub_goal in self.map.doors or not self.waits_back(i + 1):
            return None
        return i + 1

    def _bay_turn(self, x: float, y: float) -> tuple[str, tuple[float, float], float] | None:
        """For a robot heading for a bay (`bay_door`): claim the door's section when near
        the bay (head of the door's queue, nobody going the other way, and the robots going
        its way already in the door), else the point in the bay to wait at; None when it may
        go on."""
        j = self.bay_door()
        if j is None:
            return None
        res = self.map.reservations
        name = self.route[j]
        section = self.section(j)
        if all(res.holds(d, self.name) for d in section):
            return None
        side = self._approach_side(x, y, self.map.doors[name], j)
        away = math.dist((x, y), self.map.nodes[self.sub_goal])
        queued = self.name in res.queue.get(name, ())
        opposed = any(res.holders.get(d) and res.tag[d] != (name, side) for d in section)
        near = away <= self.map.door_claim_distance or queued or (
            opposed and away <= self.map.door_release_distance)
        if not near:
            return None
        place = res.line_up(name, self.name)
        # The way from a bay into its door takes one robot at a time (under D2, a notch of the
        # westway that a robot must turn into slowly, and in a lane it cannot turn back): a
        # robot crossing behind another that is not in the door yet pushes it past the door
        # (its holding copy leaves the one ahead nothing admissible but to drive on), which
        # then goes round the whole loop. So a robot crosses only behind robots already in it.
        if self._turn(name, {d: (name, side) for d in section}) and not res.before(section, self.name) \
                and res.claim(section, self.name, (name, side)):
            res.leave(self.name)
            self._conflicts.clear()
            return None
        self._clear(None)
        wait = self._free_wait_point(self._mouth(self.sub_goal, name), -1, place)
        if wait is None:
            return self._wait_here(x, y, f"{name}@bay")
        self.waiting = "back"
        self.wait_at, self._here = wait, False
        return _wait_name(wait), wait, 0.0

    def section(self, index: int | None = None) -> tuple[str, ...]:
        """The doors to claim together at the current sub-goal (a door), or at the door at
        route `index`: it, and the doors that follow it on the route through narrow passages
        (`NavMap.narrow`), so that a robot enters a one-lane passage only when it may also
        leave it at the far end."""
        index = self.index if index is None else index
        doors = [self.route[index]]
        for a, b in zip(self.route[index:], self.route[index + 1:], strict=False):
            if frozenset((a, b)) not in self.map.narrow:
                break
            doors.append(b)
        return tuple(doors)

    def _approach_side(self, x: float, y: float, door, index: int | None = None) -> int:
        """The side of `door` (the sub-goal, or the door at route `index`) to enter it from:
        away from where the route goes next."""
        index = self.index if index is None else index
        if index + 1 < len(self.route):
            after = self.map.field(self.route[index + 1])
            plus = float(after(*door.side_point(1, self.door_offset)))
            minus = float(after(*door.side_point(-1, self.door_offset)))
            return -1 if plus < minus else 1
        return 1 if door.offset(x, y) >= 0 else -1

    def _reached(self, x: float, y: float, node: str, inside: set[str]) -> bool:
        """Whether the robot has got to sub-goal `node` (through it, for a door)."""
        if node in self.map.locations:
            return node in inside
        while True:
            _, point, radius = self.target(x, y)
            if self.waiting:
                return False  # its wait point is not the door
            if self.passage is not None:
                door = self.map.doors[node]
                dx, dy = x - door.position[0], y - door.position[1]
                across = door.offset(x, y) * self.passage[1]
                # already through the door (a route that starts at it): on its far side and
                # no farther from it than its exit point, so a robot merely beyond the door's
                # line somewhere else still goes through it
                if self.passage[2] == 0 and across < 0 and \
                        math.hypot(dx, dy) <= self.door_offset + self.map.door_point_radius:
                    self._through(node)
                    return True
                # entered from its own side and now with the whole footprint on the far side:
                # through, wherever the others pushed it (else it keeps the door, and the
                # robots waiting for it, while it tries to get back to the exact exit point)
                if self.passage[2] == 1 and -across >= self.footprint and \
                        math.hypot(dx, dy) <= self.map.door_release_distance:
                    self._through(node)
                    return True
            if math.dist((x, y), point) > radius:
                return self.passage is None and self._past(x, y, node)
            if self.passage is None:
                return True
            door, side, phase = self.passage
            if phase == 1:
                self._through(door)
                return True
            self.passage = (door, side, 1)
            self.map.reservations.enter(door, self.name)
            self.changed = True

    def _past(self, x: float, y: float, node: str) -> bool:
        """Whether the robot, near waypoint `node` (a node neither a door nor a location) but
        not within the waypoint radius, may take it as passed: within twice that radius and
        with a straight way to the next node as wide as the robot (robots crowding a
        waypoint, a hub, otherwise keep each other from ever reaching it). The next node's
        own rules (a door's points, a run's claim) apply from then on."""
        if node in self.map.doors or self.index + 1 >= len(self.route):
            return False
        here, at = (x, y), self.map.nodes[node]
        if math.dist(here, at) > 2 * self.map.waypoint_radius:
            return False
        return self.map.clear_way(here, self.map.nodes[self.route[self.index + 1]], self.footprint)

    def _through(self, door: str) -> None:
        self.passage = None
        self._clear(door, self.map.doors[door].position)

    def _clear(self, resource: str | None, point: tuple[float, float] | None = None) -> None:
        """Start clearing `resource` (kept until the robot is away from `point`), ending the
        clearing of the one before; `None`: end clearing (a robot about to wait holds
        nothing, so no holder ever waits)."""
        if self.clearing is not None and self.clearing[0] != resource:
            self.map.reservations.release(self.clearing[0], self.name)
        self.clearing = None if resource is None else (resource, point)

    def release_if_away(self, x: float, y: float) -> None:
        """Give up claims the robot is not about to use: doors and narrow edges its route no
        longer passes next, and, while it has not entered the claimed section or run yet, the
        claims of one whose entry is farther than the release distance (stuck elsewhere, it
        must not block it for others); the same for its place in a queue."""
        res = self.map.reservations
        held = res.held_by(self.name)
        node = self.sub_goal
        doors = self.map.doors
        far, keep, ahead = False, None, set()
        if node in doors:
            ahead = set(self.section())
            # in a narrow door-to-door passage, or on the way from a bay to its door
            in_passage = self.index > 0 and (frozenset((self.route[self.index - 1], node)) in self.map.narrow
                                             or self.waits_back(self.index))
            entering = self.passage is None or self.passage[2] == 0
            far = entering and not in_passage and \
                math.dist((x, y), doors[node].position) > self.map.door_release_distance
            keep = node
        else:
            run, entered = self.narrow_run()
            ahead = {edge_key(a, b) for a, b in run}
            if run and not entered:
                far = math.dist((x, y), self.map.nodes[run[0][0]]) > self.map.door_release_distance
                keep = edge_key(*run[0])
            bay = None if run else self.bay_door()
            if bay is not None:
                # the section of the door ahead, claimed at this bay
                ahead = set(self.section(bay))
                far = math.dist((x, y), self.map.nodes[node]) > self.map.door_release_distance
                keep = self.route[bay]
        res.leave(self.name, keep=None if far else keep)
        clearing = None
        if self.clearing is not None:
            if math.dist((x, y), self.clearing[1]) > self.map.door_claim_distance:
                self._clear(None)
            else:
                clearing = self.clearing[0]
        for door in held:
            if door != clearing and (door not in ahead or far):
                res.release(door, self.name)
                self.emit("release", door=door)
                if door == node:
                    self.passage = None

    def rejoin(self, x: float, y: float) -> bool:
        """A robot that went past the door it is passing, or is crossing to from a bay, so far
        that its way back to the door's approach point (around walls, the lanes only their way)
        is longer than the release distance beyond where it started from: it lost the door (in
        a one-way lane it cannot turn back, and it would hold the door, and the robots waiting
        for it, for a whole loop). It gives its claims up and takes a new route from the
        nearest node by the way there; whether it did."""
        node = self.sub_goal
        if node not in self.map.doors or self.passage is None or self.goal is None:
            return False
        _, side, phase = self.passage
        bay = self.waits_back(self.index)
        held = all(self.map.reservations.holds(d, self.name) for d in self.section())
        if phase == 0 and not (bay and held):
            return False  # still approaching: the release distance applies (release_if_away)
        door = self.map.doors[node]
        point = door.side_point(side, self.door_offset)
        way = self.map.field(f"{node}{side:+d}@{self.door_offset:.6g}", point)
        limit = self.map.door_release_distance
        if bay:
            limit += float(way(*self.map.nodes[self.route[self.index - 1]]))
        if float(way(x, y)) <= limit:
            return False
        source = self.map.nearest_by_way(x, y)
        self.emit("lost", door=node, x=round(x, 2), y=round(y, 2), rejoin=source)
        self.set_goal(self.goal, source)
        return True

    def give_way(self) -> list[str]:
        """A stuck robot that others queue for gives way: it gives up the claim it keeps
        while clearing a passage, and, if it holds the section or run ahead but has not
        entered it, those claims too, and lets the robot at the head of the queue go first
        (then it is first again, so no robot starves); the claims given up."""
        res = self.map.reservations
        gone = []
        if self.clearing is not None and res.others_waiting(self.clearing[0], self.name):
            gone.append(self.clearing[0])
            self._clear(None)
        node = self.sub_goal
        first = None
        if node in self.map.doors:
            in_passage = self.index > 0 and (frozenset((self.route[self.index - 1], node)) in self.map.narrow
                                             or self.waits_back(self.index))
            if not in_passage and (self.passage is None or self.passage[2] == 0):
                first = node
        else:
            run, entered = self.narrow_run()
            if run and not entered:
                first = edge_key(*run[0])
            elif not run and (bay := self.bay_door()) is not None:
                first = self.route[bay]
        if first is not None and res.others_waiting(first, self.name):
            gone += res.release_all(self.name)
            res.let_next_go(first, self.name)
            # ... and in the schedule's order too: right after the robot it lets go first
            head = res.queue[first][0]
            if head != self.name:
                self.map.schedule.defer(self.name, head)
        if gone:
            self.emit("give_way", released=gone)
        return gone

    def detour(self, x: float, y: float, now: float, hold: float) -> bool:
        """Near a run of narrow edges that robots going the other way hold: take the shortest
        accepted route around it instead, if one exists that is longer by at most the run's
        own length (about what waiting for the others to come through would cost). The run is
        then avoided for `hold` seconds, so the robot does not flip back and forth between two
        routes; whether the route changed."""
        run, entered = self.narrow_run()
        if not run or entered or self.index == 0 or self.goal is None:
            return False
        res = self.map.reservations
        ways = {edge_key(a, b): (a, b) for a, b in run}
        if math.dist((x, y), self.map.nodes[run[0][0]]) > self.map.door_release_distance:
            return False
        blockers = [] if res.opposed(ways, self.name) else \
            self.map.schedule.blockers(self.name, ways, now, now + self._pass_time(ways))
        if not res.opposed(ways, self.name) and not blockers:
            return False
        self.avoid = {e: t for e, t in self.avoid.items() if t > now}
        for a, b in run:
            self.avoid[(a, b)] = self.avoid[(b, a)] = now + hold
        last = self.route[self.index - 1]
        g = self.map.routes.graph
        budget = route_length(g, self.route[self.index - 1:]) + route_length(g, [run[0][0]] + [b for _, b in run])
        view = nx.restricted_view(g, [], list(self.avoid))
        try:
            for path in itertools.islice(nx.shortest_simple_paths(view, last, self.goal, weight="length"), 20):
                if route_length(g, path) > budget:
                    return False
                if not self.turns_back_at_a_door(path) and self.map.route_monitor.accepts(path[1:], self.leg_monitor):
                    self.set_route(list(path), "traffic", index=1)
                    if blockers:
                        self.emit("negotiation", outcome="detour", yields_to=sorted({c.over for c in blockers}),
                                  resources=sorted({c.resource for c in blockers}))
                    return True
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            return False
        return False

    def turns_back_at_a_door(self, path: list[str]) -> bool:
        """Whether `path` goes to a door and back to the side it came from (a door used as a
        corner: N12 D1 D4 in the office, which a re-plan around a blocked edge can find; the
        robot would pass through the door into the room and out again, and wait in its way)."""
        doors, nodes = self.map.doors, self.map.nodes
        for a, d, b in zip(path, path[1:], path[2:], strict=False):
            door = doors.get(d)
            if door is None:
                continue
            sides = [door.offset(*nodes[p]) for p in (a, b)]
            if sides[0] * sides[1] > 0:
                return True
        return False

    def replan(self, now: float = 0.0, hold: float = 0.0) -> bool:
        """A route from the last node reached, avoiding the current edge if possible, and the
        edges re-planned away from in the last `hold` seconds too (hysteresis: a robot blocked
        on two routes in turn does not flip between them every few seconds); whether the
        route changed."""
        if self.index == 0 or self.goal is None:
            return False
        last = self.route[self.index - 1]
        self.avoid = {e: t for e, t in self.avoid.items() if t > now}
        self.avoid[(last, self.sub_goal)] = now + hold
        g = self.map.routes.graph
        for avoided in (list(self.avoid), [(last, self.sub_goal)]):
            view = nx.restricted_view(g, [], avoided)
            try:
                for path in itertools.islice(nx.shortest_simple_paths(view, last, self.goal, weight="length"), 50):
                    if not self.turns_back_at_a_door(path) and \
                            self.map.route_monitor.accepts(path[1:], self.leg_monitor):
                        if path[1:] != self.route[self.index:]:
                            self.set_route(list(path), "stuck", index=1)
                            return True
                        return False
            except (nx.NetworkXNoPath, nx.NodeNotFound):
                continue
        return False
