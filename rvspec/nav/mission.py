"""The mission layer: turn the mission monitor's goals into the robot's next location."""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from .routes import RoutePlanner


@dataclass(frozen=True)
class GoalChoice:
    goal: str                 # next location (a graph node)
    plan: tuple[str, ...]     # planned goal sequence, first = goal
    cost: float               # planned cost (route length; per round for repeated missions)


class GoalChooser(Protocol):
    def choose(self, monitor, mission: str, here: str,
               route_cost: Callable[[str, str], float | None]) -> GoalChoice | None: ...


def choose_goal(
    goals: frozenset[str], source: str, routes: RoutePlanner, rng: random.Random
) -> tuple[str, list[str]] | None:
    """The goal nearest by accepted route length from `source`, with its route.

    Goals without an accepted route are skipped; equally near goals are chosen between by
    `rng`. Returns None when no goal can be reached.
    """
    options = []
    for goal in sorted(goals):
        route = routes.plan(source, goal)
        if route is not None:
            options.append((routes.length(route), goal, route))
    if not options:
        return None
    best = min(length for length, _, _ in options)
    ties = [(goal, route) for length, goal, route in options if length <= best + 1e-9]
    return ties[0] if len(ties) == 1 else rng.choice(ties)
