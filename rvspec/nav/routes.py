"""The route layer: simple paths over the connectivity graph, shortest first, checked by the
route monitor; the first route the monitor accepts gives the robot its sub-goals
(`RoutePlanner`), followed and passed door by door (`RouteLayer`, `DoorReservations`)."""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np

from .scenario import GraphSpec


def build_graph(graph: GraphSpec) -> nx.DiGraph:
    """The directed graph with Euclidean edge lengths as `length`."""
    g = nx.DiGraph()
    for name, pos in graph.nodes.items():
        g.add_node(name, pos=pos)
    for a, b in graph.edges:
        g.add_edge(a, b, length=math.dist(graph.nodes[a], graph.nodes[b]))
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


class DoorReservations:
    """Who may pass which door now, and in which direction.

    Shared by every robot's route layer (in a fleet, a small traffic service). A robot claims
    the doors of its next section (a door, plus the doors beyond it through narrow passages)
    all at once, tagged with its way through (the first door and the side it enters from):
    robots going the same way may hold a door together (they follow each other), robots
    going the other way wait. Claims are given first come first served: a robot lines up in
    the door's queue and only the head of the queue may claim. A robot releases each door
    when it is through, when its route no longer passes it, or when it is far from it before
    entering (so a robot that cannot get to a door never blocks it for others).

    Why no deadlock: a robot never holds one door while waiting for another (all-or-nothing
    claims, and a robot only ever claims its next section), so no circular wait can form;
    and robots in a narrow passage all go the same way, so none meets another head on.
    """

    def __init__(self):
        self.holders: dict[str, set[str]] = {}
        self.tag: dict[str, tuple] = {}  # door -> the way its holders go through
        self.queue: dict[str, list[str]] = {}  # door -> robots waiting for it, first come first

    def holds(self, door: str, robot: str) -> bool:
        return robot in self.holders.get(door, ())

    def held_by(self, robot: str) -> list[str]:
        return [d for d, rs in self.holders.items() if robot in rs]

    def line_up(self, door: str, robot: str) -> int:
        """Put `robot` in the queue for `door` (once); its place in the queue, 0 first."""
        q = self.queue.setdefault(door, [])
        if robot not in q:
            q.append(robot)
        return q.index(robot)

    def leave(self, robot: str, keep: str | None = None) -> None:
        """Take `robot` out of every queue but `keep`'s."""
        for door, q in self.queue.items():
            if door != keep and robot in q:
                q.remove(robot)

    def claim(self, doors: tuple[str, ...], robot: str, tag: tuple) -> bool:
        """Claim all of `doors` for `robot` going the way `tag`, or none of them (robots
        going another way hold one); whether `robot` holds them all now."""
        if any(self.holders.get(d) and self.tag[d] != tag for d in doors):
            return False
        for d in doors:
            self.holders.setdefault(d, set()).add(robot)
            self.tag[d] = tag
        return True

    def release(self, door: str, robot: str) -> None:
        rs = self.holders.get(door)
        if rs and robot in rs:
            rs.discard(robot)
            if not rs:
                del self.holders[door]
                del self.tag[door]

    def release_all(self, robot: str) -> list[str]:
        """Release every door `robot` holds; the doors released."""
        gone = self.held_by(robot)
        for d in gone:
            self.release(d, robot)
        return gone


