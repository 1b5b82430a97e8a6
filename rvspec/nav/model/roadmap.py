"""Route graphs made from the map: a sparse roadmap of the free space.

`generate_graph` works on a grid of *conservative clearances* (`FreeSpace`): per cell a
lower bound on the distance from its centre to the nearest obstacle. Vector maps (walls as
polylines) get the exact distance to the walls and the map's bounds at each centre; occupancy
grids the Euclidean distance transform of the free cells minus half a cell diagonal (the
distance to an occupied cell's *area*, not its centre).

The roadmap:

1. the *configuration space* C: cells farther than the robot's footprint with its margin
   (`R + safety_margin`, R the largest robot radius) plus one cell from every obstacle, in
   the parts of the free space a start or location is in, and outside every one-way lane;
2. its skeleton (Zhang-Suen thinning, 8-connected), cut into branches between junctions and
   ends; spurs shorter than 4 R dropped;
3. *doors*, as key points of the skeleton: on a vector map the wall gaps `World.doors` takes
   for doors (two wall points more than the footprint's diameter and at most 6.4 R apart)
   where the free space opens out on both sides (`_wall_gaps`; the node at the gap's
   middle); on a grid the skeleton cells of least clearance within 8 R, at most 6.4 R wide,
   where the free space opens out on two sides (`door_cells`). Along each branch a stretch
   longer than 8 R where the free width stays at most 6.4 R is a *narrow passage*: nodes at
   its two mouths, R out in the open (or the branch's ends, if within 4 R);
4. each branch simplified to straight edges whose footprint stays clear (`FreeSpace.clear`)
   and which stay within 2 R of the branch;
5. each one-way lane a chain of nodes along its heading (directed edges), joined to the nodes
   around it by edges that enter it or leave it within 45 degrees of its heading;
6. parts of the graph that cannot reach each other joined by two-way straight edges where
   the footprint fits, so every location is reachable from every start where the free space
   allows it (the scenario checks report the rest).

Node names are ``n<k>``, k counting the nodes in order of position (y, then x, on the grid),
so the same map and scenario always give the same graph; every node's GeoJSON properties
carry its id (k) and, in ``metadata``, its kind (``junction``, ``end``, ``bend``, ``door``,
``passage``, ``lane``) and, for doors and passages, the free width.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rvspec.nav.model.route_graph import GraphSpec, Point

if TYPE_CHECKING:
    from rvspec.nav.model.scenario import MapSpec

MAX_CELLS = 800_000  # of the generation grid; a finer map is coarsened (conservatively)
SQRT_HALF = math.sqrt(0.5)


@dataclass
class FreeSpace:
    """Per-cell lower bounds on the distance to obstacles (`clearance`, (H, W), row 0 at the
    bottom): cell (i, j) has its centre at (x0 + (j + 0.5) res, y0 + (i + 0.5) res)."""

    x0: float
    y0: float
    res: float
    clearance: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.clearance.shape

    def centre(self, i, j):
        return self.x0 + (np.asarray(j) + 0.5) * self.res, self.y0 + (np.asarray(i) + 0.5) * self.res

    def cell(self, x, y):
        j = np.floor((np.asarray(x) - self.x0) / self.res).astype(int)
        i = np.floor((np.asarray(y) - self.y0) / self.res).astype(int)
        return i, j

    def at(self, x, y) -> np.ndarray:
        """A lower bound on the clearance at points (x, y): the cell's bound minus the
        distance from the point to its cell's centre (at most half the diagonal); -inf off
        the grid."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        i, j = self.cell(x, y)
        h, w = self.shape
        on = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        out = np.full(np.shape(x), -np.inf)
        cx, cy = self.centre(i[on], j[on])
        out[on] = self.clearance[i[on], j[on]] - np.hypot(x[on] - cx, y[on] - cy)
        return out

    def clear(self, a: Point, b: Point, width: float) -> bool:
        """Whether every point of the segment a-b is provably farther than `width` from every
        obstacle: samples at most half a cell apart, each point of the segment within a
        quarter cell of one, so a sample's bound minus a quarter cell bounds it."""
        length = math.dist(a, b)
        n = max(2, int(math.ceil(length / (0.5 * self.res))) + 1)
        t = np.linspace(0.0, 1.0, n)
        xs = a[0] + t * (b[0] - a[0])
        ys = a[1] + t * (b[1] - a[1])
        return bool((self.at(xs, ys) - 0.25 * self.res > width).all())


