"""The multi-robot simulator: it moves the world, calls each robot's navigator and records.

Per control step: every robot's `Navigator` decides its command from its pose and the others'
(robots decide in turn, each told the commands already chosen this step), then the world
executes every command for one step (`dynamics.advance`, the same arithmetic the trajectory
layer predicts with), then every navigator observes its new state. Recorders get one
`StepRecord` per robot per step.
"""

from __future__ import annotations

import csv
import json
import math
import random
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import click
import numpy as np

from rvspec.nav.model.dynamics import advance_all, compass_degrees
from rvspec.nav.model.scenario import RobotSpec, Scenario, load_scenario
from rvspec.nav.model.world import DistanceField, World
from rvspec.nav.monitors import RouteMonitor, load_spec_module
from rvspec.nav.navigator import Navigator, NavMap, Pose
from rvspec.nav.trajectory.dwa import TrajectoryPlanner, prepare_plans
from rvspec.nav.trajectory.labelling import Labeller, OtherRobot, compass_degrees_of


class StepRecord(NamedTuple):
    """One robot at one control step, as handed to every recorder."""

    time: float
    robot: str
    x: float
    y: float
    heading_deg: float  # compass, [0, 360)
    v: float
    omega: float  # deg/s, positive clockwise
    observation: dict  # what the robot's monitors were given this step
    verdicts: dict  # the safety monitor's {property: bool} after the step
    goal: str | None


@dataclass
class Robot:
    """One robot in the simulated world: its body (pose), its navigator and its statistics."""

    spec: RobotSpec
    navigator: Navigator
    x: float
    y: float
    heading: float  # radians, compass, unwrapped
    v: float = 0.0
    omega: float = 0.0
    braking: bool = False
    distance: float = 0.0
    min_wall_clearance: float = math.inf
    min_robot_distance: float = math.inf
    brakes: int = 0
    brake_steps: int = 0
    longest_without_progress: float = 0.0
    decision: object = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def pose(self) -> Pose:
        return Pose(self.x, self.y, self.heading, self.v, self.omega)

    @property
    def mission(self):
        return self.navigator.mission

    @property
    def inside(self) -> set[str]:
        return self.navigator.inside

    @property
    def violations(self) -> int:
        return self.navigator.violations + self.navigator.route.violations

    @property
    def reached(self) -> list[str]:
        return self.navigator.reached

    @property
    def goal(self) -> str | None:
        return self.navigator.mission.goal

    def as_other(self, decided: tuple[float, float] | None = None, now: float = 0.0) -> OtherRobot:
        s = self.spec
        return OtherRobot(
            self.name, self.x, self.y, self.heading, self.v, self.omega, s.radius, s.max_accel,
            math.radians(s.max_turn_accel), s.max_speed, decided, self.navigator.yield_until > now,
        )


def use_reference_path(reference: bool = True) -> None:
    """Run the stack's reference code from now on (or, with False, its fast path again): the
    trajectory layer's rollouts, labels, monitor check and scores and the distance fields'
    one-point readings as they are tested against (the same decisions; bench/simulate.py
    times one against the other)."""
    TrajectoryPlanner.fast = not reference
    Labeller.fast = not reference
    DistanceField.point_reads = not reference


START_DRAWS = 200  # draws per robot before its start is taken as given


