"""Nav2 Route Server graphs (GeoJSON) read into a `GraphSpec` and written back.

The format is the one nav2_route's GeoJSON graph file loader reads: a ``FeatureCollection``
whose ``Point`` features are nodes (``properties.id``, an integer; ``properties.name`` when
present names the node, else it is ``n<id>``) and whose ``MultiLineString`` (or
``LineString``) features with ``properties.startid`` / ``properties.endid`` are directed edges
(an edge given both ways is two-way). Every other property (``frame``, ``cost``,
``overridable``, ``metadata``, ``operations``, anything else) is kept on the `GraphSpec` and
written back unchanged. Coordinates are in the map frame, in the map's unit.

Every problem is a `GraphFileError` naming the file and where in it: the line and column
for JSON that does not parse, else the JSON path (``features[12].properties.endid``).
`write_geojson` of a graph `read_geojson` gave writes the same bytes again.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

Point = tuple[float, float]

# Refused before reading: a graph file this big is not a route graph (Nav2's samples are
# tens of kilobytes); parsed JSON takes about ten times its size in memory.
MAX_GRAPH_BYTES = 16 * 1024 * 1024
MAX_FEATURES = 200_000
MAX_NODES = 20_000  # the scenario checks look at each node's surroundings
MAX_NAME_LENGTH = 100


class GraphFileError(Exception):
    """A route graph file is missing, not JSON, or not a Route Server graph; the message
    names the file and where in it."""


@dataclass(frozen=True)
class GraphSpec:
    """The connectivity graph: node positions and directed edges (two-way ones expanded).

    A graph read from a Route Server GeoJSON file (rvspec.nav.model.route_graph) or made from
    the map (rvspec.nav.model.roadmap) also keeps each node's and edge's GeoJSON properties
    (ids, metadata, operations, ...), each edge's geometry as given, and the collection's own
    members, so that it is written back unchanged; `origin` says where it came from:
    "scenario" (typed in the scenario), "geojson" or "generated".
    """

    nodes: dict[str, Point]
    edges: tuple[tuple[str, str], ...]
    node_properties: dict[str, dict] = field(default_factory=dict)
    edge_properties: dict[tuple[str, str], dict] = field(default_factory=dict)
    edge_geometry: dict[tuple[str, str], dict] = field(default_factory=dict)
    collection: dict = field(default_factory=dict)
    origin: str = "scenario"
    # edges given again between the same two nodes in the same direction (other ids), and
    # edges from a node to itself: kept to be written back, as (from, to, properties,
    # geometry); the route layer uses the first of each pair of nodes and no loop
    parallel: tuple[tuple[str, str, dict, dict], ...] = ()

    def metadata(self, node: str) -> dict:
        """The node's GeoJSON ``metadata`` (empty if none)."""
        meta = self.node_properties.get(node, {}).get("metadata")
        return meta if isinstance(meta, dict) else {}


def _show(value: Any) -> str:
    from rvspec.errors import short_repr

    text = short_repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _no_duplicates(file: str):
    def hook(pairs):
        out = {}
        for k, v in pairs:
            if k in out:
                raise GraphFileError(f"{file}: key {k!r} given twice in one JSON object")
            out[k] = v
        return out

    return hook


def _refuse_constant(file: str):
    def hook(name):
        raise GraphFileError(f"{file}: {name} is not a JSON number")

    return hook


