"""The geometric map: shapely geometry plus the numpy arrays the planners' hot path uses.

Shapely builds the map and answers exact questions; the same shapes are kept as flat numpy
arrays (wall segments, polygon edges) so that N candidate rollouts x T steps can be labelled
in a handful of vectorised operations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from .scenario import MapSpec, Scenario


@dataclass(frozen=True)
class Region:
    """A named region of the map. Polygonal regions keep their edges as arrays (E, 4)."""

    name: str
    kind: str  # "room", "location" or "oneway"
    geometry: shapely.Geometry
    bbox: tuple[float, float, float, float]
    edges: np.ndarray | None  # (E, 4): x1, y1, x2, y2 over all rings of all polygons
    center: tuple[float, float] | None = None  # discs only
    radius: float = 0.0
    slopes: np.ndarray | None = None  # of the edges, filled on first use

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Vectorised point-in-region for arrays of coordinates of any (matching) shape."""
        if self.edges is None:
            cx, cy = self.center
            return (x - cx) ** 2 + (y - cy) ** 2 <= self.radius * self.radius
        if self.slopes is None:
            object.__setattr__(self, "slopes", _edge_slopes(self.edges))
        return points_in_polygon(x, y, self.edges, self.bbox, self.slopes)


def points_in_polygon(x: np.ndarray, y: np.ndarray, edges: np.ndarray, bbox=None, slopes=None) -> np.ndarray:
    """Crossing-number test of points against the polygon(s) given as edges (E, 4).

    Points outside `bbox` (xmin, ymin, xmax, ymax) are rejected before the edge tests.
    """
    shape = np.shape(x)
    px = np.ravel(x)
    py = np.ravel(y)
    out = np.zeros(px.size, dtype=bool)
    if bbox is not None:
        idx = np.flatnonzero((px >= bbox[0]) & (px <= bbox[2]) & (py >= bbox[1]) & (py <= bbox[3]))
        if idx.size == 0:
            return out.reshape(shape)
        px = px[idx, None]
        py = py[idx, None]
    else:
        idx = None
        px = px[:, None]
        py = py[:, None]
    x1, y1, y2 = edges[:, 0], edges[:, 1], edges[:, 3]
    slope = _edge_slopes(edges) if slopes is None else slopes
    crossings = ((y1 > py) != (y2 > py)) & (px < x1 + (py - y1) * slope)
    inside = np.bitwise_xor.reduce(crossings, axis=1)
    if idx is None:
        return inside.reshape(shape)
    out[idx] = inside
    return out.reshape(shape)


def _edge_slopes(edges: np.ndarray) -> np.ndarray:
    dy = edges[:, 3] - edges[:, 1]
    # horizontal edges never straddle a point's y, so their slope is never used
    return np.where(dy != 0, (edges[:, 2] - edges[:, 0]) / np.where(dy != 0, dy, 1.0), 0.0)


def _polygon_edges(polys: list[shapely.Polygon]) -> np.ndarray:
    rows = []
    for poly in polys:
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords)
            rows.append(np.column_stack([c[:-1], c[1:]]))
    return np.vstack(rows)


