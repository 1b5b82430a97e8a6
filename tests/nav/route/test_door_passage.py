"""Doors are passed, not stopped at: a robot alone in the office holding each door it
crosses goes through without the crawl of approaching two points 4.5 dm apart (with which
every door took 8-11 s within 6 dm of it; see RouteLayer.target)."""

from __future__ import annotations

import math
from pathlib import Path

import yaml

from rvspec.nav.model.scenario import parse_scenario
from rvspec.nav.sim.simulate import Simulation

ROOT = Path(__file__).resolve().parents[3]


def door_passages(duration: float) -> list[tuple[str, float]]:
    path = ROOT / "scenarios" / "office.yaml"
    data = yaml.safe_load(path.read_text())
    data["robots"] = data["robots"][:1]
    sim = Simulation(parse_scenario(data, file=str(path), base_dir=path.parent))
    doors = {n: d.position for n, d in sim.map.doors.items()}
    passages, current = [], None
    while sim.time < duration:
        sim.step()
        robot = sim.robots[0]
        distance, door = min((math.dist((robot.x, robot.y), p), n) for n, p in doors.items())
        if distance < 6.0 and (current is None or current[0] != door):
            if current is not None:
                passages.append((current[0], current[2] - current[1]))
            current = [door, sim.time, sim.time]
        elif distance < 6.0:
            current[2] = sim.time
        elif current is not None:
            passages.append((current[0], current[2] - current[1]))
            current = None
    return passages


def test_a_robot_alone_passes_doors_without_crawling():
    passages = door_passages(150.0)
    times = [t for _, t in passages]
    assert len(passages) >= 12, passages
    assert max(times) <= 8.0, passages
    assert sum(times) / len(times) <= 5.0, passages
