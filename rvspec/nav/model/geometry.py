"""Plane geometry on numpy arrays: point-in-polygon over edge arrays and point-to-segment
distances, the vectorised primitives the map and the scenario checks share."""

from __future__ import annotations

import math

import numpy as np
import shapely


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
        px = px[None, idx]
        py = py[None, idx]
    else:
        idx = None
        px = px[None, :]
        py = py[None, :]
    # (edges, points): the parity runs over the outer axis, one elementwise pass per edge
    x1, y1, y2 = edges[:, 0:1], edges[:, 1:2], edges[:, 3:4]
    slope = (_edge_slopes(edges) if slopes is None else slopes)[:, None]
    crossings = ((y1 > py) != (y2 > py)) & (px < x1 + (py - y1) * slope)
    inside = np.bitwise_xor.reduce(crossings, axis=0)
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
        if not hasattr(self, "_packed"):
            # the per-segment arrays side by side, so that a subset is one gather
            self._packed = np.hstack([self.segments, np.column_stack([self.ax, self.ay, self.dx, self.dy,
                                                                      self.inv_length2])])
        packed = self._packed[index]
        part = SegmentSet.__new__(SegmentSet)
        part._packed = packed
        part.segments = packed[:, :4]
        part.ax, part.ay, part.dx, part.dy, part.inv_length2 = packed[:, 4:].T
        return part

    # up to this many segments, one point's distance is a Python loop (a numpy call costs
    # more than a float operation on a few dozen elements)
    SCALAR_LIMIT = 256

    def distance_to(self, x: float, y: float) -> float:
        """`distance` of one point: the same float operations, in the same order (numpy's
        maximum and minimum keep the first operand on ties, as here), so the same number."""
        if len(self) > self.SCALAR_LIMIT:
            return float(self.distance(np.array([float(x)]), np.array([float(y)]))[0])
        rows = getattr(self, "_rows", None)
        if rows is None:
            rows = self._rows = list(zip(*(a.tolist() for a in (self.ax, self.ay, self.dx, self.dy,
                                                                 self.inv_length2)), strict=True))
        best = math.inf
        for ax, ay, dx, dy, inv in rows:
            rx = x - ax
            ry = y - ay
            t = (rx * dx + ry * dy) * inv
            t = t if t >= 0.0 else 0.0
            t = t if t <= 1.0 else 1.0
            ex = rx - t * dx
            ey = ry - t * dy
            d2 = ex * ex + ey * ey
            if d2 < best:
                best = d2
        return math.sqrt(best)

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance from each point to the nearest segment (inf when there are none)."""
        if len(self) == 0:
            return np.full(np.shape(x), np.inf)
        shape = np.shape(x)
        # (segments, points): the minimum runs over the outer axis, one elementwise pass per
        # segment (a reduction over a short inner axis costs a call per point); the minimum
        # is exact, so the order does not change it
        px = np.ravel(np.asarray(x, dtype=float))[None, :]
        py = np.ravel(np.asarray(y, dtype=float))[None, :]
        rx = px - self.ax[:, None]
        ry = py - self.ay[:, None]
        dx, dy = self.dx[:, None], self.dy[:, None]
        t = np.minimum(np.maximum((rx * dx + ry * dy) * self.inv_length2[:, None], 0.0), 1.0)
        ex = rx - t * dx
        ey = ry - t * dy
        return np.sqrt(np.minimum.reduce(ex * ex + ey * ey, axis=0)).reshape(shape)
