"""The multi-robot simulation loop and its outputs.

Per robot and control step: the mission monitor's goals pick the goal location (mission
layer), a monitor-checked route over the graph gives the sub-goals (route layer), and a
monitor-checked DWA picks the velocity command (trajectory layer). All robots plan from the
same instant, then all move; then each robot's monitors step once with what it actually did.
"""

from __future__ import annotations

import csv
import json
import math
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely

from .dwa import Decision, TrajectoryPlanner
from .dynamics import compass_degrees
from .labelling import MovingObstacles
from .mission import choose_goal
from .monitors import MissionMonitor, RouteMonitor, SafetyMonitor, load_spec_module
from .routes import RoutePlanner
from .scenario import RobotSpec, Scenario, load_scenario
from .world import DistanceField, World

# cells closer than this to a wall are not free space for the distance fields; with 8-connected
# grid steps it must exceed half a cell diagonal so paths cannot slip through thin walls
_FIELD_CLEARANCE_CELLS = 1.2
# a door is passed through two points on its normal, one each side: the robot lines up with the
# door before it enters and is clear of it (and of what lies right behind it) when it leaves
_DOOR_POINT_RADIUS = 1.0
_DOOR_POINT_BEYOND_FOOTPRINT = 0.75
# one robot at a time passes a door: it claims the door this near it, and a robot that finds
# the door claimed waits this far out on its own side, clear of the way out
_DOOR_CLAIM_DISTANCE = 6.0
_DOOR_WAIT_DISTANCE = 5.5


@dataclass
class Robot:
    """One robot's state, its three layers and its running statistics."""

    spec: RobotSpec
    planner: TrajectoryPlanner
    safety: SafetyMonitor
    mission: MissionMonitor
    x: float
    y: float
    heading: float  # radians, compass, unwrapped
    v: float = 0.0
    omega: float = 0.0
    goal: str | None = None
    route: list[str] = field(default_factory=list)
    target: int = 0  # index in route of the current sub-goal
    leg_monitor: object = None  # route monitor state of the current leg (real visits)
    best_distance: float = math.inf
    progress_time: float = 0.0
    passage: tuple | None = None  # (door, side, phase) while the sub-goal is a door
    waiting: bool | str = False  # for a door another robot passes: "here" (stop) or "back"
    yield_node: str | None = None
    yield_until: float = -1.0
    braking: bool = False
    inside: set = field(default_factory=set)
    distance: float = 0.0
    min_wall_clearance: float = math.inf
    min_robot_distance: float = math.inf
    violations: int = 0
    brakes: int = 0
    brake_steps: int = 0
    reached: list = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def sub_goal(self) -> str | None:
        return self.route[self.target] if self.route else None


# --- recording hook (rvspec/nav/mcap_log.py writes runs as MCAP through it) -----------------


@dataclass(frozen=True)
class StepRecord:
    """One robot at one control step, as the simulator observed and judged it: the pose
    (x, y; compass heading in degrees), v (dm/s), omega (deg/s, as in trajectories.csv),
    the observation its safety monitor read, that monitor's verdicts {property: holds},
    and the location it is heading for (None before the first goal)."""

    time: float
    robot: str
    x: float
    y: float
    heading_deg: float
    v: float
    omega: float
    observation: dict
    verdicts: dict
    goal: str | None


