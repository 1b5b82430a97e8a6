"""Occupancy-grid maps: load time and cost per robot-step on a large grid next to the office.

    PYTHONPATH=. python bench/maps.py [--steps N] [--repeat R] [--seed S]
    PYTHONPATH=. python bench/maps.py --write-office-grid   # (re)makes scenarios/maps/office_grid.*

The large map is a synthetic building (`synthetic_building`, seeded): 1000 x 1700 cells of
3 cm (30 x 51 m), rooms either side of corridors, doors, furniture blocks, written as a Nav2
map (YAML + PGM) and loaded by `load_occupancy` as any map is. Printed, in one run: the time to
load the map and build the world (the distance transform, the map index, the occupied area's
geometry), and the wall and CPU ms per robot-step of the whole stack (all layers, monitors
included) over the same number of steps with the same number of robots, for the vector
office, the office rasterised to a grid, and the large map, with the ratios to the office.
The machine is shared: read the ratios, and give ranges over several runs.

Target: the large map loads in seconds; its cost per robot-step within 1.5x the office's.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


# --- rasterising walls and writing Nav2 maps ---------------------------------------------------


def rasterise_walls(walls, bounds, resolution: float) -> np.ndarray:
    """occupied (H, W), row 0 at the bottom, of a grid from (xmin, ymin) over `bounds`: a cell
    is occupied when its closed square meets a wall polyline (shapely, exact). Conservative:
    every wall point lies in an occupied cell's square, so a robot kept clear of the occupied
    squares is at least as clear of the walls."""
    import shapely

    x0, y0, x1, y1 = bounds
    w = int(math.ceil((x1 - x0) / resolution - 1e-9))
    h = int(math.ceil((y1 - y0) / resolution - 1e-9))
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    boxes = shapely.box(x0 + jj.ravel() * resolution, y0 + ii.ravel() * resolution,
                        x0 + (jj.ravel() + 1) * resolution, y0 + (ii.ravel() + 1) * resolution)
    tree = shapely.STRtree(boxes)
    lines = [shapely.LineString(wall) for wall in walls]
    _, hit = tree.query(lines, predicate="intersects")
    occupied = np.zeros(h * w, dtype=bool)
    occupied[hit] = True
    return occupied.reshape(h, w)


def write_nav2_map(yaml_path: Path, occupied: np.ndarray, resolution: float, origin, comment: str = "") -> None:
    """A Nav2 map of `occupied` (row 0 at the bottom): a P5 PGM (0 occupied, 254 free, as
    map_saver writes them) next to a YAML in trinary mode."""
    yaml_path = Path(yaml_path)
    pgm = yaml_path.with_suffix(".pgm")
    h, w = occupied.shape
    pixels = np.where(occupied[::-1], 0, 254).astype(np.uint8)  # image row 0 is the top
    head = "".join(f"# {line}\n" for line in (comment or "written by rvspec bench/maps.py").splitlines())
    pgm.write_bytes(f"P5\n{head}{w} {h}\n255\n".encode() + pixels.tobytes())
    yaml_path.write_text(
        f"{head}image: {pgm.name}\nmode: trinary\nresolution: {resolution!r}\n"
        f"origin: [{origin[0]!r}, {origin[1]!r}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )


OFFICE_GRID_RESOLUTION = 0.125  # dm: 1/10 of the office robots' radius (1.25 dm)


def write_office_grid(out_dir: Path = SCENARIOS / "maps") -> Path:
    """scenarios/maps/office_grid.{yaml,pgm}: the office's walls rasterised to 1/8 dm cells."""
    from rvspec.nav.model.scenario import load_scenario

    office = load_scenario(SCENARIOS / "office.yaml")
    x0, y0, x1, y1 = office.map.bounds
    occupied = rasterise_walls(office.map.walls, office.map.bounds, OFFICE_GRID_RESOLUTION)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "office_grid.yaml"
    write_nav2_map(path, occupied, OFFICE_GRID_RESOLUTION, (x0, y0),
                   "The office of scenarios/office.yaml (decimetres), its walls rasterised to cells of\n"
                   f"{OFFICE_GRID_RESOLUTION} dm (a cell is occupied when it meets a wall).\n"
                   "Made by: PYTHONPATH=. python bench/maps.py --write-office-grid")
    return path


# --- a large synthetic building ------------------------------------------------------------------