class SegmentSet:
    """Line segments as arrays, for vectorised point-to-segment distances."""

    def __init__(self, segments: np.ndarray):
        self.segments = np.asarray(segments, dtype=float).reshape(-1, 4)
        s = self.segments
        self.ax, self.ay = s[:, 0], s[:, 1]
        self.dx, self.dy = s[:, 2] - s[:, 0], s[:, 3] - s[:, 1]
        length2 = self.dx**2 + self.dy**2
        self.inv_length2 = np.where(length2 > 0, 1.0 / np.where(length2 > 0, length2, 1.0), 0.0)

    def __len__(self) -> int:
        return len(self.segments)

    def subset(self, index: np.ndarray) -> SegmentSet:
        return SegmentSet(self.segments[index])

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest segment (inf when there are none)."""
        if len(self) == 0:
            return np.full(np.shape(x), np.inf)
        px = np.asarray(x, dtype=float)[..., None]
        py = np.asarray(y, dtype=float)[..., None]
        rx = px - self.ax
        ry = py - self.ay
        t = np.clip((rx * self.dx + ry * self.dy) * self.inv_length2, 0.0, 1.0)
        ex = rx - t * self.dx
        ey = ry - t * self.dy
        return np.sqrt(np.min(ex * ex + ey * ey, axis=-1))


@dataclass(frozen=True)
class Door:
    """A graph node in a door: the gap between two wall ends, of `width`, with unit `normal`."""

    node: str
    position: tuple[float, float]
    normal: tuple[float, float]
    width: float

    def side_point(self, side: float, offset: float) -> tuple[float, float]:
        """The point `offset` from the door along side * normal."""
        return (self.position[0] + side * offset * self.normal[0], self.position[1] + side * offset * self.normal[1])


class World:
    """The map of a scenario: walls, regions and the graph nodes' places."""

    def __init__(
        self, map_spec: MapSpec, nodes: dict[str, tuple[float, float]] | None = None,
        index_resolution: float = 0.25,
    ):
        self.spec = map_spec
        self.bounds = map_spec.bounds
        self.walls_geometry = shapely.MultiLineString([list(w) for w in map_spec.walls])
        segs = [
            (a[0], a[1], b[0], b[1])
            for wall in map_spec.walls
            for a, b in zip(wall[:-1], wall[1:], strict=True)
            if a != b
        ]
        self.walls = SegmentSet(np.array(segs))
        self.regions: dict[str, Region] = {}
        for name, pts in map_spec.rooms.items():
            poly = shapely.Polygon(pts)
            self.regions[name] = Region(name, "room", poly, poly.bounds, _polygon_edges([poly]))
        for name, loc in map_spec.locations.items():
            disc = shapely.Point(loc.center).buffer(loc.radius, quad_segs=32)
            cx, cy = loc.center
            r = loc.radius
            self.regions[name] = Region(
                name, "location", disc, (cx - r, cy - r, cx + r, cy + r), None, loc.center, r
            )
        for name, ow in map_spec.oneway.items():
            polys = [shapely.Polygon(p) for p in ow.polygons]
            union = shapely.union_all(polys)
            self.regions[name] = Region(name, "oneway", union, union.bounds, _polygon_edges(polys))
        self.region_names = tuple(self.regions)
        self.lane_names = tuple(n for n, r in self.regions.items() if r.kind == "oneway")
        self.oneway_heading = {name: ow.heading_deg for name, ow in map_spec.oneway.items()}
        self.nodes = dict(nodes or {})
        self.index = MapIndex(self, index_resolution)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> World:
        return cls(scenario.map, scenario.graph.nodes)

    def doors(self, max_width: float = 8.0, tolerance: float = 0.6) -> dict[str, Door]:
        """Graph nodes that sit in a gap between two wall ends (a door), with the gap's normal."""
        ends = {p for wall in self.spec.walls for p in (wall[0], wall[-1])}
        ends |= {p for wall in self.spec.walls for p in wall}
        ends = sorted(ends)
        out: dict[str, Door] = {}
        for name, pos in self.nodes.items():
            node = shapely.Point(pos)
            best = None
            for i, p in enumerate(ends):
                for q in ends[i + 1 :]:
                    width = math.dist(p, q)
                    if not 0 < width <= max_width:
                        continue
                    gap = shapely.LineString([p, q])
                    if gap.distance(node) > tolerance:
                        continue
                    # a gap, not a wall: only its two ends touch the walls
                    inner = shapely.LineString([p, q]).interpolate(0.5, normalized=True)
                    if self.walls_geometry.distance(inner) < 1e-6:
                        continue
                    if best is None or width < best[0]:
                        best = (width, p, q)
            if best is not None:
                width, p, q = best
                nx, ny = (q[1] - p[1]) / width, -(q[0] - p[0]) / width
                out[name] = Door(name, pos, (nx, ny), width)
        return out

    def lane_code(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Per point: 0 outside the one-way regions, k + 1 inside the k-th of `lane_names`."""
        code = np.zeros(np.shape(x), dtype=np.uint8)
        for k, name in enumerate(self.lane_names):
            code[self.regions[name].contains(x, y)] = k + 1
        return code

    def walls_near(self, x: float, y: float, reach: float) -> SegmentSet:
        """The wall segments within `reach` of (x, y)."""
        near = _segment_point_distance(self.walls, x, y) <= reach
        return self.walls.subset(np.flatnonzero(near))

    def regions_near(self, x: float, y: float, reach: float) -> list[Region]:
        """Regions whose bounding box comes within `reach` of (x, y)."""
        out = []
        for region in self.regions.values():
            x0, y0, x1, y1 = region.bbox
            dx = max(x0 - x, 0.0, x - x1)
            dy = max(y0 - y, 0.0, y - y1)
            if dx * dx + dy * dy <= reach * reach:
                out.append(region)
        return out

    def regions_at(self, x: float, y: float) -> set[str]:
        """Names of the regions containing the point (vectorised test, as in the planners)."""
        xs = np.array([x])
        ys = np.array([y])
        return {name for name, reg in self.regions.items() if reg.contains(xs, ys)[0]}

    def wall_clearance(self, x: float, y: float) -> float:
        return float(self.walls.distance(np.array([x]), np.array([y]))[0])

    def free_mask(self, xs: np.ndarray, ys: np.ndarray, clearance: float) -> np.ndarray:
        """Points inside the bounds and farther than `clearance` from every wall."""
        x0, y0, x1, y1 = self.bounds
        inside = (xs > x0) & (xs < x1) & (ys > y0) & (ys < y1)
        return inside & (self.walls.distance(xs, ys) > clearance)


class MapIndex:
    """A grid over the map that answers most point queries without exact geometry.

    Each cell keeps the wall distance at its centre and, per region, whether the whole cell is
    inside (1), outside (0) or near the boundary (2). Within a cell the wall distance cannot
    differ from the centre's by more than half the cell diagonal, so points whose cell is
    clearly far from every wall, or clearly inside or outside a region, are answered from the
    grid; only the others get the exact tests. Answers are exact either way.
    """

    def __init__(self, world: World, resolution: float):
        x0, y0, x1, y1 = world.bounds
        self.x0, self.y0, self.res = x0, y0, resolution
        self.nx = int(math.ceil((x1 - x0) / resolution))
        self.ny = int(math.ceil((y1 - y0) / resolution))
        self.slack = resolution * math.sqrt(0.5)
        cx = x0 + (np.arange(self.nx) + 0.5) * resolution
        cy = y0 + (np.arange(self.ny) + 0.5) * resolution
        gx, gy = (a.ravel() for a in np.meshgrid(cx, cy))
        self.wall_distance = _chunked(lambda a, b: world.walls.distance(a, b), gx, gy)
        self.region_status: dict[str, np.ndarray] = {}
        for name, reg in world.regions.items():
            inside = reg.contains(gx, gy)
            if reg.edges is None:
                to_boundary = np.abs(np.hypot(gx - reg.center[0], gy - reg.center[1]) - reg.radius)
            else:
                to_boundary = _chunked(SegmentSet(reg.edges).distance, gx, gy)
            status = np.where(inside, 1, 0).astype(np.uint8)
            status[to_boundary <= self.slack] = 2
            self.region_status[name] = status

    def cells(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Flat cell index of each point, -1 outside the grid."""
        i = np.floor((y - self.y0) / self.res).astype(np.intp)
        j = np.floor((x - self.x0) / self.res).astype(np.intp)
        ok = (i >= 0) & (i < self.ny) & (j >= 0) & (j < self.nx)
        return np.where(ok, i * self.nx + j, -1)


def _crosses_walls(x: np.ndarray, y: np.ndarray, goal, walls: SegmentSet) -> np.ndarray:
    """Whether the segment from each point to `goal` properly crosses a wall segment."""
    gx, gy = goal
    dx, dy = gx - x[:, None], gy - y[:, None]  # (K, 1)
    ax, ay, ex, ey = walls.ax, walls.ay, walls.dx, walls.dy  # (S,)

    def side(px, py, qx, qy, rx, ry):
        return (qx - px) * (ry - py) - (qy - py) * (rx - px)

    # the wall's ends on either side of the sight line, and the sight line's ends either side of the wall
    s1 = dx * (ay - y[:, None]) - dy * (ax - x[:, None])
    s2 = dx * (ay + ey - y[:, None]) - dy * (ax + ex - x[:, None])
    s3 = side(ax, ay, ax + ex, ay + ey, x[:, None], y[:, None])
    s4 = side(ax, ay, ax + ex, ay + ey, gx, gy)
    return ((s1 * s2 <= 0) & (s3 * s4 <= 0)).any(axis=1)


def _shifted(mask: np.ndarray, di: int, dj: int) -> np.ndarray:
    """out[i, j] = mask[i + di, j + dj], False beyond the edges."""
    ny, nx = mask.shape
    padded = np.pad(mask, 1)
    return padded[1 + di : ny + 1 + di, 1 + dj : nx + 1 + dj]


def _chunked(fn, x: np.ndarray, y: np.ndarray, size: int = 20000) -> np.ndarray:
    return np.concatenate([fn(x[k : k + size], y[k : k + size]) for k in range(0, x.size, size)])


def _segment_point_distance(segs: SegmentSet, x: float, y: float) -> np.ndarray:
    rx = x - segs.ax
    ry = y - segs.ay
    t = np.clip((rx * segs.dx + ry * segs.dy) * segs.inv_length2, 0.0, 1.0)
    return np.hypot(rx - t * segs.dx, ry - t * segs.dy)


class DistanceField:
    """Geodesic (shortest path around walls) distance to one goal point, on a grid.

    DWA's "final distance to goal" is read from this field rather than as a straight line,
    so that a sub-goal behind a wall (a door seen from the wrong room) does not trap the robot.
    """

    _STEPS = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]

    def __init__(self, world: World, goal: tuple[float, float], resolution: float, clearance: float):
        x0, y0, x1, y1 = world.bounds
        self.x0, self.y0, self.res = x0, y0, resolution
        nx = int(math.ceil((x1 - x0) / resolution)) + 1
        ny = int(math.ceil((y1 - y0) / resolution)) + 1
        xs = x0 + np.arange(nx) * resolution
        ys = y0 + np.arange(ny) * resolution
        gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
        free = world.free_mask(gx, gy, clearance)
        dist = np.full((ny, nx), np.inf)
        move_cost = self._move_costs(world, gx, gy, resolution)
        # seed: free cells in sight of the goal get their straight-line distance (exact, and
        # without the 8-neighbour grid's bias of directions towards multiples of 45 degrees)
        sight = ~_crosses_walls(gx.ravel(), gy.ravel(), goal, world.walls).reshape(gx.shape)
        # a line through a one-way region only counts if it runs its way (within 15 degrees)
        bearing = np.degrees(np.arctan2(goal[0] - gx, goal[1] - gy)) % 360.0
        for lane in (r for r in world.regions.values() if r.kind == "oneway"):
            touches = _crosses_walls(gx.ravel(), gy.ravel(), goal, SegmentSet(lane.edges)).reshape(gx.shape)
            touches |= lane.contains(gx, gy) | bool(lane.contains(np.array([goal[0]]), np.array([goal[1]]))[0])
            off = np.abs((bearing - world.oneway_heading[lane.name] + 180.0) % 360.0 - 180.0)
            sight &= ~touches | (off < 15.0)
        near = (gx - goal[0]) ** 2 + (gy - goal[1]) ** 2 <= (1.5 * resolution) ** 2
        seeds = free & (sight | near)
        if not seeds.any():
            d2 = np.where(free, (gx - goal[0]) ** 2 + (gy - goal[1]) ** 2, np.inf)
            seeds = d2 == d2.min()
        dist[seeds] = np.hypot(gx[seeds] - goal[0], gy[seeds] - goal[1])
        steps = [(di, dj, cost) for (di, dj, _), cost in zip(self._STEPS, move_cost, strict=True)]
        padded = np.full((ny + 2, nx + 2), np.inf)
        blocked = ~free
        while True:
            padded[1:-1, 1:-1] = dist
            best = dist.copy()
            for di, dj, cost in steps:
                np.minimum(best, padded[1 + di : ny + 1 + di, 1 + dj : nx + 1 + dj] + cost, out=best)
            best[blocked] = np.inf
            if np.array_equal(best, dist):
                break
            dist = best
        steps = [(di, dj, c * resolution) for di, dj, c in self._STEPS]
        # cells next to walls take a neighbour's value (+ the step), so that interpolation near
        # walls stays finite; they never propagate back into free space
        for _ in range(3):
            padded[1:-1, 1:-1] = dist
            fill = dist.copy()
            for di, dj, cost in steps:
                np.minimum(fill, padded[1 + di : ny + 1 + di, 1 + dj : nx + 1 + dj] + cost, out=fill)
            dist = np.where(blocked, fill, dist)
        finite = np.isfinite(dist)
        self.unreachable = float(dist[finite].max() * 2 + 100) if finite.any() else 1e6
        self.grid = np.where(finite, dist, self.unreachable)
        self.nx, self.ny = nx, ny
        self.lane_code = world.lane_code(gx, gy)
        # the way to the goal: minus the gradient, normalised (zero where the field is flat)
        gy, gx = np.gradient(self.grid, resolution)
        norm = np.hypot(gx, gy)
        norm[norm == 0] = 1.0
        self.way = np.stack([-gx / norm, -gy / norm, self.grid])  # (3, ny, nx)

    # inside a one-way region a robot may only head within a few degrees of the lane's
    # direction: grid moves along it cost their length, moves 45 degrees off it cost this much
    # more (they stand for a long shallow drift), other moves are not allowed
    _OBLIQUE_FACTOR = 3.0

    @classmethod
    def _move_costs(cls, world: World, gx, gy, resolution: float) -> list:
        """Per grid move, its cost from each cell (scalar, or an array where lanes restrict it)."""
        lanes = [(r, world.oneway_heading[r.name]) for r in world.regions.values() if r.kind == "oneway"]
        inside = [(r.contains(gx, gy), heading) for r, heading in lanes]
        costs = []
        for di, dj, length in cls._STEPS:
            base = length * resolution
            angle = math.degrees(math.atan2(dj, di)) % 360.0
            cost = None
            for mask, heading in inside:
                off = abs((angle - heading + 180.0) % 360.0 - 180.0)
                if off <= 22.5:
                    continue
                value = base * cls._OBLIQUE_FACTOR if off <= 67.5 else np.inf
                if cost is None:
                    cost = np.full(gx.shape, base)
                # the rule binds moves that start in the lane and moves that enter it
                enters = _shifted(mask, di, dj)
                cost[mask | enters] = value
            costs.append(base if cost is None else cost)
        return costs

    def _interpolate(self, grids: np.ndarray, x, y, lane=None) -> np.ndarray:
        fx = np.clip((np.asarray(x, dtype=float) - self.x0) / self.res, 0, self.nx - 1.000001)
        fy = np.clip((np.asarray(y, dtype=float) - self.y0) / self.res, 0, self.ny - 1.000001)
        shape = fx.shape
        fx, fy = fx.ravel(), fy.ravel()
        i = fy.astype(np.intp)
        j = fx.astype(np.intp)
        ty = fy - i
        tx = fx - j
        base = i * self.nx + j
        corners = np.stack([base, base + 1, base + self.nx, base + self.nx + 1])  # (4, K)
        w = np.stack([(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty])
        if lane is not None:
            # the field jumps across a lane's edge (crossing it is not allowed): read it only
            # from grid points on the query point's own side
            same = self.lane_code.ravel()[corners] == np.ravel(lane)
            masked = w * same
            total = masked.sum(axis=0)
            ok = total > 0
            w = np.where(ok, masked / np.where(ok, total, 1.0), w)
        flat = grids.reshape(grids.shape[:-2] + (-1,))
        out = (flat[..., corners] * w).sum(axis=-2)
        return out.reshape(grids.shape[:-2] + shape)

    def __call__(self, x: np.ndarray, y: np.ndarray, lane=None) -> np.ndarray:
        """Bilinear interpolation of the field at points (any shape); `lane` as from
        `World.lane_code` keeps the reading on the points' side of lane edges."""
        return self._interpolate(self.grid, x, y, lane)

    def way_and_distance(self, x: np.ndarray, y: np.ndarray, lane=None) -> np.ndarray:
        """(3, ...) array: the unit direction (x, y) towards the goal, and the distance."""
        return self._interpolate(self.way, x, y, lane)