class Simulation:
    """A scenario being simulated; `run` drives it, `step` advances one control step.
    Every object in `recorders` gets `record(StepRecord)` per robot and step (the first at
    time 0, from the constructor) and `close()` is the caller's business."""

    def __init__(self, scenario: Scenario, recorders=()):
        self.recorders = list(recorders)
        self.scenario = scenario
        file = str(scenario.path)
        self.world = World.from_scenario(scenario)
        self.dt = scenario.simulation.time_step
        self.planner_spec = scenario.planner
        self.rng = random.Random(scenario.simulation.seed)
        traj_module = load_spec_module(scenario.trajectory_spec, "specs.trajectory", "properties", file)
        route_module = load_spec_module(scenario.route_spec, "specs.route", "properties", file)
        mission_module = load_spec_module(scenario.mission_spec, "specs.mission", "missions", file)
        self.route_monitor = RouteMonitor(route_module, scenario.route_spec.names)
        self.routes = RoutePlanner(scenario.graph, self.route_monitor)
        self.locations = set(scenario.map.locations)
        self._fields: dict[str, DistanceField] = {}
        self.doors = self.world.doors()
        self.door_claims: dict[str, str] = {}
        self._chooser = None  # the mission_planner.PlanChooser, made on first use
        self._plan_status: dict[str, tuple] = {}  # robot -> mission status the plan was asked at
        self._plans_logged: dict[str, tuple] = {}  # robot -> last plan written to the events
        self.robots = [
            Robot(
                spec=r,
                planner=TrajectoryPlanner(self.world, r, scenario.planner, self.dt),
                safety=SafetyMonitor(traj_module, scenario.trajectory_spec.names),
                mission=MissionMonitor(mission_module, r.mission),
                x=r.start[0],
                y=r.start[1],
                heading=math.radians(r.start[2]),
                v=r.start_speed,
            )
            for r in scenario.robots
        ]
        self.time = 0.0
        self.steps = 0
        self.events: list[dict] = []
        self.rows: list[tuple] = []
        self._observe_all()

    # --- helpers -------------------------------------------------------------------------

    def field(self, node: str, point: tuple[float, float] | None = None) -> DistanceField:
        """The geodesic distance field to a graph node, or to `point` under the name `node`
        (computed once, on first use)."""
        f = self._fields.get(node)
        if f is None:
            res = self.planner_spec.grid_resolution
            target = self.scenario.graph.nodes[node] if point is None else point
            f = DistanceField(self.world, target, res, _FIELD_CLEARANCE_CELLS * res)
            self._fields[node] = f
        return f

    def _target(self, robot: Robot) -> tuple[str, tuple[float, float], float] | None:
        """The point the trajectory layer steers to now: (field name, point, reach radius)."""
        node = robot.sub_goal
        if node is None:
            return None
        door = self.doors.get(node)
        if door is None:
            radius = self.planner_spec.waypoint_radius
            return node, self.scenario.graph.nodes[node], radius
        if robot.passage is None or robot.passage[0] != node:
            robot.passage = (node, self._approach_side(robot, door), 0)
        _, side, phase = robot.passage
        holder = self.door_claims.get(node)
        if holder is None and math.dist((robot.x, robot.y), door.position) <= _DOOR_CLAIM_DISTANCE:
            holder = self.door_claims[node] = robot.name
        robot.waiting = holder is not None and holder != robot.name and phase == 0
        if robot.waiting:
            wait = door.side_point(side, _DOOR_WAIT_DISTANCE)
            robot.waiting = "here" if (
                math.dist((robot.x, robot.y), door.position) >= _DOOR_WAIT_DISTANCE - 1.0
                or self.world.lane_code(np.array([wait[0]]), np.array([wait[1]]))[0]
            ) else "back"
            return f"{node}{side:+d}@wait", wait, 0.0
        side = side if phase == 0 else -side
        offset = robot.spec.radius + self.planner_spec.safety_margin + _DOOR_POINT_BEYOND_FOOTPRINT
        return f"{node}{side:+d}@{offset:.3f}", door.side_point(side, offset), _DOOR_POINT_RADIUS

    def event(self, robot: Robot | None, kind: str, **data) -> None:
        rec = {"time": round(self.time, 6), "robot": robot.name if robot else None, "event": kind}
        rec.update(data)
        self.events.append(rec)

    def _nearest_node(self, robot: Robot, exclude: str | None = None) -> str:
        """The nearest graph node in straight sight of the robot (geodesically nearest if none)."""
        nodes = self.scenario.graph.nodes
        names = sorted(nodes, key=lambda n: math.dist((robot.x, robot.y), nodes[n]))
        for n in names:
            if n == exclude:
                continue
            sight = shapely.LineString([(robot.x, robot.y), nodes[n]])
            if not sight.intersects(self.world.walls_geometry):
                return n
        return min((n for n in nodes if n != exclude), key=lambda n: float(self.field(n)(robot.x, robot.y)))

    def _obstacles_for(self, robot: Robot, steps: int, decided: dict) -> MovingObstacles:
        """Other robots as moving obstacles: those that already chose their command this step
        from their decided next pose, the others from now, both at constant velocity."""
        reach = robot.planner.reach + robot.planner.horizon_length
        states = []
        for o in self.robots:
            if o is robot or math.dist((o.x, o.y), (robot.x, robot.y)) > reach:
                continue
            d = decided.get(o.name)
            if d is None:
                # it may still brake or swerve within its own window this step: keep that far
                # more away from it, or its choice could leave no gap it can take
                a = o.spec.max_accel + o.v * math.radians(o.spec.max_turn_accel)
                slack = 0.5 * a * self.dt * self.dt
                states.append((o.x, o.y, o.heading, o.v, o.spec.radius + slack, 0.0))
            else:
                states.append((d.x, d.y, d.heading, d.v, o.spec.radius, self.dt))
        # a robot ahead may also brake: a follower must be able to stop behind it either way
        decel = min(o.spec.max_accel for o in self.robots)
        return MovingObstacles.constant_velocity(states, self.dt, steps, decel)

    def _approach_side(self, robot: Robot, door) -> int:
        """The side of `door` to enter it from: away from where the route goes next."""
        offset = robot.spec.radius + self.planner_spec.safety_margin + _DOOR_POINT_BEYOND_FOOTPRINT
        if robot.target + 1 < len(robot.route):
            after = self.field(robot.route[robot.target + 1])
            plus = float(after(*door.side_point(1, offset)))
            minus = float(after(*door.side_point(-1, offset)))
            return -1 if plus < minus else 1
        dx, dy = robot.x - door.position[0], robot.y - door.position[1]
        return 1 if dx * door.normal[0] + dy * door.normal[1] >= 0 else -1

    def _reached(self, robot: Robot, node: str) -> bool:
        """Whether the robot has got to its sub-goal `node` (through it, for a door)."""
        if node in self.locations:
            return node in robot.inside
        while True:
            _, point, radius = self._target(robot)
            if robot.passage is not None and robot.passage[2] == 0:
                door = self.doors[node]
                dx, dy = robot.x - door.position[0], robot.y - door.position[1]
                if (dx * door.normal[0] + dy * door.normal[1]) * robot.passage[1] < 0:
                    # already beyond the door (a route that starts at it): nothing to pass
                    robot.passage = None
                    if self.door_claims.get(node) == robot.name:
                        del self.door_claims[node]
                    return True
            if math.dist((robot.x, robot.y), point) > radius:
                return False
            if robot.passage is None:
                return True
            door, side, phase = robot.passage
            if phase == 1:
                robot.passage = None
                if self.door_claims.get(door) == robot.name:
                    del self.door_claims[door]
                return True
            robot.passage = (door, side, 1)
            robot.best_distance = math.inf
            robot.progress_time = self.time

    def _set_route(self, robot: Robot, route: list[str], reason: str) -> None:
        robot.route = route
        robot.target = 0
        robot.passage = None
        robot.best_distance = math.inf
        robot.progress_time = self.time
        self.event(robot, "route", reason=reason, goal=robot.goal, route=route,
                   length=round(self.routes.length(route), 3))

    # --- the layers ------------------------------------------------------------------------

    def _mission_layer(self, robot: Robot) -> None:
        if self.planner_spec.goal_choice == "plan":
            return self._mission_layer_plan(robot)
        goals = robot.mission.goals
        if robot.goal is not None and robot.goal in goals:
            return
        if not goals:
            if robot.goal is not None:
                self.event(robot, "goal", goal=None, goals=[])
            robot.goal, robot.route = None, []
            return
        source = next((n for n in sorted(robot.inside) if n in self.scenario.graph.nodes), None)
        if source is None:
            source = self._nearest_node(robot)
        choice = choose_goal(goals, source, self.routes, self.rng)
        if choice is None:
            self.event(robot, "no_route", source=source, goals=sorted(goals))
            robot.goal, robot.route = None, []
            return
        robot.goal, route = choice
        self.event(robot, "goal", goal=robot.goal, goals=sorted(goals), source=source)
        robot.leg_monitor = self.route_monitor.fresh()
        self._set_route(robot, route, "goal")

    # --- goal choice by planning (issue 10) ------------------------------------------------
    # Kept apart from the nearest-goal layer above so that it can move into the mission layer
    # as is: the chooser is asked when the robot needs a goal or the mission status changes.

    def _route_cost(self, a: str, b: str) -> float | None:
        """The accepted route's length from node a to node b, None if there is none."""
        nodes = self.scenario.graph.nodes
        route = self.routes.plan(a, b) if a in nodes and b in nodes else None
        return None if route is None else self.routes.length(route)

    def _mission_layer_plan(self, robot: Robot) -> None:
        m = robot.mission
        status = (m.goals, m.rounds, m.alive)
        if status == self._plan_status.get(robot.name) and (robot.goal is None or robot.goal in m.goals):
            return
        self._plan_status[robot.name] = status
        if self._chooser is None:
            from .mission_planner import PlanChooser

            self._chooser = PlanChooser()
        source = next((n for n in sorted(robot.inside) if n in self.scenario.graph.nodes), None)
        if source is None:
            source = self._nearest_node(robot)
        choice = self._chooser.choose(m.monitor, robot.spec.mission, source, self._route_cost)
        if choice is None:
            if robot.goal is not None:
                self.event(robot, "goal", goal=None, goals=sorted(m.goals))
            robot.goal, robot.route = None, []
            return
        if (choice.plan, choice.cost) != self._plans_logged.get(robot.name):
            self._plans_logged[robot.name] = (choice.plan, choice.cost)
            self.event(robot, "plan", goals=list(choice.plan), cost=round(choice.cost, 3))
        if choice.goal == robot.goal and robot.route:
            return
        route = self.routes.plan(source, choice.goal)
        if route is None:
            self.event(robot, "no_route", source=source, goals=[choice.goal])
            robot.goal, robot.route = None, []
            return
        robot.goal = choice.goal
        self.event(robot, "goal", goal=robot.goal, goals=sorted(m.goals), source=source)
        robot.leg_monitor = self.route_monitor.fresh()
        self._set_route(robot, route, "goal")

    def _route_layer(self, robot: Robot) -> None:
        while robot.route and self._reached(robot, robot.sub_goal):
            node = robot.sub_goal
            bad = self.route_monitor.violations(robot.leg_monitor, node)
            if bad:
                robot.violations += len(bad)
                self.event(robot, "violation", layer="route", properties=bad, node=node)
            if robot.target + 1 >= len(robot.route):
                robot.route = []  # the goal location itself; the mission layer moves on
                break
            robot.target += 1
            robot.best_distance = math.inf
            robot.progress_time = self.time

    def _check_progress(self, robot: Robot, distance: float) -> None:
        if distance < robot.best_distance - 0.5:
            robot.best_distance = distance
            robot.progress_time = self.time
            return
        if self.time - robot.progress_time < self.planner_spec.stuck_time:
            return
        robot.progress_time = self.time
        robot.best_distance = distance
        self.event(robot, "stuck", sub_goal=robot.sub_goal, x=round(robot.x, 2), y=round(robot.y, 2))
        near = [
            o for o in self.robots
            if o is not robot
            and math.dist((o.x, o.y), (robot.x, robot.y)) <= 4 * (o.spec.radius + robot.spec.radius)
        ]
        if near and all(o.yield_until <= self.time for o in near):
            retreat = self._retreat_node(robot, near)
            robot.yield_node = retreat
            robot.yield_until = self.time + self.planner_spec.stuck_time * self.rng.uniform(0.5, 1.5)
            self.event(robot, "yield", to=retreat, until=round(robot.yield_until, 3),
                       to_let_pass=[o.name for o in near])
            return
        # blocked without anyone to yield to: re-plan from the last node reached
        if robot.target > 0 and robot.goal is not None:
            last = robot.route[robot.target - 1]
            route = self._replan(robot, last)
            if route is not None and route[1:] != robot.route[robot.target:]:
                self._set_route(robot, route, "stuck")
                robot.target = 1

    def _retreat_node(self, robot: Robot, blockers: list[Robot]) -> str:
        """A nearby node to back off to, out of the blockers' way: far from them, near to me."""
        nodes = self.scenario.graph.nodes
        best, best_value = None, -math.inf
        for n in sorted(nodes):
            if n == robot.sub_goal:
                continue
            mine = float(self.field(n)(robot.x, robot.y))
            if mine > 25.0:
                continue
            theirs = min(math.dist(nodes[n], (o.x, o.y)) for o in blockers)
            value = theirs - mine
            if value > best_value:
                best, best_value = n, value
        return best if best is not None else self._nearest_node(robot, exclude=robot.sub_goal)

    def _replan(self, robot: Robot, last: str) -> list[str] | None:
        """A route from `last` (already visited this leg) avoiding the current edge if possible."""
        g = self.routes.graph
        edge = (last, robot.sub_goal)
        import networkx as nx  # local: only needed on this rare path

        view = nx.restricted_view(g, [], [edge])
        try:
            paths = nx.shortest_simple_paths(view, last, robot.goal, weight="length")
            for path in paths:
                if self.route_monitor.accepts(path[1:], robot.leg_monitor):
                    return list(path)
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            return None
        return None

    def _decide(self, robot: Robot, decided: dict) -> Decision:
        self._mission_layer(robot)
        self._route_layer(robot)
        target = self._target(robot)
        if target is None:
            # inside the goal location while the mission monitor has not yet moved on
            node = robot.goal if robot.goal is not None else self._nearest_node(robot)
            target = (node, self.scenario.graph.nodes[node], 0.0)
        if robot.yield_until > self.time and robot.yield_node is not None:
            goal_field = self.field(robot.yield_node)
        else:
            if robot.yield_node is not None:
                robot.yield_node = None
                robot.best_distance = math.inf
                robot.progress_time = self.time
            goal_field = self.field(target[0], target[1])
        obstacles = self._obstacles_for(robot, robot.planner.steps, decided)
        lane = next((k + 1 for k, n in enumerate(self.world.lane_names) if n in robot.inside), 0)
        decision = robot.planner.plan(
            robot.x, robot.y, robot.heading, robot.v, robot.omega, goal_field, obstacles, robot.safety,
            stop=robot.waiting == "here", lane=lane,
        )
        if robot.yield_until <= self.time:
            if robot.waiting:
                robot.progress_time = self.time  # waiting for a door is not being stuck
            elif robot.route:
                self._check_progress(robot, decision.goal_distance)
        return decision

    # --- the loop --------------------------------------------------------------------------

    def step(self) -> None:
        """One control step for all robots.

        Robots choose in turn and each sees the next poses already chosen by the robots before
        it, so that two robots cannot both take the last free gap between them.
        """
        by_name = {r.name: r for r in self.robots}
        for door, holder in list(self.door_claims.items()):
            if by_name[holder].sub_goal != door:
                del self.door_claims[door]  # it went another way
        decided: dict[str, Decision] = {}
        for r in self.robots:
            decided[r.name] = self._decide(r, decided)
        decisions = [decided[r.name] for r in self.robots]
        self.time = (self.steps + 1) * self.dt
        self.steps += 1
        for robot, d in zip(self.robots, decisions, strict=True):
            robot.distance += math.dist((robot.x, robot.y), (d.x, d.y))
            robot.x, robot.y, robot.heading = d.x, d.y, d.heading
            robot.v, robot.omega = d.v, d.omega
            if d.braked:
                robot.brake_steps += 1
                if not robot.braking:
                    robot.brakes += 1
                    self.event(robot, "brake", candidates=d.candidates, v=round(d.v, 4))
            robot.braking = d.braked
        self._observe_all()

    def _observe_all(self) -> None:
        for robot in self.robots:
            others = [(o.x, o.y, o.spec.radius) for o in self.robots if o is not robot]
            state = robot.planner.labeller.observe(robot.x, robot.y, robot.heading, others)
            robot.inside = state["inside"]
            bad = robot.safety.step(state)
            if self.recorders:
                self._record(robot, state, bad)
            if bad:
                robot.violations += len(bad)
                self.event(robot, "violation", layer="trajectory", properties=bad,
                           x=round(robot.x, 4), y=round(robot.y, 4), orientation=round(state["orientation"], 3))
                # CA and OW are past-time safety properties: once violated they stay false, and
                # every candidate would fail from step 0 on. The violation is recorded; the
                # monitor restarts so the planner can tell futures apart again.
                robot.safety.monitor.reset()
            before = robot.mission.rounds
            robot.mission.step(state)
            if robot.goal is not None and robot.goal in robot.inside and (not robot.reached or robot.reached[-1] != robot.goal):
                robot.reached.append(robot.goal)
                self.event(robot, "reached", location=robot.goal)
            if robot.mission.rounds != before:
                self.event(robot, "round", mission=robot.spec.mission, rounds=robot.mission.rounds)
            if not robot.mission.alive:
                self.event(robot, "mission_dead", mission=robot.spec.mission)
            clearance = robot.planner.labeller.last_wall_distance - robot.spec.radius
            robot.min_wall_clearance = min(robot.min_wall_clearance, clearance)
            for o in self.robots:
                if o is not robot:
                    robot.min_robot_distance = min(robot.min_robot_distance, math.dist((o.x, o.y), (robot.x, robot.y)))
            self.rows.append((
                round(self.time, 6), robot.name, robot.x, robot.y,
                float(compass_degrees(robot.heading)), robot.v, math.degrees(robot.omega),
            ))

    def _record(self, robot, state: dict, bad: list[str]) -> None:
        rec = StepRecord(round(self.time, 6), robot.name, robot.x, robot.y,
                         float(compass_degrees(robot.heading)), robot.v, math.degrees(robot.omega),
                         state, {p: p not in bad for p in robot.safety.properties}, robot.goal)
        for r in self.recorders:
            r.record(rec)

    def run(self, duration: float, progress: bool = False) -> None:
        steps = int(round(duration / self.dt))
        report_every = max(1, steps // 100)
        for k in range(steps):
            self.step()
            if progress and (k % report_every == 0 or k == steps - 1):
                print(f"\rsimulating {self.scenario.name}: {self.time:7.1f} / {duration:g} s",
                      end="", file=sys.stderr, flush=True)
        if progress:
            print(file=sys.stderr)

    def metrics(self) -> dict:
        return {
            "scenario": self.scenario.name,
            "simulated_time": round(self.time, 6),
            "steps": self.steps,
            "time_step": self.dt,
            "seed": self.scenario.simulation.seed,
            "robots": {
                r.name: {
                    "mission": r.spec.mission,
                    "rounds": r.mission.rounds,
                    "locations_reached": len(r.reached),
                    "distance": round(r.distance, 4),
                    "min_wall_clearance": round(r.min_wall_clearance, 4),
                    "min_robot_distance": round(r.min_robot_distance, 4),
                    "violations": r.violations,
                    "brakes": r.brakes,
                    "brake_steps": r.brake_steps,
                }
                for r in self.robots
            },
        }

    def write(self, out_dir: str | Path, extra: dict | None = None) -> dict:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "trajectories.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["time", "robot", "x", "y", "heading_deg", "v", "omega"])
            for t, name, x, y, h, v, om in self.rows:
                # round before wrapping, so that 359.99999 is written as 0, not 360
                w.writerow([f"{t:.6g}", name, f"{x:.6f}", f"{y:.6f}", f"{round(h, 4) % 360.0:.4f}",
                            f"{v:.5f}", f"{om:.4f}"])
        with open(out / "events.jsonl", "w") as f:
            for e in self.events:
                f.write(json.dumps(e) + "\n")
        metrics = self.metrics()
        if extra:
            metrics.update(extra)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        from .plot import plot_trajectories

        plot_trajectories(self, out / "trajectories.png")
        return metrics

    def trajectory(self, name: str) -> np.ndarray:
        """Rows (time, x, y, heading_deg, v, omega) of one robot."""
        return np.array([row[:1] + row[2:] for row in self.rows if row[1] == name])


def run_scenario(path, duration: float | None = None, out_dir="out", progress: bool = True,
                 recorders=()) -> dict:
    """Simulate a scenario file and write trajectories.csv, events.jsonl, metrics.json and
    trajectories.png to `out_dir`; returns the metrics. Deterministic for the scenario's seed.
    `recorders` also get every StepRecord, and are closed at the end."""
    scenario = load_scenario(path)
    start = time.perf_counter()
    sim = Simulation(scenario, recorders)
    try:
        sim.run(scenario.simulation.duration if duration is None else duration, progress=progress)
    finally:
        for r in recorders:
            r.close()
    wall = time.perf_counter() - start
    return sim.write(out_dir, {"wall_time": round(wall, 3),
                               "realtime_factor": round(sim.time / wall, 2) if wall > 0 else None})
