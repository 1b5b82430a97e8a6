"""The traffic schedule: every robot's itinerary in one place, one priority order over all
robots, and the conflicts between itineraries resolved by that order.

A robot's route layer publishes its *itinerary* (`Itinerary`): the graph nodes, doors and
narrow edges it will pass, in route order, each with the time window it expects to hold it
(from its position, its measured speed and the route's lengths), and the place it waits at
while it waits (`WAIT` slots: waiting places are resources too). The shared `Schedule` keeps
the newest itinerary of each robot of the run.

*Priority* is one total order over the robots, and it ages: a robot ranks higher the longer
it has gone without reaching a new location (`Schedule.reached` resets its age), ties broken
by the robots' order in the scenario. A robot that gives way for a resource (it was stuck
holding it) is put right after the robot it lets go first (`Schedule.defer`), and ages again
from there. A robot is *urgent* once its age reaches `urgent_after`: urgent robots go before
every robot they outrank, at every resource; among robots that are not urgent, each queue is
first come first served (which keeps the doors busy: the robot at the door goes, not the one
still on its way), so the order matters only where a robot has waited long.

*Conflicts*: two slots on the same door or narrow edge going different ways, or on waiting
places closer than a robot's footprint, with overlapping windows. A robot about to claim a
door section or narrow run asks `Schedule.blockers`: the robots that outrank it and whose
itineraries conflict with the claim's window. While there is one, the claim is not made and
the robot's own itinerary is re-planned around it (it waits at its waiting place, or detours
where the route layer finds a way round): a *negotiation* whose outcome the lower-priority
robot carries. Away from the reserved parts (in the open, where the shield keeps robots apart)
a stuck robot backs off as before (the navigator's progress rule): docs/traffic.md says why
priority is not used there.

Why no robot waits without bound under this rule: docs/traffic.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

DOOR, EDGE, NODE, WAIT = "door", "edge", "node", "wait"
EXCLUSIVE = (DOOR, EDGE)  # held one way at a time


@dataclass(frozen=True)
class Slot:
    """One resource of an itinerary and the window the robot expects to hold it."""

    resource: str  # a door, a narrow edge (traffic.edge_key), a node, or a waiting place
    kind: str  # DOOR, EDGE, NODE, WAIT
    way: tuple | None  # the way through, as the reservations tag it (doors, edges)
    start: float
    end: float
    point: tuple[float, float] | None = None  # where it is (waiting places)

    def overlaps(self, start: float, end: float) -> bool:
        return self.start < end and start < self.end


@dataclass(frozen=True)
class Itinerary:
    """A robot's published plan: its slots in route order, and where it ends."""

    robot: str
    slots: tuple[Slot, ...]
    published: float
    ends_at: str | None = None

    def resources(self) -> tuple[str, ...]:
        return tuple(s.resource for s in self.slots if s.kind != NODE)

    def slot(self, resource: str) -> Slot | None:
        return next((s for s in self.slots if s.resource == resource), None)


def conflicting(a: Slot, b: Slot, spacing: float) -> bool:
    """Whether two robots cannot hold slots `a` and `b` as planned: the same door or narrow
    edge going different ways, or waiting places nearer than `spacing`, in overlapping
    windows."""
    if not a.overlaps(b.start, b.end):
        return False
    if a.kind in EXCLUSIVE and b.kind in EXCLUSIVE:
        return a.resource == b.resource and a.way != b.way
    if a.kind == WAIT and b.kind == WAIT:
        return math.dist(a.point, b.point) < spacing
    return False


@dataclass
class Conflict:
    """A claim refused for a higher-priority robot's itinerary."""

    robot: str  # the robot that yields (lower priority)
    over: str  # the robot it yields to
    resource: str
    window: tuple[float, float]  # the refused claim's window
    theirs: tuple[float, float]  # the window of the slot it conflicts with