def synthetic_building(seed: int = 1, shape=(1000, 1700), resolution: float = 0.03):
    """A building on a grid of `shape` cells: two corridors along x, rows of rooms between and
    beside them with a door each into a corridor, furniture blocks in the rooms (drawn by the
    seed, kept off the doors' and rooms' middles). Returns (occupied, graph nodes, directed
    edges as pairs both ways, locations {name: (centre, radius)}, starts), in metres."""
    rng = np.random.default_rng(seed)
    h, w = shape
    res = resolution
    occ = np.zeros(shape, dtype=bool)
    wall = max(2, round(0.1 / res))  # 10 cm walls
    occ[:wall], occ[-wall:], occ[:, :wall], occ[:, -wall:] = True, True, True, True
    height = h * res
    corridor_w = 2.4  # m
    # three bands of rooms, two corridors: heights in metres
    band = (height - 2 * corridor_w) / 3
    bands = [(0.0, band), (band + corridor_w, 2 * band + corridor_w), (2 * band + 2 * corridor_w, height)]
    corridors = [(band, band + corridor_w), (2 * band + corridor_w, 2 * band + 2 * corridor_w)]

    def row(y):
        return int(round(y / res))

    for y0, y1 in corridors:
        occ[row(y0):row(y0) + wall] = True
        occ[row(y1) - wall:row(y1)] = True
    rooms_per_band = 8
    room_w = w * res / rooms_per_band
    nodes: dict[str, tuple[float, float]] = {}
    edges: list[tuple[str, str]] = []
    locations: dict[str, tuple[tuple[float, float], float]] = {}
    door_w = 1.2
    for c, (cy0, cy1) in enumerate(corridors):
        cy = 0.5 * (cy0 + cy1)
        for k in range(rooms_per_band + 1):
            nodes[f"C{c}_{k}"] = (min(max(k * room_w, 1.2), w * res - 1.2), cy)
        for k in range(rooms_per_band):
            edges.append((f"C{c}_{k}", f"C{c}_{k + 1}"))
    # the corridors joined at both ends, through the middle band's end rooms' doors
    for b, (y0, y1) in enumerate(bands):
        for k in range(rooms_per_band):
            rx0, rx1 = k * room_w, (k + 1) * room_w
            if k:
                occ[row(y0):row(y1), int(round(rx0 / res)) - wall // 2:int(round(rx0 / res)) + wall - wall // 2] = True
            room = f"R{b}_{k}"
            cx = 0.5 * (rx0 + rx1)
            cy = 0.5 * (y0 + y1)
            # furniture: blocks beside the way from the door to the room's middle, off the
            # middle itself (the location), drawn by the seed
            for _ in range(6):
                bw, bh = rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.2)
                fx = rng.uniform(rx0 + 0.4, rx1 - 0.4 - bw)
                fy = rng.uniform(y0 + 0.4, y1 - 0.4 - bh)
                if abs(fx + bw / 2 - cx) < bw / 2 + 1.0:
                    continue  # the door's way runs along the room's middle
                occ[row(fy):row(fy + bh), int(fx / res):int((fx + bw) / res)] = True
            nodes[room] = (cx, cy)
            locations[room] = ((cx, cy), 0.6)
            sides = [c for c, (cy0, cy1) in enumerate(corridors) if abs(cy0 - y1) < 1e-6 or abs(cy1 - y0) < 1e-6]
            for c in sides:
                cy0, cy1 = corridors[c]
                on_top = abs(cy1 - y0) < 1e-6  # the room lies above corridor c
                wy = cy1 if on_top else cy0
                dj0, dj1 = int(round((cx - door_w / 2) / res)), int(round((cx + door_w / 2) / res))
                if on_top:
                    occ[row(wy) - wall:row(wy), dj0:dj1] = False
                else:
                    occ[row(wy):row(wy) + wall, dj0:dj1] = False
                door = f"D{b}_{k}_{c}"
                nodes[door] = (cx, wy - wall * res / 2 if on_top else wy + wall * res / 2)
                hall = f"H{b}_{k}_{c}"
                nodes[hall] = (cx, 0.5 * (cy0 + cy1))
                edges += [(room, door), (door, hall), (hall, f"C{c}_{k}"), (hall, f"C{c}_{k + 1}")]
    starts = [nodes["C0_1"], nodes["C1_3"], nodes["C0_5"], nodes["C1_7"]]
    return occ, nodes, edges, locations, starts


def building_scenario(directory: Path, seed: int, robots: int, duration: float) -> Path:
    """Write the synthetic building as a Nav2 map and a scenario on it; return the scenario."""
    import yaml

    occ, nodes, edges, locations, starts = synthetic_building(seed)
    write_nav2_map(directory / "building.yaml", occ, 0.03, (0.0, 0.0), f"synthetic building, seed {seed}")
    names = sorted(locations)
    rng = np.random.default_rng(seed + 1)
    missions = [[names[i] for i in rng.choice(len(names), 3, replace=False)] for _ in range(robots)]
    spec = directory / "building_missions.rv"
    spec.write_text(
        f"domain region = {{{', '.join(names)}}}\ninput inside(region), outside(region)\ngoal inside\n"
        "def reach(L) = (outside(L))*; inside(L)\n"
        + "".join(f"mission M{k} = ({'; '.join(f'reach({n})' for n in p)})*\n" for k, p in enumerate(missions)))
    office = yaml.safe_load((SCENARIOS / "office.yaml").read_text())
    scenario = {
        "name": "building",
        "map": {"occupancy": "building.yaml",
                "locations": {n: {"center": list(c), "radius": r} for n, (c, r) in locations.items()}},
        "graph": {"nodes": {n: ("location" if n in locations else list(p)) for n, p in nodes.items()},
                  "twoway": [list(e) for e in edges]},
        "robots": [{"name": f"G{k}", "start": [*starts[k % len(starts)], 90.0], "mission": f"M{k}"}
                   for k in range(robots)],
        "robot_defaults": {"radius": 0.25, "max_speed": 0.5, "max_accel": 0.5, "max_turn_rate": 120.0,
                           "max_turn_accel": 240.0},
        "specs": {"trajectory": {"file": str(ROOT / "specs/safety.rv"), "properties": ["CA"]},
                  "route": {"file": str(ROOT / "specs/routes.rv"), "properties": ["ND", "SP"]},
                  "mission": {"file": spec.name, "missions": [f"M{k}" for k in range(robots)]}},
        "simulation": {"time_step": 0.2, "duration": duration, "seed": seed},
        "planner": dict(office["planner"], safety_margin=0.025, clearance_cap=0.3, waypoint_radius=0.25,
                        grid_resolution=0.2),
    }
    path = directory / "building_scenario.yaml"
    path.write_text(yaml.safe_dump(scenario, sort_keys=False))
    return path


