"""Observations for the specs, computed for arrays of poses at once.

The same code labels the robot's real state (one pose) and the planners' candidate rollouts
(N x T poses), so a chosen rollout's first step and the real step are labelled identically.

Signals produced (the names the specs use):
  inside      set of region names containing the robot's centre (rooms, locations, one-ways)
  outside     every region name the robot is not inside
  orientation compass heading in degrees, [0, 360): 0 north (+y), 90 east (+x)
  dangerously_close  {"obstacles"} when the footprint grown by the safety margin touches a
              wall or another robot's footprint, else the empty set
  clearance   the free distance (dm) from the footprint grown by the safety margin to the
              nearest wall or other robot's footprint: dangerously_close exactly where it is
              <= 0 (in the rollouts; the single pose's own test rounds alike but for the last
              digit); the numeric signal whose robustness `clearance > 0` is
  visit       {node} (route checks only; see routes.py)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rvspec.nav.model.dynamics import brake_ramp, compass_degrees, future_after, rollout_profile
from rvspec.nav.model.world import Region, SegmentSet, World

OBSTACLES = "obstacles"


@dataclass(frozen=True)
class OtherRobot:
    """What a robot's navigator is told of another robot at a control step."""

    name: str
    x: float
    y: float
    heading: float  # radians, compass
    v: float
    omega: float  # rad/s
    radius: float
    max_accel: float
    max_turn_accel: float  # rad/s^2
    max_speed: float
    decided: tuple[float, float] | None = None  # its command (v, omega) for this step, if chosen
    yielding: bool = False  # it is backing off to let others pass

    def first_commands(self, dt: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Its first command when stopping (the decided one, or, undecided, the first step of
        a full brake from now) and when holding (decided, or its current command)."""
        if self.decided is not None:
            return self.decided, self.decided
        v = max(0.0, self.v - self.max_accel * dt)
        w = math.copysign(max(0.0, abs(self.omega) - self.max_turn_accel * dt), self.omega)
        return (v, w), (self.v, self.omega)

    def stopping_future(self, dt: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Its centres over steps 1..steps if it brakes fully after its decided command (or, not
        decided yet, brakes fully from now): exactly what it executes when braking."""
        (v, w), _ = self.first_commands(dt)
        return future_after(self.x, self.y, self.heading, v, w, self.max_accel, self.max_turn_accel, dt, steps)


_NO_OBSTACLES: dict[int, MovingObstacles] = {}


@dataclass
class MovingObstacles:
    """Other robots' predicted centres over the horizon: x, y of shape (M, T); radius (M,)."""

    x: np.ndarray
    y: np.ndarray
    radius: np.ndarray
    # rows that are courtesy copies (holding futures), not part of the safety guarantee;
    # None: every row is binding
    courtesy: np.ndarray | None = None

    def binding_only(self) -> MovingObstacles | None:
        """The rows the guarantee rests on (the stopping futures), or None when every row
        already is one."""
        if self.courtesy is None or not self.courtesy.any():
            return None
        keep = ~self.courtesy
        return MovingObstacles(self.x[keep], self.y[keep], self.radius[keep])

    @classmethod
    def none(cls, steps: int) -> MovingObstacles:
        """No other robot (one read-only instance per horizon, shared)."""
        empty = _NO_OBSTACLES.get(steps)
        if empty is None:
            empty = _NO_OBSTACLES[steps] = cls(np.zeros((0, steps)), np.zeros((0, steps)), np.zeros(0))
            for a in (empty.x, empty.y, empty.radius):
                a.flags.writeable = False
        return empty

    @classmethod
    def predicted(cls, others: list[OtherRobot], dt: float, steps: int) -> MovingObstacles:
        """Two copies of each other robot. Its stopping future (`OtherRobot.stopping_future`):
        the discrete brake exactly as executed, which is what keeps the guarantee (see
        `TrajectoryPlanner.plan`). And its holding future, so that a robot does not plan to
        cross another's way; an undecided robot's holding copy is grown by what its own
        window lets it deviate in one step (half its accelerations times dt squared), or its
        choice could leave no gap it can take."""
        if not others:
            return cls.none(steps)
        # row 2k: robot k stopping, row 2k + 1: holding; all rolled out in one call
        pose = np.array([(o.x, o.y, o.heading) for o in others for _ in (0, 1)])
        firsts = [o.first_commands(dt) for o in others]
        stop = np.array([c[0] for c in firsts])
        hold = np.array([c[1] for c in firsts])
        accel = np.array([o.max_accel for o in others])[:, None]
        turn_accel = np.array([o.max_turn_accel for o in others])[:, None]
        vs = np.empty((2 * len(others), steps))
        ws = np.empty_like(vs)
        vs[0::2], ws[0::2] = brake_ramp(stop[:, 0], stop[:, 1], accel, turn_accel, dt, steps)
        vs[1::2] = hold[:, 0:1]
        ws[1::2] = hold[:, 1:2]
        xs, ys, _ = rollout_profile(pose[:, 0:1], pose[:, 1:2], pose[:, 2:3], vs, ws, dt)
        radius = np.array([
            r for o in others
            for r in (o.radius, o.radius + (0.0 if o.decided is not None else
                                            0.5 * (o.max_accel + o.v * o.max_turn_accel) * dt * dt))
        ])
        courtesy = np.zeros(2 * len(others), dtype=bool)
        courtesy[1::2] = True
        return cls(xs, ys, radius, courtesy)

    @classmethod
    def constant_velocity(cls, states, dt: float, steps: int, decel: float | None = None) -> MovingObstacles:
        """Predict robots straight ahead at constant velocity over steps 1..steps of dt.

        Each state is (x, y, heading_rad, v, radius, t0): the robot is at (x, y) at time t0
        (0: now; dt: a robot whose next pose is already decided). With `decel`, each robot is
        also predicted braking at that rate from t0 (a second, stopping copy of it).
        """
        if not states:
            return cls.none(steps)
        a = np.asarray(states, dtype=float)
        t = np.maximum(dt * np.arange(1, steps + 1)[None, :] - a[:, 5:6], 0.0)
        travel = a[:, 3:4] * t
        if decel is not None and decel > 0:
            stop = np.minimum(t, a[:, 3:4] / decel)
            travel = np.vstack([travel, a[:, 3:4] * stop - 0.5 * decel * stop * stop])
            a = np.vstack([a, a])
        x = a[:, 0:1] + np.sin(a[:, 2:3]) * travel
        y = a[:, 1:2] + np.cos(a[:, 2:3]) * travel
        return cls(x, y, a[:, 4])


@dataclass
class Labels:
    """Labels of poses of shape S (e.g. (N, T)), plus the clearances the DWA scores."""

    orientation: np.ndarray  # degrees
    inside: dict[str, np.ndarray]  # only regions that can be reached; the rest are all-False
    dangerously_close: np.ndarray
    clearance: np.ndarray  # free distance from the footprint to the nearest wall or robot
    # each rollout's least robustness under the trajectory spec (planner.score: robustness)
    robustness: np.ndarray | None = None


class Labeller:
    """Labels poses of one robot in one world."""

    def __init__(
        self, world: World, radius: float, margin: float, observed: set[str] | None = None,
        clearance_cap: float = 0.0,
    ):
        """`observed`: the region names the rollouts' monitor reads (None: all of them)."""
        self.world = world
        self.radius = radius
        self.margin = margin
        self.clearance_cap = max(clearance_cap, margin)
        self.observed = None if observed is None else set(observed) & set(world.regions)
        # the regions rollouts are labelled for, in the map's order: the lanes are labelled
        # whatever the monitor reads, the planner itself needs them
        self.rollout_regions = [
            r for r in world.regions.values() if self.observed is None or r.name in self.observed or r.kind == "oneway"
        ]
        self._region_rows: dict[tuple[str, ...], np.ndarray] = {}  # index rows per region list
        self.batch_region_names = (
            world.region_names if observed is None else tuple(n for n in world.region_names if n in self.observed)
        )
        # per map-index cell (`MapIndex.cells`, the off-grid entry last): the wall gap
        # `label` starts from and whether the exact distance is needed there, the same
        # operations as `label` does per point, done once per cell
        index = world.index
        self._cell_gap = index.wall_distance - radius
        self._cell_near = ~(index.wall_distance - index.slack > radius + margin)

    # False: `label_rollouts` runs the reference code (`label`), the one the fast path is
    # tested against
    fast = True

    def label(
        self,
        x: np.ndarray,
        y: np.ndarray,
        heading: np.ndarray,
        walls: SegmentSet,
        regions: list[Region],
        obstacles: MovingObstacles,
        orientation: np.ndarray | None = None,
    ) -> Labels:
        """Label poses x, y, heading (radians) of shape (N, T) against the given walls/regions;
        `orientation`, if given, is `compass_degrees(heading)` already worked out.

        Obstacle positions are per time step: obstacles.x[:, t] is compared with x[:, t].
        The map index answers points far from walls and region boundaries; the rest get the
        exact segment-distance and point-in-polygon tests.
        """
        index = self.world.index
        cells = index.cells(x, y)
        wall_distance = index.wall_distance[cells]
        # only where the footprint may touch the margin is the exact distance needed; elsewhere
        # the grid's reading (within `slack` of it) serves the clearance heuristic
        near = ~(wall_distance - index.slack > self.radius + self.margin)
        wall_gap = wall_distance - self.radius
        if np.logical_or.reduce(near, axis=None):  # near.any() without its Python layer
            wall_gap[near] = walls.distance(x[near], y[near]) - self.radius
        close = wall_gap <= self.margin
        if obstacles.radius.size:
            # obstacles as the outermost axis: (M, N, T), the few obstacles make a poor innermost one
            dx = x - obstacles.x[:, None, :]
            dy = y - obstacles.y[:, None, :]
            reach = (self.radius + obstacles.radius)[:, None, None]
            robot_gap = np.minimum.reduce(np.sqrt(dx * dx + dy * dy) - reach, axis=0)
            close = close | (robot_gap <= self.margin)
            clearance = np.minimum(wall_gap, robot_gap)
        else:
            clearance = wall_gap
        inside = {}
        if regions:
            # every region's status of every point in one gather: (regions, points)
            rows = self._region_rows.get(tuple(r.name for r in regions))
            if rows is None:
                rows = self._region_rows[tuple(r.name for r in regions)] = np.array(
                    [index.region_row[r.name] for r in regions])
            status = index.region_status[rows[:, None], cells.ravel()]
            shape = (len(regions),) + cells.shape
            unsure = status == 2
            for reg, a, doubt, any_doubt in zip(
                regions, (status == 1).reshape(shape), unsure.reshape(shape), np.logical_or.reduce(unsure, axis=1), strict=True
            ):
                if any_doubt:
                    a[doubt] = reg.contains(x[doubt], y[doubt])
                inside[reg.name] = a
        if orientation is None:
            orientation = compass_degrees(heading)
        return Labels(orientation, inside, close, clearance)

    def label_rollouts(self, x, y, heading, obstacles: MovingObstacles, reach: float, orientation=None) -> Labels:
        """Label rollouts starting near (x[0, 0], y[0, 0]), using only map parts within reach."""
        x0, y0 = float(x[0, 0]), float(y[0, 0])
        regions = self.world.regions_near(x0, y0, reach, self.rollout_regions)
        if self.fast:
            return self._label_rollouts_fast(x, y, heading, x0, y0, reach, regions, obstacles, orientation)
        walls = self.world.walls_near(x0, y0, reach)
        return self.label(x, y, heading, walls, regions, obstacles, orientation)

    def _label_rollouts_fast(self, x, y, heading, x0, y0, reach, regions, obstacles, orientation) -> Labels:
        """`label` of rollouts, the same numbers, as `label_map` and `with_obstacles` work
        it out."""
        if orientation is None:
            orientation = compass_degrees(heading)
        (mapped,) = label_map([(self, x, y, orientation, x0, y0, reach, regions)])
        return self.with_obstacles(mapped, obstacles)

    def with_obstacles(self, mapped: MapLabels, obstacles: MovingObstacles) -> Labels:
        """The rollouts' labels: `mapped` (walls and regions) with the other robots added,
        the same operations as `label`."""
        if obstacles.radius.size:
            # obstacles as the outermost axis: (M, N, T), the few obstacles make a poor innermost one
            dx = mapped.x - obstacles.x[:, None, :]
            dy = mapped.y - obstacles.y[:, None, :]
            reach = (self.radius + obstacles.radius)[:, None, None]
            robot_gap = np.minimum.reduce(np.sqrt(dx * dx + dy * dy) - reach, axis=0)
            close = mapped.close | (robot_gap <= self.margin)
            clearance = np.minimum(mapped.wall_gap, robot_gap)
        else:
            close, clearance = mapped.close, mapped.wall_gap
        return Labels(mapped.orientation, mapped.inside, close, clearance)

    def _observe_fast(self, x: float, y: float, heading: float, others, clearance: bool) -> dict:
        """`observe` with the compass heading on Python floats (`compass_degrees_of`) and the
        exact region test's arrays made only for a cell near a boundary: the same state."""
        world = self.world
        self.last_wall_distance = wall = world.walls.distance_to(float(x), float(y))
        close = wall - self.radius <= self.margin
        if not close:
            reach = self.radius + self.margin
            close = any(math.hypot(x - ox, y - oy) - (reach + orad) <= 0.0 for ox, oy, orad in others)
        status = world.index.region_status[:, world.index.cell(x, y)].tolist()  # rows in world.regions order
        inside = set()
        point = None
        for (name, reg), known in zip(world.regions.items(), status, strict=True):
            if known == 1:
                inside.add(name)
            elif known == 2:
                if point is None:
                    point = (np.array([x]), np.array([y]))
                if reg.contains(*point)[0]:
                    inside.add(name)
        state = {
            "orientation": compass_degrees_of(heading),
            "inside": inside,
            "outside": set(world.region_names) - inside,
            "dangerously_close": {OBSTACLES} if close else set(),
        }
        if clearance:  # as `label` computes it: the smallest gap, less the margin
            gap = min([wall - self.radius]
                      + [math.hypot(x - ox, y - oy) - (self.radius + orad) for ox, oy, orad in others])
            state["clearance"] = float(gap - self.margin)
        return state

    def observe(self, x: float, y: float, heading: float, others, clearance: bool = True) -> dict:
        """The monitor state of one real pose; `others` are (x, y, radius) of other robots;
        with `clearance`, the numeric `clearance` signal too.

        Same tests as `label`, written for a single point (this runs once per robot and step).
        """
        world = self.world
        if self.fast:
            return self._observe_fast(x, y, heading, others, clearance)
        px = np.array([x])
        py = np.array([y])
        self.last_wall_distance = world.walls.distance_to(float(x), float(y))
        close = self.last_wall_distance - self.radius <= self.margin
        if not close:
            reach = self.radius + self.margin
            close = any(math.hypot(x - ox, y - oy) - (reach + orad) <= 0.0 for ox, oy, orad in others)
        status = world.index.region_status[:, world.index.cell(x, y)]  # rows in world.regions order
        inside = {
            name for (name, reg), known in zip(world.regions.items(), status, strict=True)
            if known == 1 or known == 2 and reg.contains(px, py)[0]
        }
        state = {
            "orientation": float(compass_degrees(heading)),
            "inside": inside,
            "outside": set(world.region_names) - inside,
            "dangerously_close": {OBSTACLES} if close else set(),
        }
        if clearance:  # as `label` computes it: the smallest gap, less the margin
            gap = min([self.last_wall_distance - self.radius]
                      + [math.hypot(x - ox, y - oy) - (self.radius + orad) for ox, oy, orad in others])
            state["clearance"] = float(gap - self.margin)
        return state


@dataclass
class MapLabels:
    """What `Labeller.label` finds of rollouts from the map alone: the walls and the
    regions, before other robots are added (`Labeller.with_obstacles`). Read-only: the
    planner may combine them with two sets of obstacles."""

    x: np.ndarray
    y: np.ndarray
    orientation: np.ndarray
    inside: dict[str, np.ndarray]
    close: np.ndarray  # dangerously close to a wall
    wall_gap: np.ndarray


# up to this many wall segments, the exact wall distances of several robots' points are
# one (segments, points) pass, each point's minimum over its own robot's walls; beyond it,
# each robot's points against its own subset of the walls
_SHARED_WALLS_LIMIT = 96


def _exact_wall_gaps(lab, jobs, members, bounds, needing, xs, ys, near, wall_gap) -> None:
    """`label`'s exact wall gap of the points `near` a wall of the robots `needing` it (indices
    into `members`), in one pass: per (segment, robot) `World.walls_near`'s test (the same
    distance of the robot's start to the segment against its reach), per (segment, point)
    `SegmentSet.distance`'s squared distance, and per point the least over the segments near
    its robot (the same values as the robot's own subset gives: the minimum is exact, and a
    segment left out counts as infinitely far, as an empty subset's distance is)."""
    walls = lab.world.walls
    x0 = np.array([jobs[members[j]][4] for j in needing])
    y0 = np.array([jobs[members[j]][5] for j in needing])
    reach = np.array([jobs[members[j]][6] for j in needing])
    rx = x0 - walls.ax[:, None]
    ry = y0 - walls.ay[:, None]
    dx, dy = walls.dx[:, None], walls.dy[:, None]
    t = np.minimum(np.maximum((rx * dx + ry * dy) * walls.inv_length2[:, None], 0.0), 1.0)
    own = np.hypot(rx - t * dx, ry - t * dy) <= reach  # (segments, robots)
    points = [np.flatnonzero(near[bounds[j][0]:bounds[j][1]]) + bounds[j][0] for j in needing]
    owner = np.repeat(np.arange(len(needing)), [p.size for p in points])
    points = np.concatenate(points)
    px = xs[points][None, :]
    py = ys[points][None, :]
    rx = px - walls.ax[:, None]
    ry = py - walls.ay[:, None]
    t = np.minimum(np.maximum((rx * dx + ry * dy) * walls.inv_length2[:, None], 0.0), 1.0)
    ex = rx - t * dx
    ey = ry - t * dy
    d2 = np.where(own[:, owner], ex * ex + ey * ey, np.inf)
    wall_gap[points] = np.sqrt(np.minimum.reduce(d2, axis=0)) - lab.radius


def label_map(jobs: list[tuple]) -> list[MapLabels]:
    """`MapLabels` of several robots' rollouts at once; each job is (labeller, x, y,
    orientation, x0, y0, reach, regions): rollouts x, y (N, T) starting near (x0, y0), the
    walls within `reach` of it and the `regions` (`World.regions_near`) as `label_rollouts`
    takes them. The numbers are `Labeller.label`'s, each point's worked out by the same
    operations: robots with the same labelling tables (world, radius and margin) share one
    pass over their points (map cells, the tables' wall gap and nearness, the regions'
    statuses, the exact point-in-region tests of the cells near a boundary), each robot's
    points near a wall get the exact distance to the walls near that robot, as in `label`.
    The numpy calls are then per step rather than per robot."""
    out: list[MapLabels | None] = [None] * len(jobs)
    groups: dict[tuple, list[int]] = {}
    for k, job in enumerate(jobs):
        lab = job[0]
        groups.setdefault((id(lab.world), lab.radius, lab.margin), []).append(k)
    for members in groups.values():
        lab = jobs[members[0]][0]
        world, index = lab.world, lab.world.index
        if len(members) == 1:
            xs, ys = jobs[members[0]][1], jobs[members[0]][2]
            bounds = [(0, xs.size)]
        else:
            xs = np.concatenate([jobs[k][1].reshape(-1) for k in members])
            ys = np.concatenate([jobs[k][2].reshape(-1) for k in members])
            ends = np.cumsum([jobs[k][1].size for k in members]).tolist()
            bounds = list(zip([0, *ends[:-1]], ends, strict=True))
        cells = index.cells(xs, ys)
        wall_gap = lab._cell_gap[cells]
        near = lab._cell_near[cells]
        if len(members) == 1:
            any_near = [bool(np.logical_or.reduce(near, axis=None))]
        else:
            any_near = np.logical_or.reduceat(near, [a for a, _ in bounds]).tolist()
        needing = [j for j, needed in enumerate(any_near) if needed]
        walls = world.walls
        if len(needing) > 1 and isinstance(walls, SegmentSet) and 0 < len(walls) <= _SHARED_WALLS_LIMIT:
            _exact_wall_gaps(lab, jobs, members, bounds, needing, xs, ys, near, wall_gap)
            any_near = [False] * len(members)
        for k, (a, b), needed in zip(members, bounds, any_near, strict=True):
            if needed:
                _, jx, jy, _, x0, y0, reach, _ = jobs[k]
                walls = world.walls_near(x0, y0, reach)
                if len(members) == 1:
                    wall_gap[near] = walls.distance(jx[near], jy[near]) - lab.radius
                else:
                    part, part_near = wall_gap[a:b], near[a:b]
                    part[part_near] = walls.distance(xs[a:b][part_near], ys[a:b][part_near]) - lab.radius
        close = wall_gap <= lab.margin
        # the regions any member labels, in the map's order
        wanted = {r.name: r for k in members for r in jobs[k][7]}
        regions = sorted(wanted.values(), key=lambda r: index.region_row[r.name])
        if regions:
            key = tuple(r.name for r in regions)
            rows = lab._region_rows.get(key)
            if rows is None:
                rows = lab._region_rows[key] = np.array([index.region_row[name] for name in key])
            flat_cells = cells.reshape(-1)
            status = index.region_status[rows[:, None], flat_cells]  # (regions, points)
            unsure = status == 2
            inside_all = status == 1
            flat_x, flat_y = xs.reshape(-1), ys.reshape(-1)
            for reg, a, doubt, any_doubt in zip(regions, inside_all, unsure, np.logical_or.reduce(unsure, axis=1),
                                                strict=True):
                if any_doubt:
                    a[doubt] = reg.contains(flat_x[doubt], flat_y[doubt])
            row_of = {r.name: j for j, r in enumerate(regions)}
        for k, (a, b) in zip(members, bounds, strict=True):
            _, jx, jy, orientation, _, _, _, own = jobs[k]
            shape = jx.shape
            inside = {r.name: inside_all[row_of[r.name], a:b].reshape(shape) for r in own}
            out[k] = MapLabels(jx, jy, orientation, inside, close.reshape(-1)[a:b].reshape(shape),
                               wall_gap.reshape(-1)[a:b].reshape(shape))
    return out


def compass_degrees_of(heading: float) -> float:
    """`compass_degrees` of one heading on Python floats: `math.degrees` multiplies by the
    same 180 / pi as numpy's `degrees`, and a float's `%` is numpy's `mod` (fmod, then the
    sign of the divisor), so the same number (tested)."""
    return math.degrees(heading) % 360.0


def batch_inputs(labels: Labels, region_names: tuple[str, ...], reads=None, margin: float = 0.0) -> dict:
    """`Monitor.batch` inputs for labelled rollouts (N, T); `reads`, if given, the signal
    and predicate names the monitor reads (the others are left out); `margin` the safety
    margin (the `clearance` signal is the labels' clearance less it)."""
    shape = labels.orientation.shape
    inputs = {"orientation": labels.orientation, "dangerously_close": {OBSTACLES: labels.dangerously_close}}
    if reads is None or "clearance" in reads:
        inputs["clearance"] = labels.clearance - margin
    want_inside = reads is None or "inside" in reads
    want_outside = reads is None or "outside" in reads
    inside = {}
    outside = {}
    false = true = None  # made when a region out of reach needs them
    for name in region_names:
        a = labels.inside.get(name)
        if a is None and false is None:
            false = np.zeros(shape, dtype=bool)
            true = np.ones(shape, dtype=bool)
        if want_inside:
            inside[name] = false if a is None else a
        if want_outside:
            outside[name] = true if a is None else ~a
    if want_inside:
        inputs["inside"] = inside
    if want_outside:
        inputs["outside"] = outside
    return inputs