def free_space(map_spec: MapSpec, resolution: float) -> FreeSpace:
    """The conservative clearance grid of a map (see the module docstring)."""
    occupancy = getattr(map_spec, "occupancy", None)
    if occupancy is not None:
        return _occupancy_free_space(occupancy, resolution)
    return _vector_free_space(map_spec, resolution)


def _vector_free_space(map_spec: MapSpec, resolution: float) -> FreeSpace:
    from rvspec.nav.model.geometry import SegmentSet

    x0, y0, x1, y1 = map_spec.bounds
    w = int(math.ceil((x1 - x0) / resolution))
    h = int(math.ceil((y1 - y0) / resolution))
    segs = [(a[0], a[1], b[0], b[1]) for wall in map_spec.walls for a, b in zip(wall[:-1], wall[1:], strict=True)
            if a != b]
    # the bounds are obstacles too: nothing may leave the map
    segs += [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
    walls = SegmentSet(np.array(segs, dtype=float))
    cx = x0 + (np.arange(w) + 0.5) * resolution
    clearance = np.empty((h, w))
    for i in range(h):  # a row at a time: (cells, segments) temporaries stay small
        cy = np.full(w, y0 + (i + 0.5) * resolution)
        clearance[i] = walls.distance(cx, cy)
    cy = y0 + (np.arange(h) + 0.5) * resolution
    clearance[:, cx >= x1] = 0.0  # the last column and row may reach past the bounds
    clearance[cy >= y1, :] = 0.0
    return FreeSpace(x0, y0, resolution, clearance)


def _occupancy_free_space(occupancy, resolution: float) -> FreeSpace:
    """An occupancy grid (`occupied` (H, W), row 0 at the bottom, `resolution`, `origin`),
    coarsened by whole blocks (a coarse cell is occupied if any of its cells is) until it has
    at most MAX_CELLS cells and cells no finer than `resolution`; beyond the grid is occupied."""
    from scipy import ndimage

    occupied = np.asarray(occupancy.occupied, dtype=bool)
    res = float(occupancy.resolution)
    ox, oy = float(occupancy.origin[0]), float(occupancy.origin[1])
    k = 1
    while (res * k * 2 <= resolution * 1.0001) or (occupied.size / (k * k) > MAX_CELLS):
        k += 1
    if k > 1:
        h, w = occupied.shape
        hp, wp = -(-h // k) * k, -(-w // k) * k
        padded = np.ones((hp, wp), dtype=bool)  # beyond the image: occupied
        padded[:h, :w] = occupied
        occupied = padded.reshape(hp // k, k, wp // k, k).any(axis=(1, 3))
        res *= k
    framed = np.ones((occupied.shape[0] + 2, occupied.shape[1] + 2), dtype=bool)
    framed[1:-1, 1:-1] = occupied
    edt = ndimage.distance_transform_edt(~framed, sampling=res)[1:-1, 1:-1]
    clearance = np.where(occupied, 0.0, np.maximum(edt - res * SQRT_HALF, 0.0))
    return FreeSpace(ox, oy, res, clearance)


# --- skeleton ---------------------------------------------------------------------------

def thin(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning of a boolean image to 8-connected lines one cell wide."""
    img = np.pad(mask.astype(bool), 1)
    while True:
        changed = False
        for step in (0, 1):
            p = img
            n = [p[:-2, 1:-1], p[:-2, 2:], p[1:-1, 2:], p[2:, 2:], p[2:, 1:-1], p[2:, :-2], p[1:-1, :-2], p[:-2, :-2]]
            count = sum(v.astype(np.uint8) for v in n)
            trans = sum(((~n[k]) & n[(k + 1) % 8]).astype(np.uint8) for k in range(8))
            p2, p4, p6, p8 = n[0], n[2], n[4], n[6]
            if step == 0:
                cond = ~(p2 & p4 & p6) & ~(p4 & p6 & p8)
            else:
                cond = ~(p2 & p4 & p8) & ~(p2 & p6 & p8)
            remove = p[1:-1, 1:-1] & (count >= 2) & (count <= 6) & (trans == 1) & cond
            if remove.any():
                img[1:-1, 1:-1] &= ~remove
                changed = True
        if not changed:
            return img[1:-1, 1:-1]


_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def door_cells(skel: np.ndarray, clearance: np.ndarray, res: float, max_width: float,
               reach: float) -> set[tuple[int, int]]:
    """Skeleton cells at a door: the free width (twice the clearance) at most `max_width`,
    the least clearance of the skeleton within `reach` of it (ties to the first cell in row
    order), and the free space opening out on two sides within `reach`: the skeleton cells
    there, without those next to it, fall into two or more parts that each reach 1.4 times
    its clearance. A corridor (as narrow a step further on) is no door."""
    from scipy import ndimage
    from scipy.spatial import cKDTree

    ii, jj = np.nonzero(skel)
    if ii.size == 0:
        return set()
    cl = clearance[ii, jj]
    # the width the grid allows, at most: the cell's bound plus half a cell diagonal
    candidates = np.flatnonzero(2 * (cl + res * SQRT_HALF) <= max_width)
    tree = cKDTree(np.column_stack([ii, jj]))
    r = reach / res
    out = set()
    order = np.lexsort((jj, ii))
    rank = np.empty(ii.size, dtype=int)
    rank[order] = np.arange(ii.size)
    for c in candidates:
        ball = np.array(tree.query_ball_point((ii[c], jj[c]), r), dtype=int)
        least = cl[ball].min()
        if cl[c] > least or any(cl[o] == least and rank[o] < rank[c] for o in ball):
            continue
        di, dj = ii[ball] - ii[c], jj[ball] - jj[c]
        keep = np.maximum(np.abs(di), np.abs(dj)) > 1
        size = int(2 * math.ceil(r) + 3)
        patch = np.zeros((size, size), dtype=bool)
        off = size // 2
        patch[di[keep] + off, dj[keep] + off] = True
        value = np.zeros((size, size))
        value[di[keep] + off, dj[keep] + off] = cl[ball][keep]
        parts, count = ndimage.label(patch, structure=np.ones((3, 3)))
        if count < 2:
            continue
        tops = ndimage.maximum(value, parts, index=np.arange(1, count + 1))
        if int((np.asarray(tops) >= 1.4 * cl[c]).sum()) >= 2:
            out.add((int(ii[c]), int(jj[c])))
    return out


def skeleton_branches(skel: np.ndarray, extra_keys=()) -> tuple[list[list[tuple[int, int]]], list[list[tuple[int, int]]]]:
    """The skeleton cut into branches: (clusters of key cells, branches), a branch being the
    cell path between two key clusters (junctions of 3+ neighbours, ends of 1, and
    `extra_keys`), its first and last cells the key cells it starts and ends at. A loop with
    no key cell gets one."""
    cells = set(zip(*np.nonzero(skel), strict=True))

    def around(c):
        return [(c[0] + di, c[1] + dj) for di, dj in _NEIGHBOURS if (c[0] + di, c[1] + dj) in cells]

    degree = {c: len(around(c)) for c in cells}
    key = {c for c, d in degree.items() if d != 2} | set(extra_keys)
    # loops without any key cell: make their smallest cell one
    seen: set = set()
    for c in sorted(cells):
        if c in seen:
            continue
        comp, stack = [], [c]
        seen.add(c)
        while stack:
            u = stack.pop()
            comp.append(u)
            for v in around(u):
                if v not in seen:
                    seen.add(v)
                    stack.append(v)
        if not key.intersection(comp):
            key.add(min(comp))
    # key cells next to each other form one cluster
    cluster_of: dict = {}
    clusters: list[list] = []
    for c in sorted(key):
        if c in cluster_of:
            continue
        k = len(clusters)
        members, stack = [], [c]
        cluster_of[c] = k
        while stack:
            u = stack.pop()
            members.append(u)
            for v in around(u):
                if v in key and v not in cluster_of:
                    cluster_of[v] = k
                    stack.append(v)
        clusters.append(sorted(members))
    branches = []
    used: set = set()
    for members in clusters:
        for start in members:
            for first in around(start):
                if first in key:
                    continue
                if (start, first) in used:
                    continue
                path = [start, first]
                prev, cur = start, first
                while cur not in key:
                    nxt = [v for v in around(cur) if v != prev and v not in path[-3:]]
                    if not nxt:
                        break
                    # prefer a key cell (the branch ends there), else the 4-neighbour
                    nxt.sort(key=lambda v: (v not in key, abs(v[0] - cur[0]) + abs(v[1] - cur[1])))
                    prev, cur = cur, nxt[0]
                    path.append(cur)
                if cur not in key:
                    continue
                used.add((start, first))
                used.add((path[-1], path[-2]))
                branches.append(path)
    # key clusters joined directly (adjacent key cells of different clusters cannot happen:
    # they merged); branches between key cells that touch: a length-2 path
    return clusters, branches


# --- the roadmap ------------------------------------------------------------------------

@dataclass
class _Node:
    pos: Point
    kind: str
    width: float | None = None


class _Builder:
    def __init__(self, space: FreeSpace, footprint: float, radius: float, lanes):
        self.space = space
        self.footprint = footprint
        self.radius = radius
        self.lanes = lanes  # [(name, heading_deg, shapely geometry)]
        self.nodes: list[_Node] = []
        self.edges: set[tuple[int, int]] = set()

    def add(self, pos, kind, width=None) -> int:
        self.nodes.append(_Node((float(pos[0]), float(pos[1])), kind, width))
        return len(self.nodes) - 1

    def link(self, a: int, b: int, both: bool = True) -> None:
        if a != b:
            self.edges.add((a, b))
            if both:
                self.edges.add((b, a))

    def way_ok(self, a: Point, b: Point, lane_ok=None) -> bool:
        """The footprint clears every obstacle along a-b, and a-b touches no lane but
        `lane_ok` (a lane's name)."""
        if not self.space.clear(a, b, self.footprint):
            return False
        if not self.lanes:
            return True
        import shapely

        line = shapely.LineString([a, b])
        return not any(line.intersects(g) for name, _, g in self.lanes if name != lane_ok)


def generate_graph(map_spec: MapSpec, radius: float, margin: float, *, anchors=(),
                   resolution: float | None = None, space: FreeSpace | None = None) -> GraphSpec:
    """A route graph of the map's free space for robots of `radius` (the largest) and the
    planner's `margin` (see the module docstring). Locations are not in it yet (see
    `join_locations`). With `anchors` ((x, y, reach) triples: the robots' starts, the
    locations) only the parts of the free space within reach of one are mapped: the inside
    of a closed wall loop (a solid shelf) or the world outside a building is not."""
    import shapely

    footprint = radius + margin
    if space is None:
        res = resolution if resolution is not None else _resolution(map_spec, radius)
        space = free_space(map_spec, res)
    res = space.res
    lanes = []
    for name, ow in map_spec.oneway.items():
        geom = shapely.union_all([shapely.Polygon(p) for p in ow.polygons])
        lanes.append((name, ow.heading_deg, geom))
    b = _Builder(space, footprint, radius, lanes)
    h, w = space.shape
    cx, cy = space.centre(*np.meshgrid(np.arange(h), np.arange(w), indexing="ij"))
    config = space.clearance > footprint + res
    in_lane = np.zeros((h, w), dtype=bool)
    for _, _, geom in lanes:
        # cells within a cell of a lane are left to the lane's chain
        grown = geom.buffer(res)
        in_lane |= shapely.contains_xy(grown, cx, cy)
    if anchors:
        config = config & _reached_parts(config, space, anchors)
    skel = thin(config & ~in_lane)
    door_width = 6.4 * radius
    if map_spec.walls:
        # a vector map's doors are its wall gaps (as `World.doors` finds them): each put on
        # the roadmap's skeleton cell nearest its middle, within two cells
        gaps = _wall_gaps(map_spec, radius, footprint, space)
        doors = _on_skeleton(skel, [space.cell(x, y) for x, y in gaps])
    else:
        # a grid's: found on the skeleton of the whole free space, lanes included (a door may
        # open onto a lane), then put on the nearest cell of the roadmap's skeleton
        whole = thin(config) if lanes else skel
        doors = _on_skeleton(skel, sorted(door_cells(whole, space.clearance, res, door_width, 8 * radius)))
    clusters, branches = skeleton_branches(skel, doors)
    node_of_cluster = {}
    for k, members in enumerate(clusters):
        at_door = sorted(c for c in members if c in doors)
        if at_door:
            node_of_cluster[k] = (at_door[0], "door")
            continue
        # a cluster's node: its cell of most clearance
        best = max(members, key=lambda c: (space.clearance[c], -c[0], -c[1]))
        kind = "end" if len(members) == 1 and _degree(skel, members[0]) <= 1 else "junction"
        node_of_cluster[k] = (best, kind)
    cluster_index = {c: k for k, members in enumerate(clusters) for c in members}
    snap = _door_snapper(map_spec, radius)
    spur = 4.0 * radius
    # drop short spurs (a branch to an end), once: corners of rooms give many
    degree_of = {k: 0 for k in range(len(clusters))}
    for path in branches:
        degree_of[cluster_index[path[0]]] += 1
        degree_of[cluster_index[path[-1]]] += 1
    kept = []
    for path in branches:
        ka, kb = cluster_index[path[0]], cluster_index[path[-1]]
        length = len(path) * res
        ends = [k for k in (ka, kb) if degree_of[k] == 1]
        at_door = any(node_of_cluster[k][1] == "door" for k in (ka, kb))
        # a spur from a door is kept: it is the way on from the door (into a lane's notch)
        if ends and length < spur and len(ends) != 2 and not at_door:
            continue
        kept.append(path)
    cluster_node: dict[int, int] = {}

    def node_for(k: int) -> int:
        if k not in cluster_node:
            cell, kind = node_of_cluster[k]
            pos, width = space.centre(*cell), None
            if kind == "door":
                pos, width = snap(pos)
                if width is None:
                    width = 2 * (float(space.clearance[cell]) + res * SQRT_HALF)
            cluster_node[k] = b.add(pos, kind, width)
        return cluster_node[k]
    for path in kept:
        ka, kb = cluster_index[path[0]], cluster_index[path[-1]]
        if ka == kb and len(path) < 8:
            continue
        cells = np.array(path)
        clear = space.clearance[cells[:, 0], cells[:, 1]]
        width = 2 * (clear + res * SQRT_HALF)  # the free width the grid allows here, at most
        narrow = width <= door_width
        # fixed points along the branch: its ends, then door points and passage mouths
        n = len(path)
        fixed: list[tuple[int, int]] = [(0, node_for(ka))]
        out = int(math.ceil(radius / res))  # a passage's mouth: R out in the open
        k = 0
        while k < n:
            if not narrow[k] or k == 0 or k == n - 1:
                k += 1
                continue
            start = k
            while k < n and narrow[k]:
                k += 1
            stop = k  # narrow over [start, stop)
            if stop >= n:
                break
            if (stop - start) * res <= 8 * radius:
                continue  # a door's narrow stretch (its node is a key cell, door_cells)
            # A passage: its mouths R beyond its ends, or the branch's ends if those are
            # within 4 R of its ends (a junction in a small square then joins the passages
            # that meet there into one run of narrow edges, claimed together)
            least = float(width[start:stop].min())
            enter, leave = start - out, stop - 1 + out
            if start - fixed[-1][0] > 4 * out and enter > 0:
                fixed.append((enter, b.add(space.centre(*path[enter]), "passage", least)))
            if n - stop > 4 * out:
                fixed.append((leave, b.add(space.centre(*path[leave]), "passage", least)))
                k = leave + 1
            else:
                break
        fixed.append((n - 1, node_for(kb)))
        for (i0, a), (i1, c) in zip(fixed, fixed[1:], strict=False):
            _simplify(b, path, i0, i1, a, c, space)
    _lanes(b, lanes, space, config, cx, cy)
    _drop_dead_lane_ends(b)
    _join_parts(b)
    return _to_graph(b, map_spec)


def _reached_parts(config: np.ndarray, space: FreeSpace, anchors) -> np.ndarray:
    """The 8-connected parts of `config` with a cell within reach of an anchor."""
    from scipy import ndimage

    parts, _ = ndimage.label(config, structure=np.ones((3, 3)))
    keep: set[int] = set()
    h, w = config.shape
    for x, y, reach in anchors:
        reach = max(reach, 2 * space.res)
        (i0, j0), (i1, j1) = space.cell(x - reach, y - reach), space.cell(x + reach, y + reach)
        i0, j0, i1, j1 = max(int(i0), 0), max(int(j0), 0), min(int(i1), h - 1), min(int(j1), w - 1)
        if i0 > i1 or j0 > j1:
            continue
        ii, jj = np.mgrid[i0:i1 + 1, j0:j1 + 1]
        cx, cy = space.centre(ii, jj)
        near = (cx - x) ** 2 + (cy - y) ** 2 <= reach * reach
        keep.update(int(v) for v in np.unique(parts[i0:i1 + 1, j0:j1 + 1][near]) if v)
    return np.isin(parts, sorted(keep))


def _resolution(map_spec: MapSpec, radius: float) -> float:
    x0, y0, x1, y1 = map_spec.bounds
    res = radius / 5
    while (x1 - x0) * (y1 - y0) / (res * res) > MAX_CELLS:
        res *= 1.25
    occupancy = getattr(map_spec, "occupancy", None)
    if occupancy is not None:
        res = max(res, float(occupancy.resolution))
    return res


def _degree(skel, c) -> int:
    h, w = skel.shape
    return sum(1 for di, dj in _NEIGHBOURS if 0 <= c[0] + di < h and 0 <= c[1] + dj < w and skel[c[0] + di, c[1] + dj])


def _on_skeleton(skel: np.ndarray, cells) -> set[tuple[int, int]]:
    """Each cell moved to the nearest skeleton cell within two cells (dropped if none)."""
    from scipy.spatial import cKDTree

    on = np.column_stack(np.nonzero(skel))
    out: set[tuple[int, int]] = set()
    if not len(on):
        return out
    tree = cKDTree(on)
    for c in cells:
        d, k = tree.query((int(c[0]), int(c[1])))
        if d <= 2.0:
            out.add((int(on[k][0]), int(on[k][1])))
    return out


def _wall_gaps(map_spec: MapSpec, radius: float, footprint: float, space: FreeSpace) -> list[Point]:
    """The middles of the wall gaps that are doors: two wall points farther apart than the
    footprint's diameter and at most 6.4 R, the gap's middle on no wall, and the free space
    opening out on both sides: a step of the width plus R out along the gap's normal, each
    way, the clearance is at least 0.75 times the width (a free width of 1.5 times the
    door's; the end of a corridor opens on one side only, and is no door)."""
    import shapely

    walls = shapely.MultiLineString([list(w) for w in map_spec.walls])
    ends = sorted({p for wall in map_spec.walls for p in wall})
    out = []
    for i, p in enumerate(ends):
        for q in ends[i + 1:]:
            width = math.dist(p, q)
            if not 2 * footprint < width <= 6.4 * radius:
                continue
            middle = ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2)
            if walls.distance(shapely.Point(middle)) < 1e-9 * width:
                continue
            nx, ny = (q[1] - p[1]) / width, -(q[0] - p[0]) / width
            step = width + radius
            beyond = space.at(np.array([middle[0] + step * nx, middle[0] - step * nx]),
                              np.array([middle[1] + step * ny, middle[1] - step * ny]))
            if (beyond >= 0.75 * width).all():
                out.append(middle)
    return out


def _door_snapper(map_spec: MapSpec, radius: float):
    """For vector maps: a door point moved onto the middle of the gap between two wall ends
    it lies in (the gap `World.doors` will find), with the gap's width; else as it is."""
    import shapely

    ends = sorted({p for wall in map_spec.walls for p in wall}) if map_spec.walls else []
    walls = shapely.MultiLineString([list(w) for w in map_spec.walls]) if map_spec.walls else None

    def snap(pos):
        if walls is None:
            return pos, None
        best = None
        near = [p for p in ends if math.dist(p, pos) <= 3.3 * radius]
        for i, p in enumerate(near):
            for q in near[i + 1:]:
                width = math.dist(p, q)
                if not 2 * radius < width <= 6.4 * radius:
                    continue
                gap = shapely.LineString([p, q])
                if gap.distance(shapely.Point(pos)) > 0.3 * width:
                    continue
                if walls.distance(gap.interpolate(0.5, normalized=True)) < 1e-9 * width:
                    continue
                if best is None or width < best[0]:
                    best = (width, p, q)
        if best is None:
            return pos, None
        width, p, q = best
        return ((p[0] + q[0]) / 2, (p[1] + q[1]) / 2), width

    return snap


def _simplify(b: _Builder, path, i0: int, i1: int, a: int, c: int, space: FreeSpace) -> None:
    """Straight edges from node a (at path[i0]) to node c (at path[i1]) along the branch:
    one edge if its footprint is clear and it keeps within 2 R of the cells between, else
    split at the farthest cell (a bend node)."""
    pa, pc = b.nodes[a].pos, b.nodes[c].pos
    if i1 - i0 <= 1 or _fits(b, path, i0, i1, pa, pc, space):
        if b.way_ok(pa, pc):
            b.link(a, c)
            return
        if i1 - i0 <= 1:
            return
    cells = np.array(path[i0 + 1:i1])
    xs, ys = space.centre(cells[:, 0], cells[:, 1])
    dx, dy = pc[0] - pa[0], pc[1] - pa[1]
    length = math.hypot(dx, dy) or 1.0
    off = np.abs((xs - pa[0]) * dy - (ys - pa[1]) * dx) / length
    m = i0 + 1 + int(np.argmax(off)) if off.max() > 0.5 * space.res else (i0 + i1) // 2
    mid = b.add(space.centre(*path[m]), "bend")
    _simplify(b, path, i0, m, a, mid, space)
    _simplify(b, path, m, i1, mid, c, space)


def _fits(b: _Builder, path, i0, i1, pa, pc, space) -> bool:
    cells = np.array(path[i0:i1 + 1])
    xs, ys = space.centre(cells[:, 0], cells[:, 1])
    dx, dy = pc[0] - pa[0], pc[1] - pa[1]
    length = math.hypot(dx, dy)
    if length == 0:
        return True
    off = np.abs((xs - pa[0]) * dy - (ys - pa[1]) * dx) / length
    return bool(off.max() <= 2 * b.radius)


def _lanes(b: _Builder, lanes, space: FreeSpace, config, cx, cy) -> None:
    """Each lane's pieces as chains of nodes along its heading, joined to the nodes around."""
    import shapely

    outside = list(range(len(b.nodes)))
    for name, heading, geom in lanes:
        h = math.radians(heading)
        ux, uy = math.sin(h), math.cos(h)  # compass heading: 0 north (+y), 90 east (+x)
        pieces = list(geom.geoms) if hasattr(geom, "geoms") else [geom]
        for piece in pieces:
            inside = shapely.contains_xy(piece, cx, cy) & config
            if not inside.any():
                continue
            px, py = cx[inside], cy[inside]
            u = px * ux + py * uy
            v = -px * uy + py * ux
            lo, hi = float(u.min()), float(u.max())
            spacing = 4.0 * b.radius
            count = max(2, int(round((hi - lo) / spacing)) + 1)
            chain = []
            for s in np.linspace(lo + 0.5 * b.space.res, hi - 0.5 * b.space.res, count):
                sel = np.abs(u - s) <= 0.75 * b.space.res
                if not sel.any():
                    continue
                vm = float(np.median(v[sel]))
                k = int(np.argmin(np.abs(v[sel] - vm)))
                pos = (float(px[sel][k]), float(py[sel][k]))
                chain.append(b.add(pos, "lane"))
            for a, c in zip(chain, chain[1:], strict=False):
                if b.way_ok(b.nodes[a].pos, b.nodes[c].pos, name):
                    b.link(a, c, both=False)
            if not chain:
                continue
            # edges entering and leaving the piece: within 45 degrees of its heading
            for n in outside:
                p = b.nodes[n].pos
                best_in = best_out = None
                for m in chain:
                    q = b.nodes[m].pos
                    d = math.dist(p, q)
                    if d == 0 or d > 12 * b.radius:
                        continue
                    cos_in = ((q[0] - p[0]) * ux + (q[1] - p[1]) * uy) / d
                    if cos_in >= SQRT_HALF and (best_in is None or d < best_in[0]) and b.way_ok(p, q, name):
                        best_in = (d, m)
                    if -cos_in >= SQRT_HALF and (best_out is None or d < best_out[0]) and b.way_ok(q, p, name):
                        best_out = (d, m)
                if best_in is not None:
                    b.link(n, best_in[1], both=False)
                if best_out is not None:
                    b.link(best_out[1], n, both=False)


def _drop_dead_lane_ends(b: _Builder) -> None:
    """Lane nodes no edge leads into or none leads out of (a chain's end in a lane's tapered
    corner, out of reach at 45 degrees) go, until none is left: a route can only pass through
    a node it can both get to and leave."""
    while True:
        ins = {c for _, c in b.edges}
        outs = {a for a, _ in b.edges}
        dead = {n for n in ins | outs if b.nodes[n].kind == "lane" and (n not in ins or n not in outs)}
        if not dead:
            return
        b.edges = {e for e in b.edges if e[0] not in dead and e[1] not in dead}


def _join_parts(b: _Builder) -> None:
    """Join strongly connected parts that cannot reach each other: a two-way straight edge
    between the nearest pair of nodes of two parts whose footprint is clear, off the lanes."""
    import networkx as nx

    g = nx.DiGraph()
    g.add_nodes_from(range(len(b.nodes)))
    g.add_edges_from(b.edges)
    for _ in range(len(b.nodes)):
        parts = sorted((sorted(p) for p in nx.strongly_connected_components(g)), key=lambda p: p[0])
        if len(parts) <= 1:
            return
        best = None
        for other in parts[1:]:
            for a in parts[0]:
                for c in other:
                    d = math.dist(b.nodes[a].pos, b.nodes[c].pos)
                    if (best is None or d < best[0]) and b.way_ok(b.nodes[a].pos, b.nodes[c].pos):
                        best = (d, a, c)
        if best is None:
            return
        _, a, c = best
        b.link(a, c)
        g.add_edge(a, c)
        g.add_edge(c, a)


def _to_graph(b: _Builder, map_spec: MapSpec) -> GraphSpec:
    # drop nodes without edges, then name by position (y, then x) and renumber
    used = sorted({n for e in b.edges for n in e})
    order = sorted(used, key=lambda n: (round(b.nodes[n].pos[1], 9), round(b.nodes[n].pos[0], 9), n))
    ids = {n: k + 1 for k, n in enumerate(order)}
    names = {n: f"n{ids[n]}" for n in order}
    nodes = {names[n]: b.nodes[n].pos for n in order}
    props = {}
    for n in order:
        meta = {"kind": b.nodes[n].kind}
        if b.nodes[n].width is not None:
            meta["width"] = round(float(b.nodes[n].width), 6)
        props[names[n]] = {"id": ids[n], "frame": "map", "metadata": meta}
    edges = sorted(b.edges, key=lambda e: (ids[e[0]], ids[e[1]]))
    first_edge = len(order) + 1
    edge_props = {(names[a], names[c]): {"id": first_edge + k, "startid": ids[a], "endid": ids[c]}
                  for k, (a, c) in enumerate(edges)}
    return GraphSpec(nodes, tuple((names[a], names[c]) for a, c in edges), node_properties=props,
                     edge_properties=edge_props, origin="generated")


# --- locations ----------------------------------------------------------------------------

def way_checker(map_spec: MapSpec, width: float):
    """`(a, b, width) -> bool`: whether the straight way a-b keeps `width` (0: only the line
    itself) clear of obstacles: exactly against the walls of a vector map, by `FreeSpace` on
    an occupancy grid."""
    import shapely

    if getattr(map_spec, "occupancy", None) is None:
        walls = shapely.MultiLineString([list(w) for w in map_spec.walls])

        def clear(a, b, width=width):
            return shapely.LineString([a, b]).distance(walls) > width

        return clear
    space = []

    def clear_grid(a, b, width=width):
        if not space:
            space.append(free_space(map_spec, float(map_spec.occupancy.resolution)))
        return space[0].clear(a, b, width)

    return clear_grid


def join_locations(graph: GraphSpec, map_spec: MapSpec, way_clear) -> GraphSpec:
    """The graph with every map location as a node of its own name (at its centre), linked
    both ways to the graph nodes inside its disc, or else to the nearest node whose straight
    way `way_clear(a, b)` finds clear for the footprint (else the nearest in sight, else the
    nearest of all). A location already a node stays as it is."""
    nodes = dict(graph.nodes)
    edges = list(graph.edges)
    have = set(edges)
    base = [n for n in graph.nodes if n not in map_spec.locations]
    for name, loc in map_spec.locations.items():
        if name in nodes:
            continue
        nodes[name] = loc.center
        inside = [n for n in base if math.dist(graph.nodes[n], loc.center) <= loc.radius]
        if not inside:
            ranked = sorted(base, key=lambda n: (math.dist(graph.nodes[n], loc.center), n))
            wide = next((n for n in ranked if way_clear(loc.center, graph.nodes[n])), None)
            sight = wide or next((n for n in ranked if way_clear(loc.center, graph.nodes[n], 0.0)), None)
            inside = [sight or ranked[0]]
        for n in inside:
            for e in ((name, n), (n, name)):
                if e not in have:
                    have.add(e)
                    edges.append(e)
    return dataclasses.replace(graph, nodes=nodes, edges=tuple(edges))