class RouteLayer:
    """One robot's route: the accepted route to its goal, the current sub-goal, and how it
    passes doors (through a point on each side, one robot at a time).

    Interface: `set_goal(goal, source)` plans the route; `advance(x, y, inside)` moves past
    the sub-goals the robot has reached; `target(x, y)` gives the point the trajectory layer
    steers to now, or None at the end of the route.
    """

    def __init__(self, navmap, name: str, radius: float, emit):
        self.map = navmap
        self.name = name
        self.emit = emit
        spec = navmap.planner
        self.door_offset = radius + spec.safety_margin + navmap.door_clearance
        self.route: list[str] = []
        self.index = 0  # of the current sub-goal in route
        self.leg_monitor = None  # route monitor state of the current leg (real visits)
        self.passage: tuple | None = None  # (door, side, phase) while the sub-goal is a door
        self.waiting: bool | str = False  # for a door another robot passes: "here" or "back"
        self.goal: str | None = None
        self.violations = 0
        self.changed = False  # set when the sub-goal changes (the navigator resets its progress)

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
        return True

    def set_route(self, route: list[str], reason: str, index: int = 0) -> None:
        self.route = route
        self.index = index
        self.passage = None
        self.changed = True
        self.map.reservations.release_all(self.name)
        if route:
            self.emit("route", reason=reason, goal=self.goal, route=route,
                      length=round(self.map.routes.length(route), 3))

    def advance(self, x: float, y: float, inside: set[str]) -> None:
        """Step past every sub-goal reached; each reached node is a visit for the route
        monitor (violations are reported as events)."""
        while self.route and self._reached(x, y, self.sub_goal, inside):
            node = self.sub_goal
            bad = self.map.route_monitor.violations(self.leg_monitor, node)
            if bad:
                self.violations += len(bad)
                self.emit("violation", layer="route", properties=bad, node=node)
            if self.index + 1 >= len(self.route):
                self.route = []  # the goal location itself; the mission layer moves on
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
        if not holds and near and phase == 0:
            # first come, first served: only the head of the door's queue may claim it
            place = res.line_up(node, self.name)
            if place == 0 and res.claim(section, self.name, (node, side)):
                holds = True
                res.leave(self.name)
        self.waiting = phase == 0 and not holds and near
        if self.waiting:
            wait = self._wait_point(door, side, place)
            if wait is None:
                self.waiting = "here"
                return f"{node}{side:+d}@wait", (x, y), 0.0
            self.waiting = "back"
            return f"{node}{side:+d}@wait{place}", wait, 0.0
        side = side if phase == 0 else -side
        return (f"{node}{side:+d}@{self.door_offset:.6g}", door.side_point(side, self.door_offset),
                self.map.door_point_radius)

    def _wait_point(self, door, side: int, place: int) -> tuple[float, float] | None:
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
        came = m.nodes[self.route[self.index - 1]] if self.index > 0 else None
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

    def section(self) -> tuple[str, ...]:
        """The doors to claim together at the current sub-goal (a door): it, and the doors
        that follow it on the route through narrow passages (`NavMap.narrow`), so that a
        robot enters a one-lane passage only when it may also leave it at the far end."""
        doors = [self.route[self.index]]
        for a, b in zip(self.route[self.index:], self.route[self.index + 1:], strict=False):
            if frozenset((a, b)) not in self.map.narrow:
                break
            doors.append(b)
        return tuple(doors)

    def _approach_side(self, x: float, y: float, door) -> int:
        """The side of `door` to enter it from: away from where the route goes next."""
        if self.index + 1 < len(self.route):
            after = self.map.field(self.route[self.index + 1])
            plus = float(after(*door.side_point(1, self.door_offset)))
            minus = float(after(*door.side_point(-1, self.door_offset)))
            return -1 if plus < minus else 1
        dx, dy = x - door.position[0], y - door.position[1]
        return 1 if dx * door.normal[0] + dy * door.normal[1] >= 0 else -1

    def _reached(self, x: float, y: float, node: str, inside: set[str]) -> bool:
        """Whether the robot has got to sub-goal `node` (through it, for a door)."""
        if node in self.map.locations:
            return node in inside
        while True:
            _, point, radius = self.target(x, y)
            if self.waiting:
                return False  # its wait point is not the door
            if self.passage is not None and self.passage[2] == 0:
                door = self.map.doors[node]
                dx, dy = x - door.position[0], y - door.position[1]
                across = (dx * door.normal[0] + dy * door.normal[1]) * self.passage[1]
                # already through the door (a route that starts at it): on its far side and
                # no farther from it than its exit point, so a robot merely beyond the door's
                # line somewhere else still goes through it
                if across < 0 and math.hypot(dx, dy) <= self.door_offset + self.map.door_point_radius:
                    self._through(node)
                    return True
            if math.dist((x, y), point) > radius:
                return False
            if self.passage is None:
                return True
            door, side, phase = self.passage
            if phase == 1:
                self._through(door)
                return True
            self.passage = (door, side, 1)
            self.changed = True

    def _through(self, door: str) -> None:
        self.passage = None
        self.map.reservations.release(door, self.name)

    def release_if_away(self, x: float, y: float) -> None:
        """Give up door claims the robot is not about to use: doors its route no longer
        passes next, and, while it has not entered the claimed section yet, the claims of a
        section whose first door is farther than the release distance (stuck elsewhere, it
        must not block the door for others); the same for its place in a door's queue."""
        held = self.map.reservations.held_by(self.name)
        node = self.sub_goal
        ahead = self.section() if node in self.map.doors else ()
        in_passage = self.index > 0 and frozenset((self.route[self.index - 1], node)) in self.map.narrow
        entering = self.passage is None or self.passage[2] == 0
        far = node in self.map.doors and entering and not in_passage and \
            math.dist((x, y), self.map.doors[node].position) > self.map.door_release_distance
        if far or node not in self.map.doors:
            self.map.reservations.leave(self.name)
        else:
            self.map.reservations.leave(self.name, keep=node)
        for door in held:
            if door not in ahead or far:
                self.map.reservations.release(door, self.name)
                self.emit("release", door=door)
                if door == node:
                    self.passage = None

    def replan(self) -> bool:
        """A route from the last node reached, avoiding the current edge if possible; whether
        the route changed."""
        if self.index == 0 or self.goal is None:
            return False
        last = self.route[self.index - 1]
        g = self.map.routes.graph
        view = nx.restricted_view(g, [], [(last, self.sub_goal)])
        try:
            for path in itertools.islice(nx.shortest_simple_paths(view, last, self.goal, weight="length"), 50):
                if self.map.route_monitor.accepts(path[1:], self.leg_monitor):
                    if path[1:] != self.route[self.index:]:
                        self.set_route(list(path), "stuck", index=1)
                        return True
                    return False
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            return False
        return False