# --- measuring --------------------------------------------------------------------------------


def load_cost(path: Path) -> tuple[float, float, object]:
    """Wall and CPU seconds to load a scenario and build its simulation (map, world,
    navigators; the distance fields come later, one per sub-goal on first use)."""
    from rvspec.nav.model.scenario import load_scenario
    from rvspec.nav.sim.simulate import Simulation

    wall, cpu = time.perf_counter(), time.process_time()
    sim = Simulation(load_scenario(path))
    return time.perf_counter() - wall, time.process_time() - cpu, sim


def field_cost(sim) -> tuple[int, float]:
    """Make the distance field of every graph node; (fields, CPU ms per field)."""
    cpu = time.process_time()
    nodes = [n for n in sorted(sim.map.nodes) if n not in sim.map._fields]
    for n in nodes:
        sim.field(n)
    return len(nodes), 1e3 * (time.process_time() - cpu) / max(1, len(nodes))


def step_cost(sim, steps: int) -> tuple[float, float]:
    """Wall and CPU ms per robot-step over `steps` steps of a built simulation."""
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        sim.step()
    n = steps * len(sim.robots)
    return 1e3 * (time.perf_counter() - wall) / n, 1e3 * (time.process_time() - cpu) / n


def measure(path: Path, steps: int) -> dict:
    """One map: load, `steps` steps from cold (fields made as the robots need them), every
    field made, `steps` more steps (fields ready)."""
    load_wall, load_cpu, sim = load_cost(path)
    cold = step_cost(sim, steps)
    fields, per_field = field_cost(sim)
    warm = step_cost(sim, steps)
    return {"load": (load_wall, load_cpu), "cold": cold, "warm": warm, "fields": (fields, per_field),
            "cells": sim.world.grid.shape if sim.world.grid is not None else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=300, help="control steps per measurement (default 300)")
    ap.add_argument("--repeat", type=int, default=1, help="measurements per map (default 1)")
    ap.add_argument("--seed", type=int, default=1, help="of the synthetic building (default 1)")
    ap.add_argument("--write-office-grid", action="store_true", help="(re)make scenarios/maps/office_grid.*")
    args = ap.parse_args(argv)
    if args.write_office_grid:
        print(write_office_grid())
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        big = building_scenario(Path(tmp), args.seed, 4, 2 * args.steps * 0.2)
        print(f"synthetic building (seed {args.seed}) written in {time.perf_counter() - t:.2f} s")
        cases = [("office (walls)", SCENARIOS / "office.yaml"), ("office_grid", SCENARIOS / "office_grid.yaml"),
                 ("building", big)]
        print(f"{args.steps} steps cold (fields made on first use), then every field made, then {args.steps} "
              "steps warm; 4 robots each; CPU ms per robot-step (wall in brackets), x: over the office's")
        print(f"{'map':<15} {'cells':>11} {'load s':>13} {'cold ms':>14} {'x':>5} {'warm ms':>14} {'x':>5} "
              f"{'fields':>7} {'ms/field':>9}")
        for k in range(args.repeat):
            rows = [(name, measure(path, args.steps)) for name, path in cases]
            base = rows[0][1]
            for name, r in rows:
                cells = "walls" if r["cells"] is None else f"{r['cells'][1]}x{r['cells'][0]}"
                print(f"{name:<15} {cells:>11} {r['load'][1]:6.2f} ({r['load'][0]:5.2f}) "
                      f"{r['cold'][1]:6.2f} ({r['cold'][0]:5.2f}) {r['cold'][1] / base['cold'][1]:5.2f} "
                      f"{r['warm'][1]:6.2f} ({r['warm'][0]:5.2f}) {r['warm'][1] / base['warm'][1]:5.2f} "
                      f"{r['fields'][0]:7d} {r['fields'][1]:9.1f}")
            if k + 1 < args.repeat:
                print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
