"""The geometric map: shapely geometry plus the numpy arrays the planners' hot path uses.

Shapely builds the map and answers exact questions; the same shapes are kept as flat numpy
arrays (wall segments, polygon edges) so that N candidate rollouts x T steps can be labelled
in a handful of vectorised operations.

A map given as an occupancy grid (`MapSpec.occupancy`) has the same interface: its
obstacles' distances come from a distance transform of the grid (`GridObstacles`, in place of
the wall segments; the bound it gives, and why it is safe, is in its docstring), its shapely
geometry is the union of the occupied cells' squares, and sight lines are marched over the
distance bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import shapely

from rvspec.nav.model.geometry import SegmentSet, _edge_slopes, _polygon_edges, points_in_polygon
from rvspec.nav.model.occupancy import GridObstacles, obstacles, occupied_geometry
from rvspec.nav.model.scenario import MapSpec, Scenario

__all__ = ["Door", "DistanceField", "FieldGrid", "MapIndex", "Region", "SegmentSet", "World",
           "points_in_polygon"]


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


@dataclass(frozen=True)
class Door:
    """A graph node in a door: the gap between two wall ends, of `width`, with unit `normal`."""

    node: str
    position: tuple[float, float]
    normal: tuple[float, float]
    width: float

    def offset(self, x: float, y: float) -> float:
        """How far (x, y) is from the door's line along its normal (negative: on the side
        the normal points away from)."""
        return (x - self.position[0]) * self.normal[0] + (y - self.position[1]) * self.normal[1]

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
        self.grid = map_spec.occupancy
        self.walls: SegmentSet | GridObstacles
        if self.grid is not None:
            # the obstacles are the occupied cells: distances from the distance transform, the
            # geometry the union of their squares
            self.walls_geometry = occupied_geometry(self.grid)
            self.walls = obstacles(self.grid)
            # the map index on the grid's own cells, so that its slack (half a cell diagonal)
            # bounds how far the distance bound drops inside a cell from the cell's centre
            index_resolution = self.grid.resolution
        else:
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
        self._field_grids: dict[tuple[float, float], FieldGrid] = {}

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> World:
        # the map index's cells: half a distance-field cell (any size gives exact answers;
        # this one answers most queries from the table in the map's own unit)
        return cls(scenario.map, scenario.graph.nodes, 0.5 * scenario.planner.grid_resolution)

    def doors(self, robot_radius: float) -> dict[str, Door]:
        """Graph nodes that sit in a gap between two wall ends (a door), with the gap's normal.

        A door is a gap a robot of `robot_radius` fits through but at most 3.2 robot diameters
        wide (wider gaps are open space), with the node within 12% of the gap's width of the
        gap's line. Both bounds scale with the map, so they hold in any unit.
        """
        max_width = 6.4 * robot_radius
        if self.grid is not None:
            return self._grid_doors(robot_radius, max_width)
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
                    if not 2 * robot_radius < width <= max_width:
                        continue
                    gap = shapely.LineString([p, q])
                    if gap.distance(node) > 0.12 * width:
                        continue
                    # a gap, not a wall: only its two ends touch the walls
                    inner = shapely.LineString([p, q]).interpolate(0.5, normalized=True)
                    if self.walls_geometry.distance(inner) < 1e-9 * width:
                        continue
                    if best is None or width < best[0]:
                        best = (width, p, q)
            if best is not None:
                width, p, q = best
                nx, ny = (q[1] - p[1]) / width, -(q[0] - p[0]) / width
                out[name] = Door(name, pos, (nx, ny), width)
        return out

    # directions of the rays a door is looked for along (half of them; each with its opposite)
    DOOR_RAYS = 90

    def _grid_doors(self, robot_radius: float, max_width: float) -> dict[str, Door]:
        """`doors` on a grid, where walls have no ends to pair: a door is found where the free
        width across a line (rays both ways, over DOOR_RAYS directions) is least among the
        points within 12% of the largest door width of the node, a robot fits (more than 2
        radii) and it is at most `max_width`, the node is within 12% of that width of that
        line, and a step of the width plus a radius out along the line's normal, on both
        sides, the free width along the same direction is more than 1.5 times the door's (a
        door opens into rooms or halls; a corridor is as narrow a step further on)."""
        angles = np.arange(self.DOOR_RAYS) * (math.pi / self.DOOR_RAYS)
        reach = 2.0 * max_width
        near = 0.12 * max_width
        step = max(near / 4, self.walls.res)
        ticks = np.arange(-near, near + 1e-12, step)
        ox, oy = (a.ravel() for a in np.meshgrid(ticks, ticks))
        keep = ox * ox + oy * oy <= near * near
        ox, oy = ox[keep], oy[keep]
        out: dict[str, Door] = {}
        for name, pos in sorted(self.nodes.items()):
            widths, k = self._widths(pos[0] + ox, pos[1] + oy, angles, reach)
            fits = (widths > 2 * robot_radius) & (widths <= max_width)
            if not fits.any():
                continue
            c = int(np.flatnonzero(fits)[np.argmin(widths[fits])])
            width, theta = float(widths[c]), float(angles[k[c]])
            cx, cy = pos[0] + ox[c], pos[1] + oy[c]
            # rounded, so that an axis-aligned door's normal is exactly (0, 1) or (1, 0)
            nx, ny = round(-math.sin(theta), 12) + 0.0, round(math.cos(theta), 12) + 0.0
            if ny < 0 or ny == 0 and nx < 0:
                nx, ny = -nx, -ny
            if abs(ox[c] * nx + oy[c] * ny) > 0.12 * width:
                continue
            out_step = width + robot_radius
            beyond, _ = self._widths(np.array([cx + out_step * nx, cx - out_step * nx]),
                                     np.array([cy + out_step * ny, cy - out_step * ny]), angles[k[c]:k[c] + 1], reach)
            if (beyond > 1.5 * width).all():
                out[name] = Door(name, pos, (nx, ny), width)
        return out

    def _widths(self, px: np.ndarray, py: np.ndarray, angles: np.ndarray, reach: float):
        """Per point: the least free width through it over the lines of the given angles (rays
        both ways, each capped at `reach`; 0 where the point itself is not free) and the index
        of that line's angle."""
        both = np.concatenate([angles, angles + math.pi])
        ux = np.broadcast_to(np.cos(both), (px.size, both.size)).ravel()
        uy = np.broadcast_to(np.sin(both), (px.size, both.size)).ravel()
        sx = np.repeat(px, both.size)
        sy = np.repeat(py, both.size)
        free = self._ray_lengths(sx, sy, ux, uy, reach).reshape(px.size, both.size)
        widths = free[:, : angles.size] + free[:, angles.size:]
        k = np.argmin(widths, axis=1)
        least = widths[np.arange(px.size), k]
        least[self.walls.distance(px, py) <= 0] = 0.0
        return least, k

    def _ray_lengths(self, px, py, ux: np.ndarray, uy: np.ndarray, reach: float) -> np.ndarray:
        """How far each ray (from (px, py) along (ux, uy)) runs before the obstacles' distance
        bound reaches 0, at most `reach`: marched by the bound, so never past an obstacle by
        more than the least step (a quarter cell)."""
        t = np.zeros(ux.size)
        active = np.arange(ux.size)
        step = 0.25 * self.walls.res
        while active.size:
            d = self.walls.distance(px[active] + ux[active] * t[active], py[active] + uy[active] * t[active])
            moving = (d > 0) & (t[active] < reach)
            active = active[moving]
            t[active] = np.minimum(t[active] + np.maximum(d[moving], step), reach)
        return t

    def crosses_obstacles(self, x: np.ndarray, y: np.ndarray, goal) -> np.ndarray:
        """Whether the segment from each point to `goal` crosses a wall (on a grid: may meet
        an occupied cell, `GridObstacles.crosses`)."""
        if self.grid is not None:
            return self.walls.crosses(x, y, goal)
        return _crosses_walls(x, y, goal, self.walls)

    def narrowest(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        """The least wall clearance along the middle half of the segment a-b (its ends, in
        door gaps, do not count): half the free width of a passage from a to b."""
        t = np.linspace(0.25, 0.75, 41)
        xs = a[0] + t * (b[0] - a[0])
        ys = a[1] + t * (b[1] - a[1])
        return float(self.walls.distance(xs, ys).min())

    def lane_code(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Per point: 0 outside the one-way regions, k + 1 inside the k-th of `lane_names`."""
        code = np.zeros(np.shape(x), dtype=np.uint8)
        for k, name in enumerate(self.lane_names):
            code[self.regions[name].contains(x, y)] = k + 1
        return code

    def walls_near(self, x: float, y: float, reach: float) -> SegmentSet:
        """The wall segments within `reach` of (x, y) (on a grid: all its obstacles, whose
        distances cost the same wherever they are)."""
        if self.grid is not None:
            return self.walls
        near = _segment_point_distance(self.walls, x, y) <= reach
        return self.walls.subset(np.flatnonzero(near))

    def regions_near(self, x: float, y: float, reach: float, among: list[Region] | None = None) -> list[Region]:
        """Regions (of `among`, default all, in their order) whose bounding box comes within
        `reach` of (x, y)."""
        out = []
        for region in self.regions.values() if among is None else among:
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

    def field_grid(self, resolution: float, clearance: float) -> FieldGrid:
        """The grid the distance fields of this resolution and clearance share (made once)."""
        key = (resolution, clearance)
        grid = self._field_grids.get(key)
        if grid is None:
            grid = self._field_grids[key] = FieldGrid(self, resolution, clearance)
        return grid

    def free_mask(self, xs: np.ndarray, ys: np.ndarray, clearance: float) -> np.ndarray:
        """Points inside the bounds and farther than `clearance` from every wall."""
        x0, y0, x1, y1 = self.bounds
        inside = (xs > x0) & (xs < x1) & (ys > y0) & (ys < y1)
        distance = _chunked(self.walls.distance, np.ravel(xs), np.ravel(ys)).reshape(np.shape(xs))
        return inside & (distance > clearance)


class MapIndex:
    """A grid over the map that answers most point queries without exact geometry.

    Each cell keeps the wall distance at its centre and, per region, whether the whole cell is
    inside (1), outside (0) or near the boundary (2). Within a cell the wall distance cannot
    differ from the centre's by more than half the cell diagonal, so points whose cell is
    clearly far from every wall, or clearly inside or outside a region, are answered from the
    grid; only the others get the exact tests. Answers are exact either way.

    The tables have one entry more than the grid has cells, read for points off the grid
    (cell -1): a wall distance of -inf and the status "near the boundary", so that those
    points always get the exact tests.
    """

    def __init__(self, world: World, resolution: float):
        x0, y0, x1, y1 = world.bounds
        self.x0, self.y0, self.res = x0, y0, resolution
        self.nx = int(math.ceil((x1 - x0) / resolution))
        self.ny = int(math.ceil((y1 - y0) / resolution))
        self.slack = resolution * math.sqrt(0.5)
        self._axis_sizes = np.array([self.ny, self.nx], dtype=np.uintp)
        cx = x0 + (np.arange(self.nx) + 0.5) * resolution
        cy = y0 + (np.arange(self.ny) + 0.5) * resolution
        gx, gy = (a.ravel() for a in np.meshgrid(cx, cy))
        self.wall_distance = np.append(_chunked(lambda a, b: world.walls.distance(a, b), gx, gy), -np.inf)
        self.region_row = {name: k for k, name in enumerate(world.regions)}
        self.region_status = np.full((len(world.regions), gx.size + 1), 2, dtype=np.uint8)  # (regions, cells + 1)
        for name, reg in world.regions.items():
            inside = reg.contains(gx, gy)
            status = self.region_status[self.region_row[name], :-1]
            status[:] = inside
            # cells farther than 2 slack from the bounding box are farther than slack from the boundary
            bx0, by0, bx1, by1 = reg.bbox
            pad = 2 * self.slack
            near = np.flatnonzero((gx >= bx0 - pad) & (gx <= bx1 + pad) & (gy >= by0 - pad) & (gy <= by1 + pad))
            px, py = gx[near], gy[near]
            if reg.edges is None:
                to_boundary = np.abs(np.hypot(px - reg.center[0], py - reg.center[1]) - reg.radius)
            else:
                to_boundary = _chunked(SegmentSet(reg.edges).distance, px, py)
            status[near[to_boundary <= self.slack]] = 2

    def cells(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Flat cell index of each point, -1 outside the grid."""
        # y and x side by side, so that each step is one array operation for both (the same
        # arithmetic per element as two separate passes)
        x = np.asarray(x, dtype=float)
        ji = np.empty((2,) + x.shape)
        np.subtract(y, self.y0, out=ji[0])
        np.subtract(x, self.x0, out=ji[1])
        np.divide(ji, self.res, out=ji)
        np.floor(ji, out=ji)
        ij = ji.astype(np.intp)
        # as unsigned, a negative index is larger than any bound: one comparison per axis
        on_grid = ij.view(np.uintp) < self._axis_sizes.reshape((2,) + (1,) * x.ndim)
        flat = ij[0] * self.nx
        flat += ij[1]
        return np.where(on_grid[0] & on_grid[1], flat, -1)

    def cell(self, x: float, y: float) -> int:
        """`cells` of one point."""
        i = math.floor((y - self.y0) / self.res)
        j = math.floor((x - self.x0) / self.res)
        return i * self.nx + j if 0 <= i < self.ny and 0 <= j < self.nx else -1


def _crosses_walls(x: np.ndarray, y: np.ndarray, goal, walls: SegmentSet) -> np.ndarray:
    """Whether the segment from each point to `goal` properly crosses a wall segment.

    One wall at a time over the points not yet known to cross one (a point's answer is an
    "any" over walls, so a point found crossing needs no further wall), and per wall the
    sight-line test only for points on the far side of the wall's line from the goal (the
    test's second factor; the first cannot make a near-side point cross). Each value is the
    same arithmetic, element by element, as the all-pairs test, so the answers are the same."""
    gx, gy = goal
    ax, ay, ex, ey = walls.ax, walls.ay, walls.dx, walls.dy  # (S,)
    bx, by = ax + ex, ay + ey
    wx, wy = bx - ax, by - ay
    # the sight line's ends either side of the wall: the goal's side, once per wall
    goal_side = wx * (gy - ay) - wy * (gx - ax)
    out = np.zeros(x.size, dtype=bool)
    active = np.arange(x.size)  # points not yet known to cross a wall
    px, py = x, y
    dx, dy = gx - px, gy - py
    for k in range(ax.size):
        # the point's side of the wall
        s3 = wx[k] * (py - ay[k]) - wy[k] * (px - ax[k])
        far = np.flatnonzero(s3 * goal_side[k] <= 0)
        if far.size == 0:
            continue
        fx, fy, fdx, fdy = px[far], py[far], dx[far], dy[far]
        # the wall's ends on either side of the sight line
        s1 = fdx * (ay[k] - fy) - fdy * (ax[k] - fx)
        s2 = fdx * (by[k] - fy) - fdy * (bx[k] - fx)
        hit = far[s1 * s2 <= 0]
        if hit.size:
            out[active[hit]] = True
            keep = np.ones(active.size, dtype=bool)
            keep[hit] = False
            active, px, py, dx, dy = active[keep], px[keep], py[keep], dx[keep], dy[keep]
            if active.size == 0:
                break
    return out


def _shifted(mask: np.ndarray, di: int, dj: int) -> np.ndarray:
    """out[i, j] = mask[i + di, j + dj], False beyond the edges."""
    ny, nx = mask.shape
    padded = np.pad(mask, 1)
    return padded[1 + di : ny + 1 + di, 1 + dj : nx + 1 + dj]


def _chunked(fn, x: np.ndarray, y: np.ndarray, size: int = 2048) -> np.ndarray:
    """fn over points in chunks whose (points, segments) temporaries stay in cache."""
    if x.size == 0:
        return fn(x, y)
    return np.concatenate([fn(x[k : k + size], y[k : k + size]) for k in range(0, x.size, size)])


def _segment_point_distance(segs: SegmentSet, x: float, y: float) -> np.ndarray:
    rx = x - segs.ax
    ry = y - segs.ay
    t = np.minimum(np.maximum((rx * segs.dx + ry * segs.dy) * segs.inv_length2, 0.0), 1.0)
    return np.hypot(rx - t * segs.dx, ry - t * segs.dy)


class LaneOnGrid(NamedTuple):
    """A one-way region as the distance fields' grid sees it."""

    region: Region
    heading: float
    inside: np.ndarray  # (ny, nx): the grid points inside it
    inside_free: np.ndarray  # the same for the grid's free points only
    edges: SegmentSet


class FieldGrid:
    """What the distance fields of one world, resolution and wall clearance share: the grid,
    its free cells, the grid moves' costs and the one-way regions on it."""

    # the 8 grid moves (di, dj) and their lengths in cells
    STEPS = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]

    # inside a one-way region a robot may only head within a few degrees of the lane's
    # direction: grid moves along it cost their length, moves 45 degrees off it cost this much
    # more (they stand for a long shallow drift), other moves are not allowed
    OBLIQUE_FACTOR = 3.0

    def __init__(self, world: World, resolution: float, clearance: float):
        x0, y0, x1, y1 = world.bounds
        self.x0, self.y0, self.res = x0, y0, resolution
        self.nx = int(math.ceil((x1 - x0) / resolution)) + 1
        self.ny = int(math.ceil((y1 - y0) / resolution)) + 1
        xs = x0 + np.arange(self.nx) * resolution
        ys = y0 + np.arange(self.ny) * resolution
        self.gx, self.gy = np.meshgrid(xs, ys)  # (ny, nx)
        self.crosses = world.crosses_obstacles
        self.free = world.free_mask(self.gx, self.gy, clearance)
        self.blocked = ~self.free
        self.free_cells = np.flatnonzero(self.free)
        self.free_x = self.gx.ravel()[self.free_cells]
        self.free_y = self.gy.ravel()[self.free_cells]
        self.lanes: list[LaneOnGrid] = []
        for region in world.regions.values():
            if region.kind == "oneway":
                inside = region.contains(self.gx, self.gy)
                self.lanes.append(LaneOnGrid(
                    region, world.oneway_heading[region.name], inside, inside.ravel()[self.free_cells],
                    SegmentSet(region.edges),
                ))
        self.lane_code = world.lane_code(self.gx, self.gy)
        self.moves = [(di, dj, cost) for (di, dj, _), cost in zip(self.STEPS, self._move_costs(), strict=True)]
        self.plain_moves = [(di, dj, length * resolution) for di, dj, length in self.STEPS]
        self._edges = self._move_edges()

    def _move_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The grid as a graph for shortest paths towards the goal: for each move (di, dj)
        from a free cell u to the free cell v = u + (di, dj) of finite cost c(u), an edge
        v -> u of weight c(u) (distances run from the goal outwards). Flat cell indices."""
        ny, nx = self.gx.shape
        index = np.arange(ny * nx).reshape(ny, nx)
        sources, targets, weights = [], [], []
        for di, dj, cost in self.moves:
            # u ranges over the cells whose neighbour u + (di, dj) is on the grid
            rows = slice(max(0, -di), ny - max(0, di))
            cols = slice(max(0, -dj), nx - max(0, dj))
            u = index[rows, cols]
            v = index[rows.start + di : rows.stop + di, cols.start + dj : cols.stop + dj]
            c = np.broadcast_to(cost, (ny, nx))[rows, cols] if isinstance(cost, np.ndarray) else np.full(u.shape, cost)
            keep = self.free[rows, cols] & self.free.ravel()[v] & np.isfinite(c)
            sources.append(v[keep])
            targets.append(u[keep])
            weights.append(c[keep])
        return np.concatenate(sources), np.concatenate(targets), np.concatenate(weights)

    def shortest(self, seeds: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Distances (ny, nx) to the goal: the least of start[s] + the grid path from a seed
        cell s, over the moves' one-way costs; inf where no path leads. scipy's Dijkstra from
        one extra node joined to every seed by an edge of start[s] + 1 (a sparse graph cannot
        hold an edge of weight 0), the 1 taken off after.

        The grid's edges are put in compressed rows once (`_grid_rows`); each goal only adds
        the extra node's row, the last one. The graph is the same edge set with the same
        weights as one built from scratch, so Dijkstra gives the same distances."""
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import dijkstra

        n = self.gx.size
        seed_cells = np.flatnonzero(seeds)
        indptr, indices, data = self._grid_rows()
        graph = csr_matrix(
            (np.concatenate([data, start.ravel()[seed_cells] + 1.0]),
             np.concatenate([indices, seed_cells]),
             np.append(indptr, indptr[-1] + seed_cells.size)),
            shape=(n + 1, n + 1),
        )
        dist = dijkstra(graph, directed=True, indices=n)[:n] - 1.0
        return dist.reshape(self.gx.shape)

    def _grid_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The grid graph's edges as compressed rows (indptr over the n cells, column
        indices, weights), built on first use and kept."""
        rows = getattr(self, "_rows", None)
        if rows is None:
            from scipy.sparse import csr_matrix

            n = self.gx.size
            src, dst, w = self._edges
            grid = csr_matrix((w, (src, dst)), shape=(n, n + 1))
            grid.sort_indices()
            rows = self._rows = (grid.indptr, grid.indices, grid.data)
        return rows

    def _move_costs(self) -> list:
        """Per grid move, its cost from each cell (scalar, or an array where lanes restrict it)."""
        costs = []
        for di, dj, length in self.STEPS:
            base = length * self.res
            angle = math.degrees(math.atan2(dj, di)) % 360.0
            cost = None
            for lane in self.lanes:
                off = abs((angle - lane.heading + 180.0) % 360.0 - 180.0)
                if off <= 22.5:
                    continue
                value = base * self.OBLIQUE_FACTOR if off <= 67.5 else np.inf
                if cost is None:
                    cost = np.full(self.gx.shape, base)
                # the rule binds moves that start in the lane and moves that enter it
                enters = _shifted(lane.inside, di, dj)
                cost[lane.inside | enters] = value
            costs.append(base if cost is None else cost)
        return costs

    def seeds(self, goal: tuple[float, float]) -> np.ndarray:
        """Free cells whose straight line to the goal is allowed: it crosses no wall, and
        through a one-way region it runs the region's way (within 15 degrees)."""
        fx, fy = self.free_x, self.free_y
        sight = ~self.crosses(fx, fy, goal)
        bearing = np.degrees(np.arctan2(goal[0] - fx, goal[1] - fy)) % 360.0
        for lane in self.lanes:
            off = np.abs((bearing - lane.heading + 180.0) % 360.0 - 180.0)
            # only lines still in sight and off the lane's way depend on touching the lane
            at_stake = sight & ~(off < 15.0)
            if lane.region.contains(np.array([goal[0]]), np.array([goal[1]]))[0]:
                sight &= ~at_stake
                continue
            sight &= ~(at_stake & lane.inside_free)
            check = np.flatnonzero(at_stake & ~lane.inside_free)
            sight[check[_crosses_walls(fx[check], fy[check], goal, lane.edges)]] = False
        near = (fx - goal[0]) ** 2 + (fy - goal[1]) ** 2 <= (1.5 * self.res) ** 2
        seeds = np.zeros(self.gx.shape, dtype=bool)
        seeds.ravel()[self.free_cells[sight | near]] = True
        return seeds


