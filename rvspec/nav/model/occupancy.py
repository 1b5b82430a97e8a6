"""Occupancy-grid maps in the Nav2 map_server format: a YAML file naming a PGM or PNG image.

`load_occupancy(yaml_path)` reads a map the way Nav2's map_server (``map_io.cpp``) does:

- keys ``image`` (relative to the YAML file's directory, or absolute), ``resolution``
  (map units per cell), ``origin`` ``[x, y, yaw]`` (the lower left cell's corner), ``negate``
  (0/1 or a boolean), ``occupied_thresh``, ``free_thresh`` and ``mode`` (``trinary``, the
  default, ``scale`` or ``raw``); other keys are ignored, as map_server ignores them;
- a pixel's shade is the mean of its red, green and blue channels over the channel maximum
  (a grey pixel: its value over the PGM's maxval), with the alpha channel averaged in too in
  trinary mode; ``occ = shade`` if ``negate`` else ``1 - shade``;
- trinary: occupied (100) if ``occ > occupied_thresh``, free (0) if ``occ < free_thresh``,
  else unknown (-1); scale: the same but a pixel not fully opaque is unknown and one between
  the thresholds gets ``rint(100 (occ - free) / (occupied - free))``; raw: the value
  ``round(255 shade)`` if it is 0..100, else unknown;
- image row 0 is the top of the map (largest y).

Stricter than map_server, so that a bad map is never read as a wrong one: the thresholds
must satisfy 0 <= free_thresh < occupied_thresh <= 1, a rotated map (``yaw`` != 0) is refused
(rotate the image instead), a map without a free cell is refused, and so is an image of more
than `MAX_CELLS` cells (before its pixels are read).

A cell counts as occupied unless its value is 0 (free): unknown cells (-1) are occupied unless
``unknown="free"`` is asked for, and the intermediate values of the scale and raw modes
(1..99, "maybe occupied") always are.

Every problem is an `OccupancyError` naming the file and the key (YAML) or the byte offset
(image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rvspec.nav.model.safe_yaml import YamlInputError, decode, load_yaml

__all__ = ["MAX_CELLS", "MODES", "OccupancyError", "OccupancyMap", "load_occupancy", "read_image"]

# the largest image read (width x height): 16 M cells, 4000 x 4000; a grid this size costs a
# few hundred MB in the distance transform and the map index
MAX_CELLS = 16_000_000
MODES = ("trinary", "scale", "raw")
UNKNOWN_POLICIES = ("occupied", "free")
HEADER_BYTES = 65536  # a PGM header (with its comments) must end within this many bytes

FREE, OCCUPIED, UNKNOWN = 0, 100, -1


class OccupancyError(Exception):
    """A map YAML or its image is missing, unreadable or not a valid map."""


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """An occupancy grid in world coordinates.

    Row i of `values` and `occupied` covers y in [oy + i res, oy + (i + 1) res) (row 0 at the
    BOTTOM, unlike the image), column j x in [ox + j res, ox + (j + 1) res).
    """

    path: Path  # the map's YAML file
    image: Path
    resolution: float
    origin: tuple[float, float]
    values: np.ndarray  # (H, W) int8: 0 free, 100 occupied, -1 unknown, 1..99 scale/raw
    occupied: np.ndarray  # (H, W) bool
    mode: str = "trinary"
    negate: bool = False
    occupied_thresh: float = 0.65
    free_thresh: float = 0.25
    unknown: str = "occupied"
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the grid's area."""
        h, w = self.occupied.shape
        ox, oy = self.origin
        return (ox, oy, ox + w * self.resolution, oy + h * self.resolution)

    def cell_of(self, x: float, y: float) -> tuple[int, int] | None:
        """(row, column) of the cell containing (x, y), None off the grid."""
        i = math.floor((y - self.origin[1]) / self.resolution)
        j = math.floor((x - self.origin[0]) / self.resolution)
        h, w = self.occupied.shape
        return (i, j) if 0 <= i < h and 0 <= j < w else None


