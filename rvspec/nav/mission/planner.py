"""Goal choice by planning: search the product of a mission's position automaton and the map.

A generated mission module describes each mission's position (Glushkov) automaton as plain
data (``MISSION_AUTOMATA``) and its monitor's state in those terms (``mission_state``). The
planner works on single runs of that automaton: the rounds and the acceptance of the monitor
are maxima over its runs, so the best run is as good as the best trace.

**The product.** Its nodes are the goal positions (an atom ``p(L)`` with ``p`` a goal
predicate): "the run has just entered location L at this position". An edge u -> v exists when
a run can go from u to v through positions without goals, and it costs the route layer's length
``route_cost(goal(u), goal(v))`` (None: no accepted route, no edge). The robot's current state
is one more node, the start, with edges from the monitor's active positions (or from ``first``
before any step), costed from the robot's current node.

**Assumptions.** A goal atom holds exactly while the robot is inside its location. Every other
atom (``outside(L)`` in ``reach(L) = (outside(L))*; inside(L)``) is assumed to hold whenever a
run needs it, while travelling or waiting; the monitor, which steps on what really happens,
tells when that was wrong, and the planner then plans again. A leg of positive length takes
more control steps than any fixed number, so it needs a goal-free position on a goal-free
cycle (such as ``(outside(L))*``) on the way; a leg of length zero (the same node) does not.
Rounds that could be completed without entering any goal are not planned for.

**Objectives.** A mission without a final repetition gets the cheapest path to acceptance
(entering a position in ``last``, or one from which goal-free positions lead to ``last``). A
mission whose outermost repetition is its last item gets a lasso: the cycle of least cost per
completed round (a back edge of the repetition on an edge counts one round), and among those
the one nearest to reach, with the cheapest prefix to it.

**Ties.** Plans of equal cost (and, for lassos, equally cheap to reach) are told apart so
that robots with the same mission and map do not all take the same one: a re-plan keeps the
goal already headed for when it is among the best (so equal plans never make a robot turn
back and forth), otherwise the robot's seeded generator draws among them, as the nearest
choice does among equally near goals; without a generator the first in node order wins.

**Leg costs.** ``route_cost`` may be any cost of a leg between two graph nodes: the route
layer's lengths, or ``LegTimes``, the expected travel time measured as the robot goes (route
length over the robot's speed plus the time it has been losing per door passed: lining up,
waiting for others). A plan found because the costs changed (not the monitor) replaces the
plan being followed only if it is cheaper by more than ``HYSTERESIS`` (relative) under the
new costs: small changes of a measured cost never make a robot turn back and forth.

**Re-planning.** A plan is kept with the monitor state and the route costs it assumed. It is
followed while the monitor moves as planned (the planned goal entered; otherwise no goal but
the one last entered active, and the next planned goal still enterable) and every cost it read
is unchanged; otherwise the planner searches again. A search happens once per goal change at
most, never per control step: the mission layer calls ``choose`` when it needs a goal or the
mission status changes.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from rvspec.nav.mission.goals import GoalChoice, mission_automata

RouteCost = Callable[[str, str], "float | None"]
_START = -1  # the product node "the robot now"
_TOLERANCE = 1e-9
# a plan found only because the leg costs changed must be this much cheaper (relative) than
# the plan being followed, re-costed, to replace it: measured costs move a little with every
# leg, and a plan that flips on each such move would turn the robot back and forth
HYSTERESIS = 0.05


class LegTimes:
    """Expected travel times of legs, measured as the robot goes: the route layer's accepted
    route from a to b, its length over the robot's `speed`, plus `door_time` per door on it.

    `door_time` is what the robot has lost per door so far: over every leg it drove
    (`record`), the time beyond length / speed, summed, over the doors those legs passed
    (legs without a door are left out). It starts at 0 (costs are then the route lengths,
    scaled) and takes in what route length cannot see: lining up at each door, waiting for
    the robots passing it, the detours of the traffic layer. So of two ways of about the same
    length, the one through fewer doors is cheaper, once the robot has measured what a door
    costs it. `navmap` gives `routes` (`plan(a, b)`, `length(route)`) and `doors` (names),
    read at each call (a replaced route planner counts: see `cost_version`)."""

    def __init__(self, navmap, speed: float):
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.navmap = navmap
        self.speed = float(speed)
        self.door_time = 0.0
        self.legs = 0  # legs recorded with at least one door
        self._excess = 0.0  # seconds beyond length / speed, summed over those legs
        self._doors = 0  # doors passed on those legs
        self._version = 0

    @property
    def cost_version(self) -> tuple:
        """Changes whenever a cost may have: a new door_time, or the route planner's own
        version (or the planner replaced)."""
        routes = self.navmap.routes
        return routes, getattr(routes, "cost_version", None), self._version

    def _route(self, a: str, b: str) -> tuple[float, int] | None:
        route = self.navmap.routes.plan(a, b)
        if route is None:
            return None
        doors = self.navmap.doors
        return self.navmap.routes.length(route), sum(1 for n in route if n in doors)

    def cost(self, a: str, b: str) -> float | None:
        """Expected seconds from graph node a to b; None without an accepted route."""
        found = self._route(a, b)
        if found is None:
            return None
        length, doors = found
        return length / self.speed + self.door_time * doors

    def record(self, a: str, b: str, seconds: float) -> bool:
        """A leg a -> b driven in `seconds`; whether door_time (so every cost) changed."""
        found = self._route(a, b)
        if found is None or found[1] == 0 or not math.isfinite(seconds):
            return False
        length, doors = found
        self._excess += seconds - length / self.speed
        self._doors += doors
        self.legs += 1
        new = max(0.0, self._excess / self._doors)
        if _same(new, self.door_time):
            return False
        self.door_time = new
        self._version += 1
        return True


class MissionGraph:
    """The goal-level moves of one mission's position automaton, read from the plain data of
    ``MISSION_AUTOMATA[name]``."""

    def __init__(self, data: dict):
        self.goals: tuple = tuple(data["goals"])
        self.follow: tuple = tuple(frozenset(f) for f in data["follow"])
        self.first = frozenset(data["first"])
        self.last = frozenset(data["last"])
        self.nullable = bool(data["nullable"])
        rep = data["repetition"]
        self.repeated = rep is not None
        self.back_edges = frozenset(tuple(e) for e in rep["back_edges"]) if rep else frozenset()
        n = len(self.goals)
        self.goal_positions = tuple(p for p in range(n) if self.goals[p] is not None)
        free = [p for p in range(n) if self.goals[p] is None]
        self.stretchable = frozenset(p for p in free if p in self._free_closure(self.follow[p]))
        self.accepting = frozenset(p for p in self.goal_positions if self.free_accepts([p]))
        self._moves: dict = {}

    def _free_closure(self, starts) -> set[int]:
        """The goal-free positions reachable from `starts` through goal-free positions."""
        seen: set[int] = set()
        stack = [p for p in starts if self.goals[p] is None]
        while stack:
            p = stack.pop()
            if p not in seen:
                seen.add(p)
                stack.extend(q for q in self.follow[p] if self.goals[q] is None)
        return seen

    def free_accepts(self, positions) -> bool:
        """Whether a run at one of `positions` is in `last` or reaches it without a goal."""
        positions = list(positions)
        if any(p in self.last for p in positions):
            return True
        after = self._free_closure(itertools.chain.from_iterable(self.follow[p] for p in positions))
        return bool(after & self.last)

    def accepts_now(self, state) -> bool:
        """Whether the mission is accepted in `state`, or can be without entering a goal."""
        if not state.started:
            return self.nullable or bool(self._free_closure(self.first) & self.last)
        return self.free_accepts(state.active)

    def moves(self, sources: frozenset[int], started: bool = True) -> dict[int, tuple[int, int]]:
        """The goal positions a run at one of `sources` (before the first step: at the start)
        can enter next: {position: (rounds without a stretchable position on the way,
        rounds with one)}, where rounds is -1 (no such way), 0 or 1 (a back edge taken)."""
        key = (started, sources)
        found = self._moves.get(key)
        if found is not None:
            return found
        out: dict[int, list[int]] = {}
        seen: set[tuple[int, bool, int]] = set()
        stack: list[tuple[int, bool, int]] = []

        def arrive(p: int, stretched: bool, rounds: int) -> None:
            if self.goals[p] is not None:
                best = out.setdefault(p, [-1, -1])
                best[stretched] = max(best[stretched], rounds)
                return
            state = (p, stretched or p in self.stretchable, rounds)
            if state not in seen:
                seen.add(state)
                stack.append(state)

        if started:
            for q in sources:
                for p in self.follow[q]:
                    arrive(p, q in self.stretchable, int((q, p) in self.back_edges))
        else:
            for p in self.first:
                arrive(p, False, 0)
        while stack:
            q, stretched, rounds = stack.pop()
            for p in self.follow[q]:
                arrive(p, stretched, max(rounds, int((q, p) in self.back_edges)))
        found = {p: (r[0], r[1]) for p, r in out.items()}
        self._moves[key] = found
        return found


def edge_rounds(move: tuple[int, int], cost: float) -> int:
    """Rounds of a move of route length `cost`, -1 if it cannot be made: a leg of positive
    length must pass a stretchable position."""
    without, stretched = move
    return stretched if cost > 0 else max(without, stretched)


@dataclass
class Plan:
    """A searched plan: product nodes (goal positions) in order, the leg cost to each, where
    its cycle starts (None for a one-shot mission), the per-round cost of that cycle, and what
    it assumed: the monitor state, the robot's node and every route cost it read."""

    nodes: list[int]
    legs: list[float]
    cycle_start: int | None
    ratio: float
    state: tuple
    here: str
    costs: dict[tuple[str, str], float | None]
    next: int = 0  # index in nodes of the goal being headed for
    last_goal: str | None = None  # the location of the plan's goal entered last