def jittered_starts(scenario: Scenario, world: World, clear_way) -> list[tuple[float, float, float, bool]]:
    """Each robot's start (x, y, compass degrees) and whether it was drawn.

    With `simulation.start_jitter` = (d, h), the seed draws each start uniformly in the disc
    of radius d round the given one and its heading within h degrees of the given one, so
    that a sweep over seeds samples starting conditions (without it the seed only breaks
    ties, and runs of many seeds can be one run). A draw counts only if it is as valid as a
    start must be: clear of the walls by the radius plus the safety margin, with a straight
    way that wide from the given start (the same free space), in the same rooms and lanes,
    and the margin clear of the robots placed before it. A start in a one-way lane keeps its
    heading (the lane's rule binds from the first step). After `START_DRAWS` failed draws the
    given start is kept and the start says so (`drawn` False)."""
    position, heading = scenario.simulation.start_jitter
    margin = scenario.planner.safety_margin
    placed: list[tuple[float, float, float]] = []
    out = []
    rng = random.Random(f"{scenario.simulation.seed}:start")
    for r in scenario.robots:
        x0, y0, h0 = r.start
        start, drawn = (x0, y0, h0), False
        if position > 0 or heading > 0:
            regions = world.regions_at(x0, y0)
            in_lane = bool(regions & set(world.lane_names))
            clearance = r.radius + margin
            for _ in range(START_DRAWS):
                # uniform in the disc: radius by the square root of a uniform draw
                rho, phi = position * math.sqrt(rng.random()), rng.uniform(0.0, 2 * math.pi)
                x, y = x0 + rho * math.cos(phi), y0 + rho * math.sin(phi)
                h = h0 if in_lane else h0 + rng.uniform(-heading, heading)
                if (world.wall_clearance(x, y) > clearance and world.regions_at(x, y) == regions
                        and ((x, y) == (x0, y0) or clear_way((x0, y0), (x, y), clearance))
                        and all(math.dist((x, y), (px, py)) > r.radius + pr + 2 * margin
                                for px, py, pr in placed)):
                    start, drawn = (x, y, h), True
                    break
        placed.append((start[0], start[1], r.radius))
        out.append((*start, drawn))
    return out


