"""One robot's navigation stack: the paper's three layers composed, callable from a control loop.

    nav = Navigator(robot_spec, navmap, modules, rng, emit)
    decision = nav.decide(pose, others, now)      # the command for this control step
    ...                                           # the robot executes it for one step
    observation = nav.observe(pose, others, now)  # its monitors step with what it did

The mission layer (`mission.MissionLayer`) names the next location, the route layer
(`routes.RouteLayer`) the sub-goal and the point to steer to, the trajectory layer
(`dwa.TrajectoryPlanner`) the velocity command. `NavMap` is what every robot shares: the map,
the graph, the route planner, the distance fields, the traffic reservations and the traffic
schedule (`schedule.Schedule`: every robot's itinerary and one priority order over the robots).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import shapely

from rvspec.nav.mission.layer import MissionLayer, make_chooser, make_leg_times
from rvspec.nav.model.scenario import RobotSpec, Scenario
from rvspec.nav.model.world import DistanceField, World
from rvspec.nav.monitors import MissionMonitor, RouteMonitor, SafetyMonitor
from rvspec.nav.route.routes import RouteLayer, RoutePlanner
from rvspec.nav.route.schedule import Schedule, check_assumptions
from rvspec.nav.route.traffic import Reservations, narrow_edges
from rvspec.nav.trajectory.dwa import Decision, TrajectoryPlanner
from rvspec.nav.trajectory.labelling import MovingObstacles, OtherRobot

# cells closer than this to a wall are not free space for the distance fields; with 8-connected
# grid steps it must exceed half a cell diagonal so paths cannot slip through thin walls
_FIELD_CLEARANCE_CELLS = 1.2


@dataclass(frozen=True)
class Pose:
    """A robot's state as its control loop knows it: position, compass heading (radians,
    unwrapped), forward speed and turn rate (rad/s)."""

    x: float
    y: float
    heading: float
    v: float = 0.0
    omega: float = 0.0


class NavMap:
    """What all robots' navigators share: the world, graph, routes, fields and traffic claims.

    Every length here is derived from the scenario: from the largest robot radius `R` (the
    door points and distances) or from planner keys; see docs/scenario.md.
    """

    def __init__(self, scenario: Scenario, world: World, route_monitor: RouteMonitor):
        self.scenario = scenario
        self.world = world
        self.planner = scenario.planner
        self.nodes = scenario.graph.nodes
        self.locations = set(scenario.map.locations)
        self.route_monitor = route_monitor
        self.routes = RoutePlanner(scenario.graph, route_monitor)
        radius = max(r.radius for r in scenario.robots)
        # a door is passed through a point on each side of it, along its normal: the robot
        # lines up with the door before it enters and is clear of it (and of what lies right
        # behind it) when it leaves
        self.door_clearance = 0.6 * radius  # beyond the footprint and margin
        self.door_point_radius = 0.8 * radius
        # one robot at a time passes a door: it claims the door this near it, and a robot that
        # finds the door claimed waits this far out on its own side, clear of the way out
        self.door_claim_distance = 4.8 * radius
        self.door_wait_distance = 4.4 * radius
        # ... and gives the claim (or its place in the queue) up when it is this far away
        self.door_release_distance = 9.6 * radius
        # robots queueing for a door wait this far apart and this far off its axis, where the
        # footprint with its margin is clear of walls by half a radius
        self.queue_spacing = 2 * radius + 2 * self.planner.safety_margin
        self.wait_clearance = 1.5 * radius + self.planner.safety_margin
        # a sub-goal distance must drop by this to count as progress
        self.progress_step = 0.4 * radius
        # a robot that yields backs off to a node at most this far (geodesically)
        self.retreat_reach = 20.0 * radius
        self.waypoint_radius = self.planner.waypoint_radius
        self.doors = world.doors(radius)
        # door-to-door edges through a passage too narrow for two robots side by side: claimed
        # as one section (see RouteLayer.section)
        self.narrow = {
            frozenset((a, b)) for a, b in scenario.graph.edges
            if a in self.doors and b in self.doors
            and world.narrowest(self.nodes[a], self.nodes[b]) < 2 * radius + 1.5 * self.planner.safety_margin
        }
        # two-way edges along passages too narrow for two robots to pass head on (aisles,
        # corridors between halls): taken one way at a time, as doors are
        self.narrow_edges = narrow_edges(world, scenario.graph.edges, self.doors, radius, self.planner.safety_margin)
        self.reservations = Reservations()
        # the order in which robots take their turns (docs/traffic.md); a robot that has gone
        # ten stuck times without a new location goes before the robots it outranks everywhere
        self.schedule = Schedule(tuple(r.name for r in scenario.robots), self.queue_spacing,
                                 urgent_after=10 * self.planner.stuck_time)
        # (door, side, node before it) -> whether that node is the door's bay (RouteLayer.waits_back)
        self.bays: dict[tuple[str, int, str], bool] = {}
        self._fields: dict[str, DistanceField] = {}
        self._open_ways: dict[tuple, bool] = {}
        # the scenario must meet what the schedule's liveness argument assumes
        check_assumptions(scenario, self)

    def field(self, node: str, point: tuple[float, float] | None = None) -> DistanceField:
        """The geodesic distance field to a graph node, or to `point` under the name `node`
        (computed once, on first use)."""
        f = self._fields.get(node)
        if f is None:
            res = self.planner.grid_resolution
            target = self.nodes[node] if point is None else point
            f = self._fields[node] = DistanceField(self.world, target, res, _FIELD_CLEARANCE_CELLS * res)
        return f

    def in_sight(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether the straight line a-b crosses no wall."""
        return not shapely.LineString([a, b]).intersects(self.world.walls_geometry)

    def open_way(self, a: tuple[float, float], b: tuple[float, float], width: float) -> bool:
        """Whether the straight way a-b, `width` to each side, is clear of walls and touches
        no one-way lane (fixed geometry: worked out once per way)."""
        key = (a, b, width)
        known = self._open_ways.get(key)
        if known is None:
            way = shapely.LineString([a, b]).buffer(width)
            world = self.world
            known = self._open_ways[key] = not any(
                way.intersects(world.regions[name].geometry) for name in world.lane_names
            ) and self.clear_way(a, b, width)
        return known

    def clear_way(self, a: tuple[float, float], b: tuple[float, float], width: float) -> bool:
        """Whether the straight way a-b, `width` to each side, is clear of walls."""
        return shapely.LineString([a, b]).distance(self.world.walls_geometry) > width

    def nearest_by_way(self, x: float, y: float, exclude: str | None = None) -> str:
        """The graph node nearest to (x, y) by the way there (the distance fields: around
        walls, and the one-way lanes only their way), so a robot backing off in a lane is
        not sent against it."""
        return min((n for n in sorted(self.nodes) if n != exclude), key=lambda n: float(self.field(n)(x, y)))

    def nearest_node(self, x: float, y: float, exclude: str | None = None) -> str:
        """The nearest graph node in straight sight of (x, y) (geodesically nearest if none)."""
        names = sorted(self.nodes, key=lambda n: math.dist((x, y), self.nodes[n]))
        for n in names:
            if n == exclude:
                continue
            sight = shapely.LineString([(x, y), self.nodes[n]])
            if not sight.intersects(self.world.walls_geometry):
                return n
        return min((n for n in self.nodes if n != exclude), key=lambda n: float(self.field(n)(x, y)))