class PlanChooser:
    """Chooses a robot's next goal by planning on the product of its mission's automaton and
    the route layer's costs (see the module docstring). `timings` collects the seconds each
    search took."""

    def __init__(self, rng=None):
        self.rng = rng  # draws among equally good plans (see "Ties"); None: node order
        self._graphs: dict[tuple[int, str], MissionGraph] = {}
        self._plans: dict[tuple[int, str], Plan] = {}
        self._done: set[tuple[int, str]] = set()  # one-shot missions accepted
        self.timings: list[float] = []

    def graph(self, monitor, mission: str) -> MissionGraph:
        data = mission_automata(monitor)[mission]
        key = (id(data), mission)
        g = self._graphs.get(key)
        if g is None:
            g = self._graphs[key] = MissionGraph(data)
        return g

    def choose(self, monitor, mission: str, here: str, route_cost: RouteCost) -> GoalChoice | None:
        """The next goal and the plan it is the start of, or None: the mission is accepted
        (one-shot: for good, until the monitor is reset), dead, or no goal order leads
        anywhere with the routes there are."""
        graph = self.graph(monitor, mission)
        state = monitor.mission_state(mission)
        key = (id(monitor), mission)
        if not state.started:
            self._done.discard(key)
        elif key in self._done:
            return None
        plan = self._plans.get(key)
        followed = None  # the plan being followed, if the monitor moved as it expects
        if plan is not None:
            if _costs_hold(plan, route_cost):
                choice = self._follow(graph, plan, state, here)
                if choice is not None:
                    return choice
            elif self._follow(graph, plan, state, here) is not None:
                followed = plan
        heading = (graph.goals[plan.nodes[plan.next]]
                   if plan is not None and plan.next < len(plan.nodes) else None)
        start = time.perf_counter()
        plan = search(graph, state, here, route_cost, rng=self.rng, prefer=heading)
        self.timings.append(time.perf_counter() - start)
        if followed is not None and plan is not None and _keeps(graph, followed, plan, here, route_cost):
            # only the costs changed, and not by enough to leave the plan being followed
            self._plans[key] = followed
            return _choice(graph, followed)
        if plan is None:
            self._plans.pop(key, None)
            if not graph.repeated and graph.accepts_now(state):
                # done for good: `matched` holds only at the step a match ends, and the
                # alternatives not taken stay pending; they must not start it over
                self._done.add(key)
            return None
        self._plans[key] = plan
        return _choice(graph, plan)

    def _follow(self, graph: MissionGraph, plan: Plan, state, here: str) -> GoalChoice | None:
        """The plan's choice if the monitor moved as the plan expects, else None."""
        now = (state.started, state.active)
        if now == plan.state and here == plan.here:
            return _choice(graph, plan)
        target = plan.nodes[plan.next]
        location = graph.goals[target]
        entered = {graph.goals[p] for p in state.active if graph.goals[p] is not None}
        if target in state.active and entered == {location}:
            plan.last_goal = location
            plan.next += 1
            if plan.next == len(plan.nodes):
                if plan.cycle_start is None:
                    return None  # one-shot plan done: searching again tells what is left
                plan.next = plan.cycle_start
            target = plan.nodes[plan.next]
        elif entered - {plan.last_goal}:
            return None  # a goal entered on the way that the plan did not expect
        move = graph.moves(state.active, state.started).get(target)
        if move is None or edge_rounds(move, 0.0 if here == graph.goals[target] else 1.0) < 0:
            return None
        plan.state, plan.here = now, here
        return _choice(graph, plan)