@dataclass
class Schedule:
    """The itineraries of every robot of a run, and their priority order.

    `order`: the robots in scenario order (the tie-break of the priority). `spacing`: how
    near two waiting places may be (a footprint with its margin, twice). `urgent_after`: the
    age from which a robot goes before the robots it outranks everywhere (0: always)."""

    order: tuple[str, ...]
    spacing: float
    urgent_after: float = 0.0
    itineraries: dict[str, Itinerary] = field(default_factory=dict)
    since: dict[str, float] = field(default_factory=dict)  # when each last reached a new location

    def __post_init__(self):
        for r in self.order:
            self.since.setdefault(r, 0.0)
        self._rank = {r: k for k, r in enumerate(self.order)}

    # --- priority ----------------------------------------------------------------------

    def key(self, robot: str) -> tuple[float, int]:
        """Sort key, highest priority first: the earliest `since` (the longest wait for a new
        location), then the scenario order."""
        rank = self._rank.get(robot)
        if rank is None:  # a robot not in the scenario's list: after those, in order of first sight
            rank = self._rank[robot] = len(self._rank)
        return self.since.get(robot, 0.0), rank

    def outranks(self, a: str, b: str) -> bool:
        """Whether robot `a` has priority over robot `b` (a total order)."""
        return a != b and self.key(a) < self.key(b)

    def urgent(self, robot: str, now: float) -> bool:
        """Whether `robot` has gone `urgent_after` or longer without a new location."""
        return now - self.since.get(robot, 0.0) >= self.urgent_after

    def goes_before(self, a: str, b: str, now: float) -> bool:
        """Whether robot `a` goes before robot `b` wherever they contend: `a` is urgent and
        outranks `b`."""
        return self.outranks(a, b) and self.urgent(a, now)

    def ranking(self) -> list[str]:
        return sorted(self.order, key=self.key)

    def reached(self, robot: str, now: float) -> None:
        """`robot` reached a new location: it starts ageing again from `now`."""
        self.since[robot] = now

    def defer(self, robot: str, to: str) -> None:
        """`robot` lets `to` go first: it ranks right after `to` (if it ranked higher)."""
        if self.outranks(robot, to):
            self.since[robot] = math.nextafter(self.since[to], math.inf)
            if self.key(robot) < self.key(to):  # equal times, earlier in the scenario order
                self.since[robot] = math.nextafter(self.since[robot], math.inf)

    # --- itineraries -------------------------------------------------------------------

    def publish(self, itinerary: Itinerary) -> bool:
        """Put `itinerary` in the schedule (replacing the robot's last one); whether its
        resources (in order) differ from the last one's."""
        old = self.itineraries.get(itinerary.robot)
        self.itineraries[itinerary.robot] = itinerary
        return old is None or old.resources() != itinerary.resources() or old.ends_at != itinerary.ends_at

    def withdraw(self, robot: str) -> None:
        self.itineraries.pop(robot, None)

    def blockers(self, robot: str, ways: dict[str, tuple], start: float, end: float) -> list[Conflict]:
        """The conflicts of a claim by `robot` of `ways` (resource -> way through) for the
        window [start, end] (from now) with the itineraries of the robots that go before it
        (`goes_before`)."""
        out = []
        for other in self.ranking():
            if other == robot or not self.goes_before(other, robot, start):
                continue
            it = self.itineraries.get(other)
            if it is None:
                continue
            for s in it.slots:
                if s.kind in EXCLUSIVE and s.resource in ways and s.way != ways[s.resource] \
                        and s.overlaps(start, end):
                    out.append(Conflict(robot, other, s.resource, (start, end), (s.start, s.end)))
        return out

    def conflicts(self, robot: str) -> list[tuple[str, Slot, Slot]]:
        """Every conflict of `robot`'s itinerary with the others': (other, mine, theirs)."""
        mine = self.itineraries.get(robot)
        if mine is None:
            return []
        out = []
        for other, it in self.itineraries.items():
            if other == robot:
                continue
            for a in mine.slots:
                for b in it.slots:
                    if conflicting(a, b, self.spacing):
                        out.append((other, a, b))
        return out

    def waiting_place_taken(self, robot: str, point: tuple[float, float], now: float) -> str | None:
        """The robot (outranking or not) already waiting within `spacing` of `point`."""
        for other, it in self.itineraries.items():
            if other == robot:
                continue
            for s in it.slots:
                if s.kind == WAIT and s.end > now and math.dist(s.point, point) < self.spacing:
                    return other
        return None