class Navigator:
    """The three layers of one robot, composed; `decide` and `observe` are its control loop.

    It keeps only what the robot itself can know: its monitors' states, its goal and route,
    and its progress. The others come in as `OtherRobot`s at each call.
    """

    def __init__(
        self, spec: RobotSpec, navmap: NavMap, modules: tuple, rng, emit: Callable[..., None],
        goal_choice: str = "nearest",
    ):
        """`modules`: the compiled (trajectory, mission) spec modules; `emit(kind, **data)`
        reports an event; `rng`: this robot's seeded generator."""
        traj_module, mission_module = modules
        scenario = navmap.scenario
        self.spec = spec
        self.name = spec.name
        self.map = navmap
        self.dt = scenario.simulation.time_step
        self.rng = rng
        self.emit = emit
        self.trajectory = TrajectoryPlanner(navmap.world, spec, scenario.planner, self.dt)
        self.safety = SafetyMonitor(traj_module, scenario.trajectory_spec.names)
        self.mission = MissionLayer(MissionMonitor(mission_module, spec.mission),
                                    make_chooser(goal_choice, rng), emit,
                                    make_leg_times(scenario.planner.leg_cost, goal_choice, navmap, spec.max_speed))
        self.route = RouteLayer(navmap, spec.name, spec.radius, emit, spec.max_speed)
        self.stuck_time = scenario.planner.stuck_time
        self.inside: set[str] = set()
        self.reached: list[str] = []
        self.violations = 0
        self.best_distance = math.inf
        self.progress_time = 0.0
        self.yield_node: str | None = None
        self.yield_until = -1.0
        self.last_reached_time = 0.0  # when it last reached a new location (or started)
        self.target_name: str | None = None  # what the route layer had it steer to last step
        self.wait_since: float | None = None  # when its current wait for a turn began
        self.longest_wait = 0.0  # the longest it waited for a turn (at a waiting place or stopped)

    # --- the control loop --------------------------------------------------------------

    def decide(self, pose: Pose, others: list[OtherRobot], now: float) -> Decision:
        """The command for this control step, from the robot's pose and what it is told of
        the other robots (their decided commands, for those that already chose this step)."""
        route = self.route
        route.now = now
        goal = self.mission.next_goal(lambda: self._here(pose), self.map.routes.cost, now)
        if goal != route.goal:
            if goal is None:
                route.goal = None
                route.set_route([], "goal")
            else:
                route.set_goal(goal, self._here(pose))
        route.detour(pose.x, pose.y, now, hold=4 * self.stuck_time)
        route.release_if_away(pose.x, pose.y)
        route.rejoin(pose.x, pose.y)
        route.advance(pose.x, pose.y, self.inside)
        if route.changed:
            route.changed = False
            self._reset_progress(now)
        target = route.target(pose.x, pose.y)
        route.publish(pose.x, pose.y)
        if route.waiting:
            if self.wait_since is None:
                self.wait_since = now
            self.longest_wait = max(self.longest_wait, now - self.wait_since)
        else:
            self.wait_since = None
        if target is None:
            # at the goal location while the mission monitor has not yet moved on (or done)
            node = goal if goal is not None else self.map.nearest_node(pose.x, pose.y)
            target = (node, self.map.nodes[node], 0.0)
        if target[0] != self.target_name:
            # a new point to steer to (a wait over, a wait begun): progress is measured
            # towards it from now, not against the distance to the one before (a robot that
            # has waited next to its wait point is otherwise "stuck" as soon as it may go on)
            self.target_name = target[0]
            self._reset_progress(now)
        if self.yield_until > now and self.yield_node is not None:
            goal_field = self.map.field(self.yield_node)
        else:
            if self.yield_node is not None:
                self.yield_node = None
                self._reset_progress(now)
            goal_field = self.map.field(target[0], target[1])
        obstacles = MovingObstacles.predicted(self._near(pose, others), self.dt, self.trajectory.steps)
        lane = next((k + 1 for k, n in enumerate(self.map.world.lane_names) if n in self.inside), 0)
        decision = self.trajectory.plan(
            pose.x, pose.y, pose.heading, pose.v, pose.omega, goal_field, obstacles, self.safety,
            stop=route.waiting == "here" or self.mission.finished, lane=lane,
        )
        if self.yield_until <= now and route.route:
            self._check_progress(pose, others, decision.goal_distance, now)
        return decision

    def observe(self, pose: Pose, others: list[OtherRobot], now: float) -> dict:
        """Step the robot's monitors with its actual state; returns the observation."""
        state = self.trajectory.labeller.observe(
            pose.x, pose.y, pose.heading, [(o.x, o.y, o.radius) for o in others])
        self.inside = state["inside"]
        bad = self.safety.step(state)
        self.verdicts = dict(self.safety.last_verdicts)
        if bad:
            self.violations += len(bad)
            self.emit("violation", layer="trajectory", properties=bad, x=round(pose.x, 4),
                      y=round(pose.y, 4), orientation=round(state["orientation"], 3),
                      explanations={name: self.safety.explain(name) for name in bad})
            # CA and OW are past-time safety properties: once violated they stay false, and
            # every candidate would fail from step 0 on. The violation is recorded; the
            # monitor restarts so the planner can tell futures apart again.
            self.safety.reset()
        self.mission.observe(state, now)
        goal = self.mission.goal
        if goal is not None and goal in self.inside and (not self.reached or self.reached[-1] != goal):
            self.reached.append(goal)
            self.last_reached_time = now
            self.map.schedule.reached(self.name, now)
            self.emit("reached", location=goal)
        return state

    # --- progress ----------------------------------------------------------------------

    def _here(self, pose: Pose) -> str:
        node = next((n for n in sorted(self.inside) if n in self.map.nodes), None)
        return node if node is not None else self.map.nearest_node(pose.x, pose.y)

    def _near(self, pose: Pose, others: list[OtherRobot]) -> list[OtherRobot]:
        """The others that can come within the margin of this robot over the horizon."""
        horizon = self.trajectory.steps * self.dt
        mine = self.trajectory.horizon_length + self.spec.radius + self.map.planner.safety_margin
        return [o for o in others
                if math.dist((o.x, o.y), (pose.x, pose.y)) <= mine + o.max_speed * horizon + o.radius]

    def _reset_progress(self, now: float) -> None:
        self.best_distance = math.inf
        self.progress_time = now

    def _check_progress(self, pose: Pose, others: list[OtherRobot], distance: float, now: float) -> None:
        """Waiting counts: a robot that gets no nearer its sub-goal for `stuck_time`, waiting
        for a section or not, is stuck; it gives way to robots queueing for what it holds,
        yields to robots close by, re-plans, or backs off."""
        if distance < self.best_distance - self.map.progress_step:
            self.best_distance = distance
            self.progress_time = now
            return
        if now - self.progress_time < self.stuck_time:
            return
        self._reset_progress(now)
        self.best_distance = distance
        self.emit("stuck", sub_goal=self.route.sub_goal, x=round(pose.x, 2), y=round(pose.y, 2),
                  waiting=bool(self.route.waiting))
        if self.route.waiting:
            return  # a section another robot holds: it is released when that robot is through
        # holding a section it cannot get into: let the next in the queue have it
        self.route.give_way()
        near = [o for o in others
                if math.dist((o.x, o.y), (pose.x, pose.y)) <= 4 * (o.radius + self.spec.radius)]
        if near and not any(o.yielding for o in near):
            retreat = self._retreat_node(pose, near)
            self.yield_node = retreat
            self.yield_until = now + self.stuck_time * self.rng.uniform(0.5, 1.5)
            self.emit("yield", to=retreat, until=round(self.yield_until, 3),
                      to_let_pass=[o.name for o in near])
            return
        # blocked without anyone to yield to: re-plan from the last node reached; with no
        # other way, back off to the nearest other node for a while and come at it afresh
        # (a robot the trajectory layer cannot get round a corner of a lane stays stuck else)
        if not self.route.replan(now, hold=4 * self.stuck_time):
            self.yield_node = self.map.nearest_by_way(pose.x, pose.y, exclude=self.route.sub_goal)
            self.yield_until = now + self.stuck_time * self.rng.uniform(0.5, 1.5)
            self.emit("back_off", to=self.yield_node, until=round(self.yield_until, 3))

    def _retreat_node(self, pose: Pose, blockers: list[OtherRobot]) -> str:
        """A nearby node to back off to, out of the blockers' way: far from them, near to me."""
        nodes = self.map.nodes
        best, best_value = None, -math.inf
        for n in sorted(nodes):
            if n == self.route.sub_goal:
                continue
            mine = float(self.map.field(n)(pose.x, pose.y))
            if mine > self.map.retreat_reach:
                continue
            value = min(math.dist(nodes[n], (o.x, o.y)) for o in blockers) - mine
            if value > best_value:
                best, best_value = n, value
        return best if best is not None else self.map.nearest_node(pose.x, pose.y, exclude=self.route.sub_goal)