def _fail(file: str, where: str, message: str) -> OccupancyError:
    return OccupancyError(f"{file}: {where}: {message}" if where else f"{file}: {message}")


def _number(value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def load_occupancy(yaml_path: str | Path, unknown: str = "occupied") -> OccupancyMap:
    """Read a Nav2 map (YAML and image); `unknown` ("occupied" or "free") says what the
    unknown cells are. Raises `OccupancyError`."""
    path = Path(yaml_path)
    file = str(path)
    if unknown not in UNKNOWN_POLICIES:
        raise _fail(file, "unknown", f"expected one of {', '.join(UNKNOWN_POLICIES)}, got {_show(unknown)}")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise _fail(file, "", f"cannot read: {exc.strerror or exc}") from None
    import yaml

    try:
        doc = load_yaml(decode(raw))
    except YamlInputError as exc:
        at = f"line {exc.line}, column {exc.column}: " if exc.line is not None else ""
        raise _fail(file, exc.path, f"{at}{exc.message}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise _fail(file, "", f"invalid YAML{at}: {getattr(exc, 'problem', None) or exc}") from None
    if not isinstance(doc, dict):
        raise _fail(file, "", f"expected a mapping of map keys, got {_show(doc)}")
    for key in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"):
        if key not in doc:
            raise _fail(file, key, "missing (a Nav2 map names image, resolution, origin, negate, "
                        "occupied_thresh and free_thresh)")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise _fail(file, "image", f"expected a non-empty file name, got {_show(image)}")
    if len(image) > 4096 or "\0" in image:  # PATH_MAX; the name is echoed in later messages
        raise _fail(file, "image", f"not a file name: {_show(image)} ({len(image)} characters)")
    res = doc["resolution"]
    if not _number(res) or res <= 0:
        raise _fail(file, "resolution", f"expected a number > 0, got {_show(res)}")
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3 or not all(_number(v) for v in origin):
        raise _fail(file, "origin", f"expected [x, y, yaw], got {_show(origin)}")
    if origin[2] != 0:
        raise _fail(file, "origin[2]", f"a rotated map (yaw {origin[2]:g} rad) is not supported: "
                    "rotate the image and set yaw to 0")
    negate = doc["negate"]
    if isinstance(negate, bool):
        negate = bool(negate)
    elif isinstance(negate, int):
        negate = negate != 0  # map_server reads it as an int and tests it for non-zero
    else:
        raise _fail(file, "negate", f"expected 0, 1, true or false, got {_show(negate)}")
    thresholds = {}
    for key in ("occupied_thresh", "free_thresh"):
        v = doc[key]
        if not _number(v) or not 0 <= v <= 1:
            raise _fail(file, key, f"expected a number in [0, 1], got {_show(v)}")
        thresholds[key] = float(v)
    if not thresholds["free_thresh"] < thresholds["occupied_thresh"]:
        raise _fail(file, "free_thresh", f"{thresholds['free_thresh']:g} must be below occupied_thresh "
                    f"({thresholds['occupied_thresh']:g})")
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise _fail(file, "mode", f"expected one of {', '.join(MODES)}, got {_show(mode)}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    shade, alpha = read_image(image_path)
    values = cell_values(shade, alpha, mode, negate, thresholds["occupied_thresh"], thresholds["free_thresh"])
    values = np.ascontiguousarray(values[::-1])  # row 0 at the bottom
    occupied = values != FREE
    if unknown == "free":
        occupied &= values != UNKNOWN
    if occupied.all():
        raise _fail(file, "", f"no free cell in {image_path} ({values.shape[1]} x {values.shape[0]}, mode "
                    f"{mode}, negate {int(negate)}): nowhere a robot can be")
    return OccupancyMap(
        path=path, image=image_path, resolution=float(res), origin=(float(origin[0]), float(origin[1])),
        values=values, occupied=occupied, mode=mode, negate=negate,
        occupied_thresh=thresholds["occupied_thresh"], free_thresh=thresholds["free_thresh"], unknown=unknown,
    )


def cell_values(shade: np.ndarray, alpha: np.ndarray | None, mode: str, negate: bool, occupied_thresh: float,
                free_thresh: float) -> np.ndarray:
    """map_server's cell values (int8: 0 free, 100 occupied, -1 unknown, or 1..99) from the
    pixels' shades (the mean of red, green and blue over the channel maximum, 0..1) and
    alpha (0..1, None: the image has no alpha channel)."""
    if mode == "trinary" and alpha is not None:
        # map_server averages alpha in with the colour channels in trinary mode
        shade = (3.0 * shade + alpha) / 4.0
    occ = shade if negate else 1.0 - shade
    out = np.full(shade.shape, UNKNOWN, dtype=np.int8)
    if mode == "raw":
        percent = np.floor(shade * 255 + 0.5)  # std::round of a non-negative number
        ok = (percent >= FREE) & (percent <= OCCUPIED)
        out[ok] = percent[ok].astype(np.int8)
        return out
    occupied = occupied_thresh < occ
    free = ~occupied & (occ < free_thresh)
    out[occupied] = OCCUPIED
    out[free] = FREE
    if mode == "scale":
        between = ~occupied & ~free
        out[between] = np.rint((occ[between] - free_thresh) / (occupied_thresh - free_thresh) * 100.0).astype(np.int8)
        if alpha is not None:
            out[alpha != 1.0] = UNKNOWN
    return out


def read_image(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(shade, alpha) of an image's pixels, (H, W) with row 0 the image's top: shade the mean
    of red, green and blue over the channel maximum (a grey pixel: its value over maxval),
    alpha in [0, 1] or None when the image has no alpha channel. PGM (P2, P5; 8 and 16 bit)
    is read here; PNG and other formats through pillow."""
    file = str(path)
    try:
        with open(path, "rb") as f:
            head = f.read(2)
    except OSError as exc:
        raise _fail(file, "", f"cannot read the map image: {exc.strerror or exc}") from None
    if head in (b"P2", b"P5"):
        gray, maxval = read_pgm(path)
        return gray / float(maxval), None
    if head[:1] == b"P" and head[1:2].isdigit():
        raise _fail(file, "byte 0", f"a Netpbm image of type {head.decode('latin-1')}: only greyscale "
                    "PGM (P2, P5) is read; save the map as P5 or PNG")
    return _read_with_pillow(path)


def read_pgm(path: Path) -> tuple[np.ndarray, int]:
    """The pixel values (H, W) of a P2 or P5 PGM file and its maxval."""
    file = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read(HEADER_BYTES)  # the header, read before any size is trusted
            size = path.stat().st_size
    except OSError as exc:
        raise _fail(file, "", f"cannot read the map image: {exc.strerror or exc}") from None
    kind = data[:2]
    pos = 2
    fields = []
    while len(fields) < 3:
        # whitespace and comments (from '#' to the end of the line) between the header fields
        start = pos
        while pos < len(data) and (data[pos] in b" \t\r\n\v\f" or data[pos] == 35):
            if data[pos] == 35:
                end = data.find(b"\n", pos)
                pos = len(data) if end < 0 else end
            pos += 1
        if pos == start:
            raise _fail(file, f"byte {pos}", "expected whitespace between PGM header fields")
        begin = pos
        while pos < len(data) and 48 <= data[pos] <= 57:
            pos += 1
        name = ("width", "height", "maxval")[len(fields)]
        if pos == len(data) and len(data) == HEADER_BYTES:
            raise _fail(file, f"byte {begin}", f"PGM header longer than {HEADER_BYTES} bytes")
        if pos == begin:
            got = data[begin:begin + 10].decode("latin-1") if begin < len(data) else "the end of the file"
            raise _fail(file, f"byte {begin}", f"PGM header: expected the {name} (a decimal number), got {got!r}")
        if pos - begin > 9:
            raise _fail(file, f"byte {begin}", f"PGM header: {name} of {pos - begin} digits")
        fields.append((int(data[begin:pos]), begin))
    (width, w_at), (height, h_at), (maxval, m_at) = fields
    if width == 0 or height == 0:
        raise _fail(file, f"byte {w_at if width == 0 else h_at}", f"PGM header: an image of {width} x {height} pixels")
    if width * height > MAX_CELLS:
        raise _fail(file, f"byte {w_at}", f"PGM header: {width} x {height} pixels, more than {MAX_CELLS} "
                    "cells: crop or coarsen the map")
    if not 0 < maxval < 65536:
        raise _fail(file, f"byte {m_at}", f"PGM header: maxval {maxval} (must be 1..65535)")
    if pos >= len(data) or data[pos] not in b" \t\r\n\v\f":
        raise _fail(file, f"byte {pos}", "PGM header: expected one whitespace character after maxval")
    pos += 1
    n = width * height
    # the raster: a P5 one has a known size; a P2 one at most 12 bytes a value (5 digits and
    # whitespace, with room for long lines)
    want = pos + n * (1 if maxval < 256 else 2) if kind == b"P5" else pos + 12 * n + HEADER_BYTES
    if len(data) < min(size, want):
        try:
            with open(path, "rb") as f:
                data = f.read(want)
        except OSError as exc:
            raise _fail(file, "", f"cannot read the map image: {exc.strerror or exc}") from None
    if kind == b"P5":
        depth = 1 if maxval < 256 else 2
        need = n * depth
        if len(data) - pos < need:
            raise _fail(file, f"byte {len(data)}", f"truncated: {width} x {height} pixels of {depth} byte(s) "
                        f"need {need} bytes after the header (byte {pos}), the file has {len(data) - pos}")
        raster = np.frombuffer(data, dtype=np.uint8 if depth == 1 else ">u2", count=n, offset=pos)
        values = raster.astype(np.uint16).reshape(height, width)
    else:
        values = _ascii_raster(file, data, pos, n).reshape(height, width)
    big = values > maxval
    if big.any():
        k = int(np.flatnonzero(big.ravel())[0])
        at = f"byte {pos + k * (1 if maxval < 256 else 2)}" if kind == b"P5" else f"pixel {k}"
        raise _fail(file, at, f"pixel value {int(values.ravel()[k])} above maxval {maxval}")
    return values, maxval


def _ascii_raster(file: str, data: bytes, pos: int, n: int) -> np.ndarray:
    """The n decimal pixel values of a P2 raster starting at byte pos."""
    body = data[pos:]
    tokens = body.split()
    if len(tokens) < n:
        raise _fail(file, f"byte {len(data)}", f"truncated: {n} pixel values expected after byte {pos}, "
                    f"found {len(tokens)}")
    try:
        return np.array(tokens[:n], dtype=np.int64).astype(np.uint32)
    except ValueError:
        for k, t in enumerate(tokens[:n]):
            if not t.isdigit():
                at = pos + _token_offset(body, k)
                raise _fail(file, f"byte {at}", f"pixel {k}: expected a decimal number, got "
                            f"{t[:10].decode('latin-1')!r}") from None
        raise


def _token_offset(body: bytes, k: int) -> int:
    """Offset in body of its k-th whitespace-separated token."""
    import re

    for i, m in enumerate(re.finditer(rb"\S+", body)):
        if i == k:
            return m.start()
    return len(body)


def _read_with_pillow(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    file = str(path)
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - pillow comes with matplotlib
        raise _fail(file, "", "reading a PNG map needs pillow (pip install pillow)") from None
    import warnings

    try:
        with warnings.catch_warnings():
            # the size is checked below, against MAX_CELLS, before any pixel is read
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(path)
    except Image.DecompressionBombError as exc:
        raise _fail(file, "", f"more than {MAX_CELLS} cells: crop or coarsen the map ({exc})") from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise _fail(file, "byte 0", f"not an image rvspec can read (PGM P2/P5 or PNG): {exc}") from None
    with img:
        width, height = img.size
        if width * height > MAX_CELLS:
            raise _fail(file, "", f"{width} x {height} pixels, more than {MAX_CELLS} cells: crop or coarsen "
                        "the map")
        try:
            img.load()
        except (OSError, ValueError, SyntaxError) as exc:
            raise _fail(file, "", f"truncated or corrupt image: {exc}") from None
        mode = img.mode
        if mode == "P":
            img = img.convert("RGBA" if "transparency" in img.info else "RGB")
            mode = img.mode
        elif mode == "1":
            img = img.convert("L")
            mode = "L"
        elif mode == "PA":
            img = img.convert("RGBA")
            mode = "RGBA"
        arr = np.asarray(img)
    if mode in ("L", "I;16", "I;16B", "I;16L", "I", "F"):
        top = 255.0 if mode == "L" else 65535.0
        a = arr.astype(np.float64)
        if mode in ("I", "F") and a.size and (a.min() < 0 or a.max() > top):
            raise _fail(file, "", f"pixel values outside 0..{top:g} in a {mode} image")
        return a / top, None
    if mode == "LA":
        return arr[..., 0] / 255.0, arr[..., 1] / 255.0
    if mode in ("RGB", "RGBA"):
        shade = arr[..., :3].astype(np.float64).sum(axis=-1) / 3 / 255.0
        return shade, (arr[..., 3] / 255.0 if mode == "RGBA" else None)
    raise _fail(file, "", f"image mode {mode} is not read (greyscale, RGB or RGBA)")


class GridObstacles:
    """Distances from points to a grid's occupied area, from a Euclidean distance transform.

    The occupied area is the union of the occupied cells' squares, plus everything outside
    the grid (the grid is padded with a ring of occupied cells). The answers have the interface
    of `SegmentSet` (`distance`, `distance_to`, `len`), so the world and the labels read them as
    they read wall distances.

    Why the answers are safe (never more than the true distance to the occupied area):
    e[c] is the exact distance from cell centre c to the nearest occupied cell's centre (the
    transform, in map units). The distance g(p) from any point p to the nearest occupied
    centre is 1-Lipschitz, so g(p) >= e[c] - |p - c| for every centre c, in particular for the
    centre of the cell holding p. Every point of a cell's square is within res / sqrt(2) (half
    its diagonal) of the cell's centre, so the distance from p to the nearest occupied SQUARE is
    at least g(p) - res / sqrt(2). Hence

        distance(p) = e[c] - |p - c| - res / sqrt(2)  <=  true distance to the occupied area,

    at most sqrt(2) res below it (res / sqrt(2) at a cell centre). A robot whose footprint is
    kept `margin` away by these numbers is `margin` away from every occupied cell's area. Points
    in an occupied cell get a negative distance.
    """

    def __init__(self, grid: OccupancyMap):
        from scipy import ndimage

        self.res = res = grid.resolution
        occupied = np.pad(grid.occupied, 1, constant_values=True)
        self.ny, self.nx = occupied.shape
        self.x0 = grid.origin[0] - res  # the padded grid's corner
        self.y0 = grid.origin[1] - res
        self.half_diagonal = res * math.sqrt(0.5)
        edt = ndimage.distance_transform_edt(~occupied, sampling=res)
        # the bound at each cell's centre: e[c] - res / sqrt(2)
        self.centre_distance = (edt - self.half_diagonal).ravel()


    def __len__(self) -> int:
        return int(np.count_nonzero(self.centre_distance < 0))

    def cell_centres(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Flat padded-grid cell index of each point (clamped onto the grid) and that cell's
        centre (x, y)."""
        j = np.clip(np.floor((x - self.x0) / self.res), 0, self.nx - 1).astype(np.intp)
        i = np.clip(np.floor((y - self.y0) / self.res), 0, self.ny - 1).astype(np.intp)
        return i * self.nx + j, self.x0 + (j + 0.5) * self.res, self.y0 + (i + 0.5) * self.res

    def distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """A lower bound of each point's distance to the occupied area (see the class)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        cell, cx, cy = self.cell_centres(x, y)
        # clamping keeps the bound sound off the grid: it holds for any centre c
        return self.centre_distance[cell] - np.hypot(x - cx, y - cy)

    def distance_to(self, x: float, y: float) -> float:
        """`distance` of one point."""
        j = min(max(math.floor((x - self.x0) / self.res), 0), self.nx - 1)
        i = min(max(math.floor((y - self.y0) / self.res), 0), self.ny - 1)
        cx = self.x0 + (j + 0.5) * self.res
        cy = self.y0 + (i + 0.5) * self.res
        return float(self.centre_distance[i * self.nx + j]) - math.hypot(x - cx, y - cy)

    def crosses(self, x: np.ndarray, y: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
        """Whether the segment from each point to `goal` may meet the occupied area.

        Marched from the point by the bound (sphere tracing): where it is d > 0 the disc of
        radius d is free, so the march moves on by d, and by at least half a cell (a wall of
        one cell is still met: a line through its square runs a cell's width inside it unless
        it only clips a corner). A segment counts as crossing where the bound is <= 0 at a
        sample, which also takes in lines passing within the bound's slack of an obstacle: a
        conservative sight test, never missing an occupied square."""
        x = np.ravel(np.asarray(x, dtype=float))
        y = np.ravel(np.asarray(y, dtype=float))
        gx, gy = goal
        length = np.hypot(gx - x, gy - y)
        ux = np.where(length > 0, (gx - x) / np.where(length > 0, length, 1.0), 0.0)
        uy = np.where(length > 0, (gy - y) / np.where(length > 0, length, 1.0), 0.0)
        out = np.zeros(x.size, dtype=bool)
        active = np.arange(x.size)
        t = np.zeros(x.size)
        step = 0.5 * self.res
        while active.size:
            ta = t[active]
            d = self.distance(x[active] + ux[active] * ta, y[active] + uy[active] * ta)
            hit = d <= 0.0
            out[active[hit]] = True
            ended = ta >= length[active]
            t[active] = np.minimum(ta + np.maximum(d, step), length[active])
            active = active[~hit & ~ended]
        return out


def obstacles(grid: OccupancyMap) -> GridObstacles:
    """The grid's `GridObstacles` (made once per map)."""
    found = grid._cache.get("obstacles")
    if found is None:
        found = grid._cache["obstacles"] = GridObstacles(grid)
    return found


def occupied_geometry(grid: OccupancyMap):
    """The occupied cells' area as one shapely geometry (made once per map): each row's runs
    of occupied cells, runs repeated in the rows above merged into one rectangle, joined by a
    union (the rectangles share edges, never area)."""
    found = grid._cache.get("geometry")
    if found is not None:
        return found
    import shapely

    occ = grid.occupied
    h, w = occ.shape
    res = grid.resolution
    ox, oy = grid.origin
    edges = np.diff(np.pad(occ, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    rects = []  # (j0, j1, i0, i1): columns [j0, j1), rows [i0, i1)
    open_runs: dict[tuple[int, int], int] = {}  # run (j0, j1) -> the row it started in
    for i in range(h + 1):
        if i < h:
            starts = np.flatnonzero(edges[i] == 1)
            ends = np.flatnonzero(edges[i] == -1)
            runs = set(zip(starts.tolist(), ends.tolist(), strict=True))
        else:
            runs = set()
        for run in list(open_runs):
            if run not in runs:
                rects.append((*run, open_runs.pop(run), i))
        for run in runs:
            open_runs.setdefault(run, i)
    if not rects:
        geometry = shapely.GeometryCollection()
    else:
        r = np.array(rects, dtype=float)
        boxes = shapely.box(ox + r[:, 0] * res, oy + r[:, 2] * res, ox + r[:, 1] * res, oy + r[:, 3] * res)
        geometry = shapely.union_all(boxes)
    shapely.prepare(geometry)
    grid._cache["geometry"] = geometry
    return geometry