# --- what the liveness argument assumes of a scenario ------------------------------------

# the densest packing of equal discs in the plane covers pi / (2 sqrt 3) of it
_PACKING = math.pi / (2 * math.sqrt(3))


def location_capacity(radius: float, footprint: float) -> int:
    """How many robots (discs of radius `footprint`, a robot with its margin) can stand in a
    location of `radius` at once, their centres in it: the densest packing over the disc
    the centres may reach, `radius + footprint`, rounded down (an upper bound of the
    true count, so a scenario over it is over for sure)."""
    return int(_PACKING * ((radius + footprint) / footprint) ** 2)


def assumption_problems(scenario, navmap) -> list[str]:
    """Where `scenario` breaks what the schedule's liveness argument assumes (docs/traffic.md),
    each problem as "key path: what"; empty when it meets them all:
    - the graph is strongly connected (every itinerary can go on from wherever it ends);
    - every location, where itineraries end, is a place to stay out of the way: its centre
      outside the one-way lanes, farther than the claim distance from every door and clear
      of every narrow edge's passage;
    - the locations hold all the robots at once (`location_capacity`)."""
    import networkx as nx
    import numpy as np
    import shapely

    problems = []
    g = navmap.routes.graph
    if g.number_of_nodes() and not nx.is_strongly_connected(g):
        parts = sorted((sorted(c) for c in nx.strongly_connected_components(g)), key=lambda c: (-len(c), c))
        main = set(parts[0])
        for part in parts[1:]:
            n = part[0]
            way = "cannot be reached from" if not any(nx.has_path(g, m, n) for m in main) else "has no way back to"
            problems.append(f"graph: node {n} {way} node {sorted(main)[0]}: every itinerary must be "
                            "able to go on from where it ends (a strongly connected graph)")
    footprint = max(r.radius for r in scenario.robots) + scenario.planner.safety_margin
    world = navmap.world
    capacity = 0
    for name, loc in scenario.map.locations.items():
        where = f"map.locations.{name}"
        cx, cy = loc.center
        lane = world.lane_code(np.array([cx]), np.array([cy]))[0]
        if lane:
            problems.append(f"{where}: its centre lies in the one-way lane {world.lane_names[lane - 1]}: "
                            "a robot that ends its itinerary there cannot stay out of the way")
        for door_name, door in navmap.doors.items():
            if math.dist(loc.center, door.position) < navmap.door_claim_distance:
                problems.append(f"{where}: its centre is {math.dist(loc.center, door.position):.3g} from door "
                                f"{door_name}, nearer than the claim distance {navmap.door_claim_distance:.3g}: "
                                "robots staying there stand in the door's way")
        for edge in sorted(navmap.narrow_edges, key=sorted):
            a, b = sorted(edge)
            if name in edge:
                continue
            pa, pb = navmap.nodes[a], navmap.nodes[b]
            middle = shapely.LineString([(pa[0] + (pb[0] - pa[0]) * t, pa[1] + (pb[1] - pa[1]) * t) for t in (0.25, 0.75)])
            if middle.distance(shapely.Point(loc.center)) < footprint:
                problems.append(f"{where}: it lies in the passage of the narrow edge {a}-{b}: "
                                "robots staying there block it")
        capacity += location_capacity(loc.radius, footprint)
    if scenario.robots and capacity < len(scenario.robots):
        problems.append(f"robots: {len(scenario.robots)} robots, but the locations hold at most {capacity} "
                        f"at once (footprint {footprint:.3g}): itineraries must end where robots can stay")
    return problems


def check_assumptions(scenario, navmap) -> None:
    """Raise a `ScenarioError` naming the scenario file and each key path where `scenario`
    breaks the schedule's assumptions (`assumption_problems`)."""
    from rvspec.nav.model.scenario import ScenarioError

    problems = assumption_problems(scenario, navmap)
    if problems:
        file = getattr(scenario, "path", None) or scenario.name
        raise ScenarioError("\n".join(f"{file}: {p}" for p in problems))