_PLAIN_NUMBERS = (float, int)


class DistanceField:
    """Geodesic (shortest path around walls) distance to one goal point, on a grid.

    DWA's "final distance to goal" is read from this field rather than as a straight line,
    so that a sub-goal behind a wall (a door seen from the wrong room) does not trap the robot.
    """

    # False: one point is read through the array path too (the reference of `_read_point`)
    point_reads = True

    def __init__(self, world: World, goal: tuple[float, float], resolution: float, clearance: float):
        grid = world.field_grid(resolution, clearance)
        self.x0, self.y0, self.res = grid.x0, grid.y0, resolution
        nx, ny = self.nx, self.ny = grid.nx, grid.ny
        gx, gy = grid.gx, grid.gy
        # seed: free cells in sight of the goal get their straight-line distance (exact, and
        # without the 8-neighbour grid's bias of directions towards multiples of 45 degrees)
        seeds = grid.seeds(goal)
        if not seeds.any():
            d2 = np.where(grid.free, (gx - goal[0]) ** 2 + (gy - goal[1]) ** 2, np.inf)
            seeds = d2 == d2.min()
        start = np.full((ny, nx), np.inf)
        start[seeds] = np.hypot(gx[seeds] - goal[0], gy[seeds] - goal[1])
        padded = np.full((ny + 2, nx + 2), np.inf)
        dist = padded[1:-1, 1:-1]
        dist[...] = grid.shortest(seeds, start)
        # cells next to walls take a neighbour's value (+ the step), so that interpolation near
        # walls stays finite; they never propagate back into free space
        for _ in range(3):
            fill = dist.copy()
            for di, dj, cost in grid.plain_moves:
                np.minimum(fill, padded[1 + di : ny + 1 + di, 1 + dj : nx + 1 + dj] + cost, out=fill)
            dist[grid.blocked] = fill[grid.blocked]
        finite = np.isfinite(dist)
        # farther than anything reachable: twice the largest distance plus the map's diagonal
        diagonal = math.hypot(grid.gx[-1, -1] - grid.x0, grid.gy[-1, -1] - grid.y0)
        self.unreachable = float(dist[finite].max() * 2 + diagonal) if finite.any() else 1e3 * diagonal
        self.grid = np.where(finite, dist, self.unreachable)
        self.lane_code = grid.lane_code
        # query points are clamped to the grid, x then y: its origin and its last cell
        self._origin = np.array([[self.x0], [self.y0]])
        self._last_cell = np.array([[nx - 1.000001], [ny - 1.000001]])
        self._lane_code_flat = self.lane_code.ravel()
        # flat offsets of a grid point's neighbours right, above and above right
        self._corner_offsets = np.array([0, 1, nx, nx + 1])[:, None]
        # the way to the goal: minus the gradient, normalised (zero where the field is flat)
        gy, gx = np.gradient(self.grid, resolution)
        # (a distance's gradient is dimensionless, about 1 where defined; where it is not, at
        # the goal and on ridges, it is near 0 and its direction is rounding noise: no way)
        norm = np.hypot(gx, gy)
        flat = norm < 1e-6
        norm[flat] = 1.0
        gx[flat] = gy[flat] = 0.0
        self.way = np.stack([-gx / norm, -gy / norm, self.grid])  # (3, ny, nx)
        # the grid as Python floats by flat index, for readings of one point (`_read_point`)
        self._grid_cells = memoryview(self.grid.reshape(-1))
        self._lane_cells = memoryview(np.ascontiguousarray(self._lane_code_flat))
        self._last_x, self._last_y = nx - 1.000001, ny - 1.000001

    def _read_point(self, x: float, y: float, lane=None) -> float:
        """`_interpolate` of the distance grid at one point, on Python floats: the same IEEE
        operations in the same order (the four corners' products summed left to right, as
        numpy's reduction over the corner axis adds them), without numpy's per-call cost;
        the route layer reads the fields point by point."""
        fx = (x - self.x0) / self.res
        fy = (y - self.y0) / self.res
        # np.maximum/np.minimum keep the first operand unless it is below/above the bound
        fx = fx if fx >= 0.0 else 0.0
        fy = fy if fy >= 0.0 else 0.0
        fx = fx if fx <= self._last_x else self._last_x
        fy = fy if fy <= self._last_y else self._last_y
        jx, jy = int(fx), int(fy)
        tx, ty = fx - jx, fy - jy
        sx, sy = 1 - tx, 1 - ty
        w0, w1, w2, w3 = sx * sy, tx * sy, sx * ty, tx * ty
        c = jy * self.nx + jx
        c2 = c + self.nx
        g = self._grid_cells
        if lane is not None:
            lanes = self._lane_cells
            m0 = w0 * (lanes[c] == lane)
            m1 = w1 * (lanes[c + 1] == lane)
            m2 = w2 * (lanes[c2] == lane)
            m3 = w3 * (lanes[c2 + 1] == lane)
            total = m0 + m1 + m2 + m3
            if total > 0:
                w0, w1, w2, w3 = m0 / total, m1 / total, m2 / total, m3 / total
        return g[c] * w0 + g[c + 1] * w1 + g[c2] * w2 + g[c2 + 1] * w3

    def _interpolate(self, grids: np.ndarray, x, y, lane=None) -> np.ndarray:
        # x and y side by side, so that each step below is one array operation for both
        x = np.asarray(x, dtype=float)
        shape = x.shape
        k = x.size
        xy = np.empty((2, k))
        xy[0] = x.reshape(-1)
        xy[1] = np.reshape(y, -1)
        np.subtract(xy, self._origin, out=xy)
        np.divide(xy, self.res, out=xy)
        np.maximum(xy, 0.0, out=xy)
        np.minimum(xy, self._last_cell, out=xy)
        ji = xy.astype(np.intp)
        # st[1] = t = (tx, ty), st[0] = s = 1 - t = (sx, sy); the corners' weights are the
        # products of a y weight and an x weight, all four in one multiplication:
        # (sy sx, sy tx, ty sx, ty tx), which are sx sy, tx sy, sx ty, tx ty (the product
        # commutes exactly)
        st = np.empty((2, 2, k))
        np.subtract(xy, ji, out=st[1])
        np.subtract(1, st[1], out=st[0])
        w = (st[:, 1, None, :] * st[None, :, 0, :]).reshape(4, k)
        corners = (ji[1] * self.nx + ji[0]) + self._corner_offsets  # (4, K)
        if lane is not None:
            # the field jumps across a lane's edge (crossing it is not allowed): read it only
            # from grid points on the query point's own side
            same = self._lane_code_flat[corners] == np.reshape(lane, -1)
            masked = w * same
            total = np.add.reduce(masked, axis=0)
            ok = total > 0
            w = np.where(ok, masked / np.where(ok, total, 1.0), w)
        flat = grids.reshape(grids.shape[:-2] + (-1,))
        out = np.add.reduce(flat[..., corners] * w, axis=-2)
        return out.reshape(grids.shape[:-2] + shape)

    def __call__(self, x: np.ndarray, y: np.ndarray, lane=None) -> np.ndarray:
        """Bilinear interpolation of the field at points (any shape); `lane` as from
        `World.lane_code` keeps the reading on the points' side of lane edges. One point
        given as Python numbers is read without numpy (`_read_point`, the same number) and
        comes back as a numpy float."""
        if self.point_reads and x.__class__ in _PLAIN_NUMBERS and y.__class__ in _PLAIN_NUMBERS and (
                lane is None or lane.__class__ is int) and math.isfinite(x) and math.isfinite(y):
            return np.float64(self._read_point(x, y, lane))
        return self._interpolate(self.grid, x, y, lane)

    def way_and_distance(self, x: np.ndarray, y: np.ndarray, lane=None) -> np.ndarray:
        """(3, ...) array: the unit direction (x, y) towards the goal, and the distance."""
        return self._interpolate(self.way, x, y, lane)