def parse_json_text(text: str, file: str) -> Any:
    """JSON text -> value; a located `GraphFileError` for anything that is not plain JSON
    (syntax with line and column, NaN/Infinity, a key twice in one object, nesting too deep)."""
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates(file), parse_constant=_refuse_constant(file))
    except json.JSONDecodeError as exc:
        raise GraphFileError(f"{file}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
    except RecursionError:
        raise GraphFileError(f"{file}: JSON nested too deeply") from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise GraphFileError(f"{file}: invalid JSON: {exc}") from None


def read_geojson(path: str | Path, *, shown: str | None = None) -> GraphSpec:
    """Read a Route Server GeoJSON graph file (see the module docstring)."""
    path = Path(path)
    file = shown or str(path)
    try:
        size = os.stat(path).st_size
    except OSError as exc:
        raise GraphFileError(f"{file}: cannot read: {exc.strerror or exc}") from None
    if size > MAX_GRAPH_BYTES:
        raise GraphFileError(f"{file}: {size} bytes; a route graph file may have at most {MAX_GRAPH_BYTES}")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_GRAPH_BYTES + 1)
    except OSError as exc:
        raise GraphFileError(f"{file}: cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_GRAPH_BYTES:  # grew since the stat
        raise GraphFileError(f"{file}: more than {MAX_GRAPH_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise GraphFileError(f"{file}:{line}: not UTF-8 (byte {exc.start})") from None
    return graph_from_geojson(parse_json_text(text, file), file)


def graph_from_geojson(data: Any, file: str = "<graph>") -> GraphSpec:
    """A parsed GeoJSON value -> `GraphSpec` (see `read_geojson`)."""

    def fail(where: str, message: str) -> GraphFileError:
        return GraphFileError(f"{file}: {where}: {message}" if where else f"{file}: {message}")

    if not isinstance(data, dict):
        raise fail("", f"expected a GeoJSON FeatureCollection (an object), got {_show(data)}")
    if data.get("type") != "FeatureCollection":
        raise fail("type", f"expected 'FeatureCollection', got {_show(data.get('type'))}")
    features = data.get("features")
    if not isinstance(features, list):
        raise fail("features", f"expected a list of features, got {_show(features)}")
    if len(features) > MAX_FEATURES:
        raise fail("features", f"{len(features)} features; at most {MAX_FEATURES}")
    collection = {k: v for k, v in data.items() if k != "features"}
    ids: dict[int, str] = {}  # every id, nodes' and edges' (the format wants them unique)
    id_where: dict[int, str] = {}
    nodes: dict[str, tuple[float, float]] = {}
    node_props: dict[str, dict] = {}
    edge_items: list[tuple[str, Any, dict]] = []
    names: dict[str, str] = {}

    def take_id(props: dict, where: str, kind: str) -> int:
        fid = props.get("id")
        if not _is_int(fid):
            raise fail(f"{where}.properties.id", f"expected an integer id, got {_show(fid)}")
        if fid in id_where:
            raise fail(f"{where}.properties.id", f"id {fid} used twice (first at {id_where[fid]}); node and "
                       "edge ids must all be different")
        id_where[fid] = where
        return fid

    for i, feat in enumerate(features):
        where = f"features[{i}]"
        if not isinstance(feat, dict):
            raise fail(where, f"expected a Feature object, got {_show(feat)}")
        if feat.get("type") != "Feature":
            raise fail(f"{where}.type", f"expected 'Feature', got {_show(feat.get('type'))}")
        geom = feat.get("geometry")
        if not isinstance(geom, dict):
            raise fail(f"{where}.geometry", f"expected a geometry object, got {_show(geom)}")
        props = feat.get("properties")
        if not isinstance(props, dict):
            raise fail(f"{where}.properties", f"expected an object, got {_show(props)}")
        gtype = geom.get("type")
        coords = geom.get("coordinates")
        if gtype == "Point":
            fid = take_id(props, where, "node")
            if not (isinstance(coords, list) and len(coords) >= 2 and all(_is_number(c) for c in coords[:2])
                    and all(_is_number(c) for c in coords)):
                raise fail(f"{where}.geometry.coordinates", f"expected [x, y], got {_show(coords)}")
            name = props.get("name", f"n{fid}")
            if "name" in props:
                if not isinstance(name, str) or not name.isidentifier() or len(name) > MAX_NAME_LENGTH:
                    raise fail(f"{where}.properties.name", f"expected a name (letters, digits, _; at most "
                               f"{MAX_NAME_LENGTH} characters), got {_show(name)}")
            if name in names:
                raise fail(f"{where}.properties" + (".name" if "name" in props else ".id"),
                           f"node name {name!r} used twice (first at {names[name]})")
            names[name] = where
            ids[fid] = name
            nodes[name] = (float(coords[0]), float(coords[1]))
            node_props[name] = props
        elif gtype in ("MultiLineString", "LineString"):
            take_id(props, where, "edge")
            # Nav2 reads an edge's ends from startid and endid, never its geometry: any nesting
            # of coordinate lists is kept as given (Nav2's own aws_graph has a LineString
            # written as a MultiLineString)
            if not _coordinate_lists(coords, 4):
                raise fail(f"{where}.geometry.coordinates", f"expected lists of [x, y] points, got {_show(coords)}")
            for key in ("startid", "endid"):
                if not _is_int(props.get(key)):
                    raise fail(f"{where}.properties.{key}", f"expected the integer id of a node, got "
                               f"{_show(props.get(key))}")
            edge_items.append((where, geom, props))
        else:
            raise fail(f"{where}.geometry.type", f"expected 'Point' (a node) or 'MultiLineString' (an edge), "
                       f"got {_show(gtype)}")
    edges: list[tuple[str, str]] = []
    edge_props: dict[tuple[str, str], dict] = {}
    edge_geom: dict[tuple[str, str], dict] = {}
    parallel: list[tuple[str, str, dict, dict]] = []
    for where, geom, props in edge_items:
        ends = []
        for key in ("startid", "endid"):
            nid = props[key]
            if nid not in ids:
                what = "an edge" if nid in id_where else "no feature"
                raise fail(f"{where}.properties.{key}", f"no node with id {nid} ({what} has it)")
            ends.append(ids[nid])
        a, b = ends
        if a == b or (a, b) in edge_props:
            parallel.append((a, b, props, geom))
            continue
        edges.append((a, b))
        edge_props[(a, b)] = props
        edge_geom[(a, b)] = geom
    if not nodes:
        raise fail("features", "no nodes (Point features)")
    if len(nodes) > MAX_NODES:
        raise fail("features", f"{len(nodes)} nodes; at most {MAX_NODES}")
    if not edges:
        raise fail("features", "no edges (MultiLineString features with startid and endid)")
    return GraphSpec(nodes, tuple(edges), node_properties=node_props, edge_properties=edge_props,
                     edge_geometry=edge_geom, collection=collection, parallel=tuple(parallel))


def _coordinate_lists(value: Any, depth: int) -> bool:
    """A non-empty list of positions (lists of at least two finite numbers), or of such
    lists, at most `depth` deep."""
    if not isinstance(value, list) or not value or depth == 0:
        return False
    if all(_is_number(v) for v in value):
        return len(value) >= 2 and depth < 4
    return all(_coordinate_lists(v, depth - 1) for v in value)


def _format_number(v: float) -> str:
    # shortest text that reads back as the same float; integral values keep a ".0"
    return json.dumps(float(v))


def _coordinates(value: Any) -> str:
    """Nested coordinate lists as Nav2's samples write them: ``[ [ [ 1.0, 2.0 ], ... ] ]``."""
    if isinstance(value, list):
        return "[ " + ", ".join(_coordinates(v) for v in value) + " ]" if value else "[]"
    return json.dumps(value)


def _dumps(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False, allow_nan=False, separators=(", ", ": "))


def graph_to_geojson_text(graph: GraphSpec, name: str = "graph") -> str:
    """The graph as Route Server GeoJSON text: one feature per line, as Nav2's sample graphs.

    Nodes keep their given properties (id, frame, metadata, ...); nodes without any get the
    next free id, ``frame: map`` and their name when it is not ``n<id>``. Edges keep their
    properties and geometry; new ones get fresh ids and the straight line between their nodes.
    """
    used = {p["id"] for p in graph.node_properties.values() if _is_int(p.get("id"))}
    used |= {p["id"] for p in graph.edge_properties.values() if _is_int(p.get("id"))}
    counter = [max(used, default=-1) + 1]

    def fresh() -> int:
        while counter[0] in used:
            counter[0] += 1
        used.add(counter[0])
        return counter[0]

    node_ids: dict[str, int] = {}
    node_lines = []
    for n, (x, y) in graph.nodes.items():
        props = graph.node_properties.get(n)
        if props is None or not _is_int(props.get("id")):
            fid = fresh()
            props = {"id": fid, "frame": "map"}
            if n != f"n{fid}":
                props["name"] = n
        node_ids[n] = props["id"]
        node_lines.append(
            f'{{ "type": "Feature", "properties": {_dumps(props)}, "geometry": {{ "type": "Point", '
            f'"coordinates": [ {_format_number(x)}, {_format_number(y)} ] }} }}')
    edge_lines = []
    items = [(a, b, graph.edge_properties.get((a, b)), graph.edge_geometry.get((a, b))) for a, b in graph.edges]
    for a, b, props, geom in items + list(graph.parallel):
        if props is None or not _is_int(props.get("id")):
            props = {"id": fresh(), "startid": node_ids[a], "endid": node_ids[b]}
        else:
            props = {**props, "startid": node_ids[a], "endid": node_ids[b]}
        if geom is None:
            (ax, ay), (bx, by) = graph.nodes[a], graph.nodes[b]
            geom = {"type": "MultiLineString", "coordinates": [[[float(ax), float(ay)], [float(bx), float(by)]]]}
        rest = "".join(f", {_dumps(k)}: {_dumps(v)}" for k, v in geom.items() if k not in ("type", "coordinates"))
        geom_text = (f'{{ "type": {_dumps(geom["type"])}, "coordinates": {_coordinates(geom["coordinates"])}'
                     f'{rest} }}')
        edge_lines.append(f'{{ "type": "Feature", "properties": {_dumps(props)}, "geometry": {geom_text} }}')
    head = {"type": "FeatureCollection", "name": name,
            "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}}}
    head.update({k: v for k, v in graph.collection.items() if k != "features"})
    lines = ["{"]
    lines += [f'"{k}": {_dumps(v)},' for k, v in head.items()]
    lines.append('"features": [')
    body = node_lines + edge_lines
    lines += [line + ("," if k + 1 < len(body) else "") for k, line in enumerate(body)]
    lines += ["]", "}"]
    return "\n".join(lines) + "\n"


def write_geojson(graph: GraphSpec, path: str | Path, name: str = "graph") -> None:
    """Write `graph_to_geojson_text(graph, name)` to `path`."""
    Path(path).write_text(graph_to_geojson_text(graph, name), encoding="utf-8")