class Simulation:
    """A scenario being simulated; `run` drives it, `step` advances one control step."""

    def __init__(self, scenario: Scenario, recorders=()):
        self.scenario = scenario
        file = str(scenario.path)
        self.world = World.from_scenario(scenario)
        self.dt = scenario.simulation.time_step
        self.planner_spec = scenario.planner
        # with Monitor.explain: the violation events carry a proof of each violated property
        traj_module = load_spec_module(scenario.trajectory_spec, "specs.trajectory", "properties", file,
                                       explain=True, robustness=scenario.planner.score == "robustness")
        route_module = load_spec_module(scenario.route_spec, "specs.route", "properties", file)
        mission_module = load_spec_module(scenario.mission_spec, "specs.mission", "missions", file)
        self.route_monitor = RouteMonitor(route_module, scenario.route_spec.names)
        self.map = NavMap(scenario, self.world, self.route_monitor)
        self.routes = self.map.routes
        self.doors = self.map.doors
        self.recorders = list(recorders)
        self.time = 0.0
        self.steps = 0
        self.events: list[dict] = []
        self.rows: list[tuple] = []
        seed = scenario.simulation.seed
        self.robots = []
        jitter = any(scenario.simulation.start_jitter)
        starts = jittered_starts(scenario, self.world, self.map.clear_way) if jitter else \
            [(*r.start, False) for r in scenario.robots]
        for k, (r, (x, y, heading, drawn)) in enumerate(zip(scenario.robots, starts, strict=True)):
            emit = self._emitter(r.name)
            if jitter:
                emit("start", x=round(x, 6), y=round(y, 6), heading_deg=round(heading, 6), drawn=drawn)
            nav = Navigator(r, self.map, (traj_module, mission_module), random.Random(f"{seed}:{k}"),
                            emit, scenario.planner.goal_choice)
            self.robots.append(Robot(r, nav, x, y, math.radians(heading), r.start_speed))
        self._observe_all()

    def field(self, node: str, point=None):
        """See `NavMap.field`."""
        return self.map.field(node, point)

    def _emitter(self, name: str):
        def emit(kind: str, **data) -> None:
            rec = {"time": round(self.time, 6), "robot": name, "event": kind}
            rec.update(data)
            self.events.append(rec)
        return emit

    # --- the loop --------------------------------------------------------------------------

    def step(self) -> None:
        """One control step for all robots: decide in turn, move, observe."""
        # what each robot is told of the others: built once per robot and step, and again
        # after it decides (only its own decision changes what it looks like to the others)
        told = [o.as_other(None, self.time) for o in self.robots]
        # every robot's rollouts and their map labels in one pass (they depend on its own pose only)
        prepare_plans([(r.navigator.trajectory, r.navigator.safety, r.x, r.y, r.heading, r.v, r.omega)
                       for r in self.robots])
        for k, r in enumerate(self.robots):
            others = [o for j, o in enumerate(told) if j != k]
            r.decision = r.navigator.decide(r.pose, others, self.time)
            told[k] = r.as_other((r.decision.v, r.decision.omega), self.time)
        self.time = (self.steps + 1) * self.dt
        self.steps += 1
        # every robot's step in one call (`advance_all`: the numbers of `advance`, robot by robot)
        moved = advance_all(*zip(*((r.x, r.y, r.heading, r.decision.v, r.decision.omega) for r in self.robots),
                                 strict=True), self.dt) if self.robots else ((), (), ())
        for robot, x, y, heading in zip(self.robots, *(a.tolist() for a in moved), strict=True):
            d = robot.decision
            robot.distance += math.dist((robot.x, robot.y), (x, y))
            robot.x, robot.y, robot.heading, robot.v, robot.omega = x, y, heading, d.v, d.omega
            if d.braked:
                robot.brake_steps += 1
                if not robot.braking:
                    robot.brakes += 1
                    robot.navigator.emit("brake", candidates=d.candidates, v=round(d.v, 4))
            robot.braking = d.braked
        self._observe_all()

    def _observe_all(self) -> None:
        told = [o.as_other() for o in self.robots]
        for k, robot in enumerate(self.robots):
            others = [o for j, o in enumerate(told) if j != k]
            nav = robot.navigator
            state = nav.observe(robot.pose, others, self.time)
            clearance = nav.trajectory.labeller.last_wall_distance - robot.spec.radius
            robot.min_wall_clearance = min(robot.min_wall_clearance, clearance)
            for o in others:
                robot.min_robot_distance = min(robot.min_robot_distance, math.dist((o.x, o.y), (robot.x, robot.y)))
            if not nav.mission.finished:
                robot.longest_without_progress = max(robot.longest_without_progress,
                                                     self.time - nav.last_reached_time)
            heading = compass_degrees_of(robot.heading) if Labeller.fast else float(compass_degrees(robot.heading))
            omega = math.degrees(robot.omega)
            self.rows.append((round(self.time, 6), robot.name, robot.x, robot.y, heading, robot.v, omega))
            if self.recorders:
                rec = StepRecord(round(self.time, 6), robot.name, robot.x, robot.y, heading, robot.v,
                                 omega, state, nav.verdicts, nav.mission.goal)
                for recorder in self.recorders:
                    recorder.record(rec)

    def run(self, duration: float, progress: bool = False) -> None:
        steps = int(round(duration / self.dt))
        if not progress:
            for _ in range(steps):
                self.step()
        else:
            with click.progressbar(length=steps, label=f"simulating {self.scenario.name}",
                                   file=click.get_text_stream("stderr")) as bar:
                for _ in range(steps):
                    self.step()
                    bar.update(1)
        for recorder in self.recorders:
            recorder.close()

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
                    "done": r.mission.done,
                    "longest_without_new_location": round(r.longest_without_progress, 3),
                    "longest_wait": round(r.navigator.longest_wait, 3),
                    "stuck_events": sum(1 for e in self.events if e["robot"] == r.name and e["event"] == "stuck"),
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
        from rvspec.nav.sim.plot import plot_trajectories

        plot_trajectories(self, out / "trajectories.png")
        return metrics

    def trajectory(self, name: str) -> np.ndarray:
        """Rows (time, x, y, heading_deg, v, omega) of one robot."""
        return np.array([row[:1] + row[2:] for row in self.rows if row[1] == name])


def run_scenario(path, duration: float | None = None, out_dir="out", progress: bool = True,
                 recorders=(), animate: str | Path | None = None) -> dict:
    """Simulate a scenario file and write trajectories.csv, events.jsonl, metrics.json and
    trajectories.png to `out_dir`; returns the metrics. Deterministic for the scenario's seed.
    `recorders`: extra objects with `record(StepRecord)` and `close()`; `animate`: also write
    the run's animation there (`animate.animate`: who waits where)."""
    scenario = load_scenario(path)
    start = time.perf_counter()
    sim = Simulation(scenario, recorders)
    sim.run(scenario.simulation.duration if duration is None else duration, progress=progress)
    wall = time.perf_counter() - start
    metrics = sim.write(out_dir, {"wall_time": round(wall, 3),
                                  "realtime_factor": round(sim.time / wall, 2) if wall > 0 else None})
    if animate is not None:
        from rvspec.nav.sim.animate import animate as write_animation

        write_animation(sim, animate)
    return metrics
