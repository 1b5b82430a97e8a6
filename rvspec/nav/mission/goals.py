"""What a goal chooser gives the mission layer (`GoalChoice`), the chooser interface, the
nearest-goal chooser, and the generated mission module's automata."""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class GoalChoice:
    """A chooser's answer: the next goal, the planned goal sequence and its cost."""

    goal: str  # next location (a graph node)
    plan: tuple[str, ...]  # planned goal sequence, first = goal ((goal,) for nearest)
    cost: float  # planned cost (route length; per round for repeated missions)


class GoalChooser(Protocol):
    def choose(self, monitor, mission: str, here: str,
               route_cost: Callable[[str, str], float | None]) -> GoalChoice | None:
        """`monitor`: the robot's generated mission `Monitor` in its current state; `here`: the
        robot's current graph node; `route_cost(a, b)`: the length of the route layer's
        accepted route from a to b (None if none)."""
        ...


class NearestChooser:
    """The goal nearest by accepted route length; equally near goals drawn by a seeded
    generator."""

    def __init__(self, rng: random.Random):
        self.rng = rng

    def choose(self, monitor, mission: str, here: str,
               route_cost: Callable[[str, str], float | None]) -> GoalChoice | None:
        goals = frozenset(monitor.goals(mission))
        options = []
        for goal in sorted(goals):
            cost = route_cost(here, goal)
            if cost is not None:
                options.append((cost, goal))
        if not options:
            return None
        best = min(cost for cost, _ in options)
        ties = [goal for cost, goal in options if cost <= best + 1e-9]
        goal = ties[0] if len(ties) == 1 else self.rng.choice(ties)
        return GoalChoice(goal, (goal,), best)


def mission_automata(monitor) -> dict:
    """The MISSION_AUTOMATA of the generated module the mission `monitor` comes from."""
    method = getattr(type(monitor), "mission_state", None)
    data = getattr(method, "__globals__", {}).get("MISSION_AUTOMATA")
    if data is None:
        raise TypeError(f"{type(monitor).__module__}: not a generated mission module "
                        "(no MISSION_AUTOMATA); recompile the spec")
    return data
