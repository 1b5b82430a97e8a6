"""Traffic: which parts of the graph robots must take turns on, and who holds them now.

Shared by every robot's route layer through `NavMap` (in a fleet, a small traffic service).

*Where robots take turns* is read off the map geometry, in units of the robot radius `R`
and the safety margin `m`, never from per-map constants:
- doors (graph nodes in wall gaps, `World.doors`) and door sections (doors joined by a
  door-to-door passage too narrow for two robots side by side), see `routes.RouteLayer`;
- *narrow edges* (`narrow_edges`): two-way graph edges between two nodes that are not doors,
  along a passage narrower than `passing_width(R, m)`: an aisle, a corridor between halls.

*Who may go* is decided by `Reservations`: a resource (a door, a narrow edge) is held by the
robots passing it one way; robots going the other way wait, first come first served, except
that the shared schedule (`schedule.Schedule`, docs/traffic.md) lets robots that have waited
long go first, at every resource.
"""

from __future__ import annotations

import math

import numpy as np
import shapely


def passing_width(radius: float, margin: float) -> float:
    """The free width two robots need to pass each other head on: both footprints with their
    margins on both sides, and one robot diameter to steer around each other (the shield
    stops a robot at the margin; without the slack they would stop face to face)."""
    return 2 * (2 * radius + 2 * margin) + 2 * radius


def edge_key(a: str, b: str) -> str:
    """The reservation name of the (undirected) graph edge a-b."""
    return "~".join(sorted((a, b)))


def free_width(walls: shapely.Geometry, a: tuple[float, float], b: tuple[float, float], reach: float) -> float:
    """The least free width across the passage from a to b, over the middle half of the
    segment (its ends sit in the open, at the passage's mouths): at each sample, the distance
    to the nearest wall on the left plus on the right, measured perpendicular to a-b, each
    capped at `reach`."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    if length == 0:
        return math.inf
    nx, ny = -dy / length, dx / length
    least = math.inf
    for t in np.linspace(0.25, 0.75, 21):
        px, py = a[0] + t * dx, a[1] + t * dy
        width = 0.0
        for side in (1.0, -1.0):
            ray = shapely.LineString([(px, py), (px + side * reach * nx, py + side * reach * ny)])
            hit = ray.intersection(walls)
            width += reach if hit.is_empty else shapely.Point(px, py).distance(hit)
        least = min(least, width)
    return least


def narrow_edges(world, edges, doors, radius: float, margin: float) -> frozenset[frozenset]:
    """The two-way edges between non-door nodes whose passage is narrower than
    `passing_width`: robots take such an edge one way at a time.

    One-way edges are left out (robots on them never meet head on, and follow each other);
    edges with a door at an end are the doors' business (door sections)."""
    directed = set(edges)
    limit = passing_width(radius, margin)
    out = set()
    for a, b in directed:
        if (b, a) not in directed or a in doors or b in doors or frozenset((a, b)) in out:
            continue
        if free_width(world.walls_geometry, world.nodes[a], world.nodes[b], 2 * limit) < limit:
            out.add(frozenset((a, b)))
    return frozenset(out)


class Reservations:
    """Who may pass which resource (a door, a narrow edge) now, and which way.

    A robot claims the resources of its next section all at once, each tagged with its way
    through: robots going the same way may hold a resource together (they follow each other),
    robots going the other way wait. Claims are given first come first served: a robot lines
    up in the queue of the section's first resource, and only the head of the queue may claim.
    A robot releases a resource when it is through, when its route no longer passes it, or
    when it is stuck or far away before entering (so a robot that cannot get there never
    blocks it for others).

    Why no circular wait can form: a robot holds claims only for the section it is about to
    enter or is in, and gets all of them at once or none, so no robot holds one resource while
    waiting for another; a waiting robot waits outside every section, off the ways out; and the
    queues give one global order (arrival) among robots waiting for the same section.
    """

    def __init__(self):
        self.holders: dict[str, set[str]] = {}
        self.tag: dict[str, tuple] = {}  # resource -> the way its holders go through
        self.queue: dict[str, list[str]] = {}  # resource -> robots waiting for it, first come first
        self.entered: dict[str, set[str]] = {}  # resource -> the holders already in its passage

    def enter(self, resource: str, robot: str) -> None:
        """`robot`, holding `resource`, is in its passage now (until it releases it)."""
        self.entered.setdefault(resource, set()).add(robot)

    def before(self, resources, robot: str) -> bool:
        """Whether robots other than `robot` hold one of `resources` and are not in it yet."""
        return any(r != robot and r not in self.entered.get(d, ())
                   for d in resources for r in self.holders.get(d, ()))

    def holds(self, resource: str, robot: str) -> bool:
        return robot in self.holders.get(resource, ())

    def held_by(self, robot: str) -> list[str]:
        return [d for d, rs in self.holders.items() if robot in rs]

    def opposed(self, ways: dict[str, tuple], robot: str) -> bool:
        """Whether another robot holds one of `ways`' resources going another way."""
        return any(self.holders.get(d, set()) - {robot} and self.tag[d] != t for d, t in ways.items())

    def held_going(self, resource: str, way: tuple, robot: str) -> bool:
        """Whether robots other than `robot` hold `resource` going `way`."""
        return bool(self.holders.get(resource, set()) - {robot}) and self.tag.get(resource) == way

    def line_up(self, resource: str, robot: str) -> int:
        """Put `robot` in the queue for `resource` (once); its place in the queue, 0 first."""
        q = self.queue.setdefault(resource, [])
        if robot not in q:
            q.append(robot)
        return q.index(robot)

    def others_waiting(self, resource: str, robot: str) -> bool:
        """Whether robots other than `robot` queue for `resource`."""
        return any(r != robot for r in self.queue.get(resource, ()))

    def let_next_go(self, resource: str, robot: str) -> None:
        """Put `robot` second in `resource`'s queue, behind the robot at its head: a stuck
        robot lets one robot go first, then has its turn again (so it cannot starve)."""
        q = self.queue.setdefault(resource, [])
        if robot in q:
            q.remove(robot)
        q.insert(min(1, len(q)), robot)

    def leave(self, robot: str, keep: str | None = None) -> None:
        """Take `robot` out of every queue but `keep`'s."""
        for resource, q in self.queue.items():
            if resource != keep and robot in q:
                q.remove(robot)

    def claim(self, doors: tuple[str, ...], robot: str, tag: tuple) -> bool:
        """Claim all of `doors` for `robot` going the way `tag`, or none of them (robots
        going another way hold one); whether `robot` holds them all now."""
        return self.claim_ways({d: tag for d in doors}, robot)

    def claim_ways(self, ways: dict[str, tuple], robot: str) -> bool:
        """Claim every resource of `ways` (resource -> way through) for `robot`, or none."""
        if any(self.holders.get(d) and self.tag[d] != t for d, t in ways.items()):
            return False
        for d, t in ways.items():
            self.holders.setdefault(d, set()).add(robot)
            self.tag[d] = t
        return True

    def release(self, resource: str, robot: str) -> None:
        rs = self.holders.get(resource)
        if rs and robot in rs:
            rs.discard(robot)
            self.entered.get(resource, set()).discard(robot)
            if not rs:
                del self.holders[resource]
                del self.tag[resource]

    def release_all(self, robot: str) -> list[str]:
        """Release every resource `robot` holds; the resources released."""
        gone = self.held_by(robot)
        for d in gone:
            self.release(d, robot)
        return gone