def _keeps(graph: MissionGraph, old: Plan, new: Plan, here: str, route_cost: RouteCost) -> bool:
    """Whether `old`, re-costed with `route_cost`, is within HYSTERESIS of the fresh plan
    `new`; if so it is kept, its legs, cost and the costs it read brought up to date. Lassos
    compare their cost per round, one-shot plans their cost to acceptance from `here`."""
    goals = [graph.goals[p] for p in old.nodes]
    start = old.cycle_start
    read: dict[tuple[str, str], float | None] = {}

    def cost(a: str, b: str) -> float | None:
        c = route_cost(a, b)
        read[(a, b)] = c = None if c is None else float(c)
        return c

    def leg(i: int) -> float | None:
        # into nodes[i] from the node before it; a cycle's first node is entered from its last
        return cost(goals[-1] if i == start else goals[i - 1], goals[i])

    if start is None:
        legs = [cost(here, goals[old.next])] + [leg(i) for i in range(old.next + 1, len(goals))]
        if None in legs:
            return False
        value, fresh = sum(legs), sum(new.legs)
        legs = old.legs[:old.next] + [float(c) for c in legs]
    else:
        cycle = [leg(i) for i in range(start, len(goals))]
        if None in cycle or not old.ratio > 0 or not new.ratio > 0:
            return False
        rounds = round(sum(old.legs[start:]) / old.ratio)
        value, fresh = sum(cycle) / rounds, new.ratio
        legs = old.legs[:start] + cycle
    if value > fresh * (1 + HYSTERESIS):
        return False
    old.legs = legs
    if start is not None:
        old.ratio = value
    old.costs = {**new.costs, **read}
    return True


