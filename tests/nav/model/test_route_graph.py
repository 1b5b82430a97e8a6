"""Nav2 Route Server GeoJSON graphs: reading (Nav2's own sample graph), writing, the round
trip (write, read, write: the same bytes; read: the same graph), and every bad file a
located error (file and JSON path, or line and column)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import yaml

from rvspec.nav.model.route_graph import (
    MAX_GRAPH_BYTES,
    GraphFileError,
    GraphSpec,
    graph_from_geojson,
    graph_to_geojson_text,
    parse_json_text,
    read_geojson,
)
from rvspec.nav.model.scenario import ScenarioError, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[3]
TB3_GRAPH = ROOT / "scenarios" / "graphs" / "turtlebot3_graph.geojson"
OFFICE = ROOT / "scenarios" / "office.yaml"


def node(fid, x, y, **props):
    return {"type": "Feature", "properties": {"id": fid, **props},
            "geometry": {"type": "Point", "coordinates": [x, y]}}


def edge(fid, a, b, coords=None, **props):
    return {"type": "Feature", "properties": {"id": fid, "startid": a, "endid": b, **props},
            "geometry": {"type": "MultiLineString", "coordinates": coords or [[[0.0, 0.0], [1.0, 0.0]]]}}


def collection(*features):
    return {"type": "FeatureCollection", "features": list(features)}


SMALL = collection(node(1, 0.0, 0.0), node(2, 1.0, 0.0, name="dock", metadata={"speed": 0.5}),
                   node(3, 1.0, 1.0), edge(10, 1, 2, cost=2.5), edge(11, 2, 1), edge(12, 2, 3))


def write(tmp_path, data, name="g.geojson") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_nodes_named_by_name_or_id_edges_directed_and_properties_kept():
    g = graph_from_geojson(SMALL, "g.geojson")
    assert g.nodes == {"n1": (0.0, 0.0), "dock": (1.0, 0.0), "n3": (1.0, 1.0)}
    assert g.edges == (("n1", "dock"), ("dock", "n1"), ("dock", "n3"))  # dock -> n3 one way
    assert g.metadata("dock") == {"speed": 0.5}
    assert g.edge_properties[("n1", "dock")]["cost"] == 2.5


def test_nav2_sample_graph_reads_and_round_trips():
    """Nav2's turtlebot3 graph (nav2_route/graphs): 20 nodes, every edge given both ways, one
    edge given twice (kept for writing, routed once)."""
    g = read_geojson(TB3_GRAPH)
    assert len(g.nodes) == 20 and len(g.edges) == 64 and len(g.parallel) == 1
    assert all((b, a) in set(g.edges) for a, b in g.edges)
    text = graph_to_geojson_text(g)
    again = graph_from_geojson(parse_json_text(text, "x"), "x")
    assert again == g
    assert graph_to_geojson_text(again) == text


def test_round_trip_bytes_and_graph(tmp_path):
    g = graph_from_geojson(SMALL, "g")
    first = tmp_path / "a.geojson"
    first.write_text(graph_to_geojson_text(g, "small"))
    back = read_geojson(first)
    assert back.nodes == g.nodes and back.edges == g.edges
    assert back.node_properties == g.node_properties
    second = graph_to_geojson_text(back, "small")
    assert second == first.read_text()


def test_a_scenario_graph_written_opens_as_geojson_and_comes_back(tmp_path):
    """A graph without GeoJSON properties (typed in a scenario) gets fresh unique ids; the
    text is plain JSON a Route Server reads (Point nodes, MultiLineString edges)."""
    sc = load_scenario(OFFICE)
    text = graph_to_geojson_text(sc.graph, "office")
    data = json.loads(text)
    ids = [f["properties"]["id"] for f in data["features"]]
    assert len(ids) == len(set(ids))
    kinds = {f["geometry"]["type"] for f in data["features"]}
    assert kinds == {"Point", "MultiLineString"}
    back = graph_from_geojson(data, "x")
    assert back.nodes == sc.graph.nodes and back.edges == sc.graph.edges
    assert graph_to_geojson_text(back, "office") == text


def test_geojson_key_in_a_scenario_joins_the_locations(tmp_path):
    """`graph: {geojson: ...}`: the office's own graph without its locations, written as
    GeoJSON; each location joins as a node of its own name, linked both ways to the nodes in
    its disc or else to the nearest node with a clear straight way."""
    data = yaml.safe_load(OFFICE.read_text())
    sc = load_scenario(OFFICE)
    locations = set(sc.map.locations)
    bare = GraphSpec({n: p for n, p in sc.graph.nodes.items() if n not in locations},
                     tuple(e for e in sc.graph.edges if not set(e) & locations))
    path = tmp_path / "office.geojson"
    path.write_text(graph_to_geojson_text(bare, "office"))
    data["graph"] = {"geojson": str(path)}
    for key in ("trajectory", "route", "mission"):
        data["specs"][key]["file"] = str(ROOT / "specs" / Path(data["specs"][key]["file"]).name)
    joined = parse_scenario(data, file="s.yaml").graph
    assert joined.origin == "geojson"
    for name in locations:
        assert joined.nodes[name] == sc.map.locations[name].center
        linked = {b for a, b in joined.edges if a == name}
        assert linked and linked == {a for a, b in joined.edges if b == name}
    # C (32, 15) in R5: its nearest node in sight is the door D5 (as in the office's own graph)
    assert {b for a, b in joined.edges if a == "C"} == {"D5"}


@pytest.mark.parametrize("data, where, says", [
    (collection(node(1, 0, 0), node(2, 1, 0), edge(3, 1, 7)), "features[2].properties.endid", "no node with id 7"),
    (collection(node(1, 0, 0), node(2, 1, 0), edge(3, 1, 3)), "features[2].properties.endid", "an edge has it"),
    (collection(node(1, 0, 0), node(1, 1, 0), edge(3, 1, 1)), "features[1].properties.id", "id 1 used twice"),
    (collection(node(1, 0, 0), node(2, 1, 0), edge(2, 1, 2)), "features[2].properties.id", "id 2 used twice"),
    (collection(node(1, 0, 0, name="a"), node(2, 1, 0, name="a"), edge(3, 1, 2)), "features[1].properties.name",
     "'a' used twice"),
    (collection(node(1, 0, 0, name="n2"), node(2, 1, 0), edge(3, 1, 2)), "features[1].properties.id",
     "'n2' used twice"),
    (collection(node(1, 0, 0), node(2, 1, 0), {**edge(3, 1, 2), "geometry": {"type": "Polygon", "coordinates": []}}),
     "features[2].geometry.type", "got 'Polygon'"),
    (collection(node(1, 0, 0), {**node(2, 1, 0), "geometry": {"type": "Point", "coordinates": [1]}}, edge(3, 1, 2)),
     "features[1].geometry.coordinates", "expected [x, y]"),
    (collection(node(1, 0, 0), node(2, 1, 0), edge(3, 1, 2, coords=[[[0, "x"]]])), "features[2].geometry.coordinates",
     "lists of [x, y]"),
    (collection(node("one", 0, 0)), "features[0].properties.id", "expected an integer id"),
    (collection(node(1, 0, 0), node(2, 1, 0), edge(3, 1, 2.0)), "features[2].properties.endid", "integer id"),
    (collection(node(1, 0, 0, name="has space"), node(2, 0, 1), edge(3, 1, 2)), "features[0].properties.name",
     "expected a name"),
    (collection(node(1, 0, 0), node(2, 1, 0)), "features", "no edges"),
    (collection(), "features", "no nodes"),
    ({"type": "Feature"}, "type", "'FeatureCollection'"),
    ([1, 2], "", "FeatureCollection"),
    ({"type": "FeatureCollection", "features": {}}, "features", "a list of features"),
    (collection(node(1, 0, 0), "x"), "features[1]", "a Feature object"),
])
def test_bad_graphs_are_located(data, where, says):
    with pytest.raises(GraphFileError) as e:
        graph_from_geojson(data, "g.geojson")
    message = str(e.value)
    assert message.startswith(f"g.geojson: {where}: " if where else "g.geojson: "), message
    assert says in message


@pytest.mark.parametrize("text, says", [
    ('{"type": "FeatureCollection",\n "features": [\n  {"type": }]}', "g.geojson:3:12: invalid JSON: Expecting value"),
    ('{"type": "FeatureCollection", "type": "x"}', "key 'type' given twice"),
    ('{"a": NaN}', "NaN is not a JSON number"),
    ('{"a": Infinity}', "Infinity is not a JSON number"),
    ("[" * 100_000, "nested too deeply"),
    ("", "g.geojson:1:1: invalid JSON"),
])
def test_bad_json_is_located(tmp_path, text, says):
    path = write(tmp_path, text)
    with pytest.raises(GraphFileError) as e:
        read_geojson(path, shown="g.geojson")
    assert says in str(e.value)


def test_not_utf8_missing_and_huge_files(tmp_path):
    bad = tmp_path / "bad.geojson"
    bad.write_bytes(b'{"type":\n"\xff"}')
    with pytest.raises(GraphFileError, match=r"bad.geojson:2: not UTF-8"):
        read_geojson(bad)
    with pytest.raises(GraphFileError, match="cannot read"):
        read_geojson(tmp_path / "none.geojson")
    huge = tmp_path / "huge.geojson"
    with open(huge, "wb") as f:  # sparse: refused by its size, never read
        f.truncate(MAX_GRAPH_BYTES + 1)
    with pytest.raises(GraphFileError, match=f"{MAX_GRAPH_BYTES + 1} bytes"):
        read_geojson(huge)
    os.remove(huge)


def test_scenario_reports_the_graph_file_under_its_key(tmp_path):
    data = yaml.safe_load(OFFICE.read_text())
    data["graph"] = {"geojson": "missing.geojson"}
    with pytest.raises(ScenarioError, match=r"s.yaml: graph.geojson: .*missing.geojson: cannot read"):
        parse_scenario(data, file="s.yaml", base_dir=tmp_path, check_files=False)
    data["graph"] = {"geojson": 3}
    with pytest.raises(ScenarioError, match=r"graph.geojson: expected a path"):
        parse_scenario(data, file="s.yaml", base_dir=tmp_path, check_files=False)
    data["graph"] = {"geojson": "g.geojson", "nodes": {}}
    with pytest.raises(ScenarioError, match=r"graph.nodes: unknown key"):
        parse_scenario(data, file="s.yaml", base_dir=tmp_path, check_files=False)


def test_metadata_reaches_the_route_layers_graph():
    from rvspec.nav.route.routes import build_graph

    g = build_graph(graph_from_geojson(SMALL, "g"))
    assert g.nodes["dock"]["metadata"] == {"speed": 0.5}
    assert g.edges["n1", "dock"]["properties"]["cost"] == 2.5
    assert g.edges["n1", "dock"]["length"] == 1.0


def test_node_limit():
    from rvspec.nav.model.route_graph import MAX_NODES

    feats = [node(k, float(k), 0.0) for k in range(1, MAX_NODES + 2)] + [edge(MAX_NODES + 5, 1, 2)]
    with pytest.raises(GraphFileError, match=f"features: {MAX_NODES + 1} nodes; at most {MAX_NODES}"):
        graph_from_geojson(collection(*feats), "g")


def test_a_large_graph_in_a_scenario_loads(tmp_path):
    """1,200 nodes on a lattice over the office's R6 (every node's surroundings checked)."""
    feats, k = [], 0
    ids = {}
    for i in range(30):
        for j in range(40):
            k += 1
            ids[i, j] = k
            feats.append(node(k, 55.0 + i * 1.5, 1.0 + j * 0.5))
    eid = k
    for (i, j), a in ids.items():
        for di, dj in ((1, 0), (0, 1)):
            if (i + di, j + dj) in ids:
                for s, t in ((a, ids[i + di, j + dj]), (ids[i + di, j + dj], a)):
                    eid += 1
                    feats.append(edge(eid, s, t))
    path = write(tmp_path, collection(*feats))
    data = yaml.safe_load(OFFICE.read_text())
    data["graph"] = {"geojson": str(path)}
    data["map"]["locations"] = {"A": {"center": [80, 10], "radius": 5}}
    data["robots"] = [{"name": "G4", "start": [65, 12, 270], "mission": "M1"}]
    for key in ("trajectory", "route", "mission"):
        data["specs"][key]["file"] = str(ROOT / "specs" / Path(data["specs"][key]["file"]).name)
    data["specs"]["route"]["properties"] = ["SP"]
    sc = parse_scenario(data, file="s.yaml")
    assert len(sc.graph.nodes) == 1201
