"""An independent check of a finished run, from its written trajectories and the scenario's
geometry alone (shapely and numpy; not the monitors that drove the robots, nor the world's
distance code).

On an occupancy grid the obstacles are the occupied cells' squares and everything outside the
grid: distances are exact point-to-square distances (a shapely tree of the squares of the
occupied cells that border a free cell, with a point in an occupied cell at distance 0), so
the check does not share the distance transform and its bound with the planner.

`audit(scenario, out_dir)` reads `trajectories.csv` and `metrics.json` and returns, per run:
contacts (a footprint touching a wall or another footprint), margin breaches (closer than the
safety margin at a control step), one-way violations (a step inside a lane, the previous one
too, heading more than 15 degrees off the lane's way; the entering step may have any heading,
as the paper's rule), and the longest time a robot with an unfinished mission went without
entering a location it had not just left.
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import shapely

from rvspec.nav.model.scenario import Scenario


def read_tracks(path: Path) -> dict[str, np.ndarray]:
    """Rows (time, x, y, heading_deg) per robot from a trajectories.csv."""
    rows = defaultdict(list)
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows[r["robot"]].append((float(r["time"]), float(r["x"]), float(r["y"]), float(r["heading_deg"])))
    return {k: np.array(v) for k, v in rows.items()}


def longest_stalls(scenario: Scenario, tracks: dict[str, np.ndarray], metrics: dict) -> dict[str, tuple[float, float]]:
    """Per robot with an unfinished mission: (start, length) of the longest time it went
    without entering a location (from time 0 or an entry to the next entry or the end)."""
    discs = {n: shapely.Point(loc.center).buffer(loc.radius, quad_segs=64)
             for n, loc in scenario.map.locations.items()}
    out = {}
    for name, t in tracks.items():
        if metrics["robots"][name].get("done"):
            continue
        entries = [0.0]
        for disc in discs.values():
            inside = shapely.contains_xy(disc, t[:, 1], t[:, 2])
            entries += list(t[1:, 0][inside[1:] & ~inside[:-1]])
        entries = sorted(entries) + [float(t[-1, 0])]
        gaps = np.diff(entries)
        k = int(gaps.argmax())
        out[name] = (float(entries[k]), float(gaps[k]))
    return out


class Obstacles:
    """The scenario's obstacles as the audit measures them: wall polylines, or the occupied
    squares of an occupancy grid and the grid's outside."""

    def __init__(self, scenario: Scenario):
        grid = scenario.map.occupancy
        self.grid = grid
        if grid is None:
            self.walls = shapely.MultiLineString([list(w) for w in scenario.map.walls])
            return
        occ = grid.occupied
        res = grid.resolution
        self.x0, self.y0 = grid.origin
        # occupied cells with a free 4-neighbour (the outside is not free): the free space's
        # boundary runs along their sides, so the nearest obstacle point of a free point is on one
        padded = np.pad(occ, 1, constant_values=True)
        free_next = ~padded[:-2, 1:-1] | ~padded[2:, 1:-1] | ~padded[1:-1, :-2] | ~padded[1:-1, 2:]
        ii, jj = np.nonzero(occ & free_next)
        self.squares = shapely.box(self.x0 + jj * res, self.y0 + ii * res, self.x0 + (jj + 1) * res,
                                   self.y0 + (ii + 1) * res)
        self.tree = shapely.STRtree(self.squares)
        self.extent = shapely.box(*grid.bounds)
        self.outline = self.extent.exterior

    def touches(self, xy: np.ndarray, radius: float) -> bool:
        """Whether the path through the points (straight chords) comes within `radius`."""
        path = shapely.LineString(xy) if len(xy) > 1 else shapely.Point(xy[0])
        if self.grid is None:
            return self.walls.distance(path) <= radius
        if len(self.tree.query(path, predicate="dwithin", distance=radius)):
            return True
        return not self.extent.contains(path) or self.outline.distance(path) <= radius or \
            bool((self.distance(xy) <= 0).any())

    def distance(self, xy: np.ndarray) -> np.ndarray:
        """Each point's distance to the nearest obstacle (0 inside one)."""
        points = shapely.points(xy)
        if self.grid is None:
            return shapely.distance(self.walls, points)
        out = np.full(len(xy), np.inf)
        if len(self.squares):
            (k, _), d = self.tree.query_nearest(points, return_distance=True)
            np.minimum.at(out, k, d)
        inside = shapely.contains_xy(self.extent, xy[:, 0], xy[:, 1])
        out = np.minimum(out, np.where(inside, shapely.distance(self.outline, points), 0.0))
        res = self.grid.resolution
        i = np.floor((xy[:, 1] - self.y0) / res).astype(np.intp)
        j = np.floor((xy[:, 0] - self.x0) / res).astype(np.intp)
        h, w = self.grid.occupied.shape
        on = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        blocked = np.zeros(len(xy), dtype=bool)
        blocked[on] = self.grid.occupied[i[on], j[on]]
        out[blocked] = 0.0
        return out


def audit(scenario: Scenario, out_dir: str | Path) -> dict:
    out = Path(out_dir)
    tracks = read_tracks(out / "trajectories.csv")
    metrics = json.loads((out / "metrics.json").read_text())
    margin = scenario.planner.safety_margin
    radius = {r.name: r.radius for r in scenario.robots}
    obstacles = Obstacles(scenario)
    contacts = breaches = 0
    min_wall = min_robot = np.inf
    for name, t in tracks.items():
        if obstacles.touches(t[:, 1:3], radius[name]):
            contacts += 1  # the path between control steps (straight chords) touches a wall
        gap = obstacles.distance(t[:, 1:3]) - radius[name]
        min_wall = min(min_wall, float(gap.min()))
        breaches += int((gap <= margin).sum())
    names = sorted(tracks)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            gap = np.hypot(*(tracks[a][:, 1:3] - tracks[b][:, 1:3]).T) - radius[a] - radius[b]
            min_robot = min(min_robot, float(gap.min()))
            contacts += int((gap <= 0).sum())
            breaches += int((gap <= margin).sum())
    oneway = 0
    for ow in scenario.map.oneway.values():
        lane = shapely.union_all([shapely.Polygon(p) for p in ow.polygons])
        for t in tracks.values():
            inside = shapely.contains_xy(lane, t[:, 1], t[:, 2])
            staying = inside[1:] & inside[:-1]
            off = np.abs((t[1:, 3] - ow.heading_deg + 180.0) % 360.0 - 180.0)
            oneway += int((off[staying] >= 15.0).sum())
    stalls = longest_stalls(scenario, tracks, metrics)
    longest = max((length for _, length in stalls.values()), default=0.0)
    return {
        "robots": len(tracks),
        "rounds": {n: m["rounds"] for n, m in metrics["robots"].items()},
        "contacts": contacts,
        "margin_breaches": breaches,
        "one_way_violations": oneway,
        "min_wall_clearance": round(min_wall, 4),
        "min_robot_gap": round(min_robot, 4),
        "longest_without_new_location": round(longest, 1),
        "stalls": {n: (round(start, 1), round(length, 1)) for n, (start, length) in stalls.items()},
        "monitor_violations": sum(m["violations"] for m in metrics["robots"].values()),
    }