def _costs_hold(plan: Plan, route_cost: RouteCost) -> bool:
    return all(_same(route_cost(a, b), c) for (a, b), c in plan.costs.items())


def _same(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    return abs(a - b) <= _TOLERANCE * max(1.0, abs(a), abs(b))


def _choice(graph: MissionGraph, plan: Plan) -> GoalChoice:
    i = plan.next
    nodes = plan.nodes[i:]
    if plan.cycle_start is not None and i >= plan.cycle_start:
        nodes = nodes + plan.nodes[plan.cycle_start:i]  # one full turn of the cycle
    cost = plan.ratio if plan.cycle_start is not None else sum(plan.legs[i:])
    goals = tuple(graph.goals[p] for p in nodes)
    return GoalChoice(goal=goals[0], plan=goals, cost=cost)


def search(graph: MissionGraph, state, here: str, route_cost: RouteCost, rng=None,
           prefer: str | None = None) -> Plan | None:
    """A fresh plan from the monitor state `state` (a MissionState) with the robot at `here`.
    With `rng` or `prefer`, equally good plans that start towards different goals are told
    apart (see "Ties"): the one towards `prefer`, else one drawn by `rng`."""
    costs: dict[tuple[str, str], float | None] = {}

    def cost(a: str, b: str) -> float | None:
        if (a, b) not in costs:
            c = route_cost(a, b)
            costs[(a, b)] = None if c is None else float(c)
        return costs[(a, b)]

    def edges(u: int):
        """(v, cost, rounds) for each product edge out of u."""
        if u == _START:
            moves = graph.moves(frozenset(state.active), state.started)
            source = here
        else:
            moves = graph.moves(frozenset((u,)))
            source = graph.goals[u]
        for v in sorted(moves):
            c = cost(source, graph.goals[v])
            if c is None:
                continue
            r = edge_rounds(moves[v], c)
            if r >= 0:
                yield v, c, r

    if state.started and not state.active:
        return None  # the mission is dead
    if not graph.repeated and graph.accepts_now(state):
        return None  # accepted already: nothing to do
    found = _search(graph, edges)
    if found is None:
        return None
    firsts = sorted({graph.goals[v] for v, _, _ in edges(_START)})
    if len(firsts) > 1 and (rng is not None or prefer is not None):
        # the best plan that starts towards each first goal; the ties among them
        options = []
        for goal in firsts:
            def forced(u, goal=goal):
                return (e for e in edges(u) if u != _START or graph.goals[e[0]] == goal)
            other = _search(graph, forced)
            if other is not None and all(_near(a, b) for a, b in zip(other[1], found[1], strict=True)):
                options.append((goal, other))
        if len(options) > 1:
            kept = [o for g, o in options if g == prefer]
            found = kept[0] if kept else (options[0][1] if rng is None else rng.choice(options)[1])
    nodes, legs, cycle_start, value = found[0]
    return Plan(nodes, legs, cycle_start, value, (state.started, state.active), here, costs)


def _search(graph: MissionGraph, edges):
    """The best plan over the product edges `edges` from the start: ((nodes, legs, cycle
    start, cost or ratio), key), key what it is best by; None without one."""
    if not graph.repeated:
        dist, pred = _dijkstra(edges)
        ends = [v for v in dist if v in graph.accepting]
        if not ends:
            return None
        end = min(ends, key=lambda v: (dist[v], v))
        nodes = _path(pred, end)
        return (nodes, _legs(nodes, dist), None, dist[end]), (dist[end],)
    reached, _ = _dijkstra(edges)
    best = _best_cycle(graph, reached, edges)
    if best is None:
        return None
    ratio, cycles = best
    # Among the cycles of least cost per round, the one whose start of a round (a node
    # entered by a back edge) is cheapest to get to, counting each round on the way as
    # worth `ratio`: R rounds from now then cost about that plus R * ratio.
    dist, pred = _bellman_ford(edges, graph.goal_positions, ratio)
    weight, _, j, walk, legs = min(
        ((dist[walk[j][0]], len(walk), j, walk, legs) for walk, legs in cycles
         for j in range(len(walk)) if walk[j][1] > (walk[j - 1][1] if j else 0)),
        key=lambda c: (c[0], c[1], [s for s, _ in c[3]], c[2]))
    # the closed walk turned to end at that node, after the way there
    nodes = [s for s, _ in walk]
    cycle = nodes[j + 1:] + nodes[:j + 1]
    cycle_legs = legs[j + 1:] + legs[:j + 1]
    prefix, prefix_legs = _bf_path(pred, nodes[j])
    return (prefix + cycle, prefix_legs + cycle_legs, len(prefix), ratio), (ratio, weight)


def _near(a: float, b: float) -> bool:
    return abs(a - b) <= _TOLERANCE * max(1.0, abs(a), abs(b))


def _bellman_ford(edges, nodes, ratio: float):
    """Cheapest ways from the start with edge weights cost - ratio * rounds (no negative
    cycle: no cycle does better than `ratio` per round); {node: weight}, {node: (pred, cost)}."""
    out = {u: list(edges(u)) for u in (_START, *nodes)}
    dist: dict[int, float] = {_START: 0.0}
    pred: dict[int, tuple[int, float]] = {}
    for _ in range(len(out)):
        changed = False
        for u in out:
            if u not in dist:
                continue
            for v, c, r in out[u]:
                d = dist[u] + c - ratio * r
                if v != _START and (v not in dist or d < dist[v] - _TOLERANCE * max(1.0, abs(d))):
                    dist[v], pred[v] = d, (u, c)
                    changed = True
        if not changed:
            break
    return dist, pred


def _bf_path(pred: dict[int, tuple[int, float]], v: int) -> tuple[list[int], list[float]]:
    nodes, legs = [v], []
    while True:
        u, c = pred[nodes[-1]]
        legs.append(c)
        if u == _START:
            break
        nodes.append(u)
    return nodes[::-1], legs[::-1]


def _legs(nodes: list[int], dist: dict[int, float]) -> list[float]:
    out, before = [], 0.0
    for v in nodes:
        out.append(dist[v] - before)
        before = dist[v]
    return out


def _dijkstra(edges) -> tuple[dict[int, float], dict[int, int]]:
    """Cheapest costs from the start node to every product node (at least one edge)."""
    dist: dict[int, float] = {}
    pred: dict[int, int] = {}
    heap = [(0.0, _START, _START)]
    done: set[int] = set()
    first = True
    while heap:
        d, u, p = heapq.heappop(heap)
        if not first:
            if u in done:
                continue
            done.add(u)
            dist[u], pred[u] = d, p
        first = False
        for v, c, _ in edges(u):
            if v not in done:
                heapq.heappush(heap, (d + c, v, u))
    return dist, pred


def _path(pred: dict[int, int], v: int) -> list[int]:
    out = [v]
    while pred[out[-1]] != _START:
        out.append(pred[out[-1]])
    return out[::-1]


def _best_cycle(graph: MissionGraph, prefix: dict[int, float], edges):
    """The least cost per round of the cycles reachable from the start, and the closed walks
    that achieve it: (ratio, [(walk, legs)]) with walk the (node, rounds so far) states after
    its entry up to it again and legs the cost into each; None without such a cycle.

    For each entry v and k = 1..n rounds (n goal positions: a simple cycle has at most n
    edges), the cheapest closed walk v -> v with exactly k rounds, by Dijkstra on (node,
    rounds so far). The least ratio over these is the least over all cycles: a closed walk
    splits into simple cycles, and its ratio is at least the least of theirs.
    """
    bound = len(graph.goal_positions)
    out = {u: list(edges(u)) for u in graph.goal_positions}
    candidates = []
    for v in sorted(prefix):
        dist: dict[tuple[int, int], float] = {}
        pred: dict[tuple[int, int], tuple[int, int] | None] = {}
        heap = [(0.0, (v, 0), None)]
        while heap:
            d, s, p = heapq.heappop(heap)
            if s in dist:
                continue
            dist[s], pred[s] = d, p
            if s[0] == v and s[1] > 0:
                continue  # closed: a walk going on through v is two closed walks
            for w, c, r in out[s[0]]:
                k = s[1] + r
                if k <= bound and (w, k) not in dist:
                    heapq.heappush(heap, (d + c, (w, k), s))
        for k in range(1, bound + 1):
            if (v, k) in dist:
                candidates.append((dist[(v, k)] / k, prefix[v], k, v, dist, pred))
    if not candidates:
        return None
    least = min(c[0] for c in candidates)
    cycles = []
    for ratio, _, k, v, dist, pred in candidates:
        if ratio > least + _TOLERANCE * max(1.0, least):
            continue
        walk = [(v, k)]
        while pred[walk[-1]] != (v, 0):
            walk.append(pred[walk[-1]])
        walk.reverse()
        legs, before = [], 0.0
        for s in walk:
            legs.append(dist[s] - before)
            before = dist[s]
        cycles.append((walk, legs))
    return least, cycles
