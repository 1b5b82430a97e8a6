"""The mission layer: the mission monitor's goals become the robot's next location.

Interface: `MissionLayer.observe(state)` steps the mission monitor with what the robot did;
`MissionLayer.next_goal(here, route_cost)` names the location to head for (or None). How a
goal is chosen among the monitor's goals is pluggable: a `GoalChooser`.

Route costs that change during a run (a door forbidden): the object `route_cost` is a method
of (or the function itself) carries a `cost_version` that changes whenever any cost may have
changed, or is replaced by another object; the mission layer then asks its chooser again,
which plans again if a cost its plan read is different. Without that, costs are read only
when the mission's status changes.

Measured leg costs (`planner.leg_cost: time`, with `goal_choice: plan`): the layer is given a
`mission_planner.LegTimes`, times each leg it heads for (from the node it chose the goal at
to entering the goal, `now` in seconds from the navigator) and records it there; the chooser
is then asked with `LegTimes.cost` (expected travel time) instead of `route_cost`, and
re-asked when a measurement changes the costs.
"""

from __future__ import annotations

import random
from collections.abc import Callable

from rvspec.nav.mission.goals import GoalChoice, GoalChooser, NearestChooser, mission_automata
from rvspec.nav.mission.planner import LegTimes, PlanChooser
from rvspec.nav.monitors import MissionMonitor
from rvspec.nav.route.routes import RoutePlanner

__all__ = ["GoalChoice", "GoalChooser", "MissionLayer", "NearestChooser", "choose_goal", "cost_version",
           "make_chooser", "make_leg_times", "mission_automata"]


def make_chooser(kind: str, rng: random.Random) -> GoalChooser:
    """The chooser the scenario's `planner.goal_choice` names."""
    if kind == "plan":
        return PlanChooser(rng)
    return NearestChooser(rng)


def make_leg_times(kind: str, goal_choice: str, navmap, speed: float):
    """The leg costs the scenario's `planner.leg_cost` names for the plan chooser: a
    `LegTimes` for "time" (measured travel times), None for "length" (the route layer's
    lengths) and for the nearest choice, which always goes by length."""
    if kind != "time" or goal_choice != "plan":
        return None
    return LegTimes(navmap, speed)


def cost_version(route_cost: Callable) -> tuple:
    """What identifies the route costs `route_cost` gives now: the object it is a method of
    (or the function itself) and that object's `cost_version`, if it has one."""
    owner = getattr(route_cost, "__self__", route_cost)
    # the object itself, not its id: a replaced planner could get a freed one's id
    return owner, getattr(owner, "cost_version", None)


def choose_goal(
    goals: frozenset[str], source: str, routes: RoutePlanner, rng: random.Random
) -> tuple[str, list[str]] | None:
    """The goal nearest by accepted route length from `source`, with its route (ties drawn by
    `rng`); None when no goal can be reached."""
    choice = NearestChooser(rng).choose(_GoalsOnly(goals), "", source, routes.cost)
    return None if choice is None else (choice.goal, routes.plan(source, choice.goal))


class _GoalsOnly:
    """A stand-in for a mission monitor whose only state is its goals."""

    def __init__(self, goals: frozenset[str]):
        self._goals = goals

    def goals(self, mission: str) -> frozenset[str]:
        return self._goals


class MissionLayer:
    """One robot's mission: its monitor, its current goal and whether it is done."""

    def __init__(self, monitor: MissionMonitor, chooser: GoalChooser, emit: Callable[..., None],
                 leg_times=None):
        self.monitor = monitor
        self.chooser = chooser
        self.emit = emit
        self.leg_times = leg_times  # a LegTimes: costs are measured travel times (see above)
        self._leg: tuple[str, str, float] | None = None  # (from, goal, start time) being timed
        self.goal: str | None = None
        self.plan: tuple[str, ...] = ()
        self.done = False
        self.dead = False
        self._status_seen = None  # the (goals, rounds) and costs the chooser was last asked with
        self._costs_seen = None
        self._matched = False  # the monitor's verdict at the last step
        # a mission without repetition ends at its first match (once the chooser has nothing
        # more to do); one with a repetition never ends
        self.one_shot = mission_automata(monitor.monitor)[monitor.mission]["repetition"] is None

    @property
    def rounds(self) -> int:
        """Completed rounds; a mission without repetition counts 1 once it has matched."""
        return max(self.monitor.rounds, 1 if self.done else 0)

    @property
    def finished(self) -> bool:
        """Done or dead: nothing left to do."""
        return self.done or self.dead

    def observe(self, state: dict, now: float | None = None) -> None:
        """Step the monitor with the robot's actual observations; reports rounds, done, dead.
        With leg times and `now`, a leg ends when the robot is inside its goal."""
        if self._leg is not None and now is not None and self._leg[1] in state["inside"]:
            source, goal, start = self._leg
            self._leg = None
            if self.leg_times.record(source, goal, now - start) or self.leg_times.legs:
                self.emit("leg_time", source=source, goal=goal, seconds=round(now - start, 3),
                          door_time=round(self.leg_times.door_time, 3))
        before = self.rounds
        status = self.monitor.step(state)
        self._matched = bool(status.matched)
        if not self.finished:
            if status.matched and not status.goals:
                self.done = True
                self.emit("mission_done", mission=self.monitor.mission)
            elif not status.alive:
                self.dead = True
                self.emit("mission_dead", mission=self.monitor.mission)
        if self.rounds != before:
            self.emit("round", mission=self.monitor.mission, rounds=self.rounds)

    def next_goal(self, here: Callable[[], str], route_cost: Callable[[str, str], float | None],
                  now: float | None = None) -> str | None:
        """The location to head for now. The chooser is asked only when the monitor's goals or
        rounds changed or the route costs' `cost_version` did (see the module docstring), so
        at most once per goal change, never per control step; between those its answer
        stands (also None: no goal reachable). When the mission has matched and the chooser
        has nothing more to do, the mission is done. `here()` gives the robot's current graph
        node (asked only then). With leg times, costs are theirs and `now` starts the timing
        of a leg whenever the goal changes."""
        if self.leg_times is not None:
            route_cost = self.leg_times.cost
        goals = self.monitor.goals
        key = (goals, self.monitor.rounds)
        if self.finished or not goals:
            if self.goal is not None:
                self.emit("goal", goal=None, goals=sorted(goals))
            self.goal, self.plan, self._leg = None, (), None
            return None
        costs = cost_version(route_cost)
        if key == self._status_seen and costs == self._costs_seen:
            return self.goal
        self._status_seen, self._costs_seen = key, costs
        source = here()
        choice = self.chooser.choose(self.monitor.monitor, self.monitor.mission, source, route_cost)
        if choice is None:
            if self._matched and self.one_shot:
                # accepted, and the goals still pending (choices not taken) are not worth
                # going to: the planner's one-shot plan has ended
                self.done = True
                self.emit("mission_done", mission=self.monitor.mission)
                self.emit("round", mission=self.monitor.mission, rounds=self.rounds)
            else:
                self.emit("no_route", source=source, goals=sorted(goals))
            if self.goal is not None:
                self.emit("goal", goal=None, goals=sorted(goals))
            self.goal, self.plan, self._leg = None, (), None
            return None
        if choice.plan != self.plan:
            self.emit("plan", goals=list(choice.plan), cost=round(choice.cost, 3))
            self.plan = choice.plan
        if choice.goal != self.goal:
            self.goal = choice.goal
            self.emit("goal", goal=self.goal, goals=sorted(goals), source=source)
            self._leg = None if now is None or self.leg_times is None else (source, self.goal, now)
        return self.goal
