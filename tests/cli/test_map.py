"""`rvspec map`: the picture, the graph written as GeoJSON (and read back unchanged), and
the scenario checks as located errors with exit status 2, never a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from rvspec.cli import main

ROOT = Path(__file__).resolve().parents[2]
OFFICE = ROOT / "scenarios" / "office.yaml"
OFFICE_GENERATED = ROOT / "scenarios" / "office_generated.yaml"


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def scenario_file(tmp_path, change, source=OFFICE) -> Path:
    data = yaml.safe_load(source.read_text())
    for key in ("trajectory", "route", "mission"):
        data["specs"][key]["file"] = str(ROOT / "specs" / Path(data["specs"][key]["file"]).name)
    change(data)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_picture_and_graph_of_a_generated_graph(tmp_path):
    png, geojson = tmp_path / "map.png", tmp_path / "g.geojson"
    r = cli("map", OFFICE_GENERATED, "--out", png, "--graph-out", geojson)
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    assert summary["graph"] == "generated" and len(summary["doors"]) == 7 and summary["one_way_edges"] > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads(geojson.read_text())
    assert data["type"] == "FeatureCollection"
    # read back through a scenario's graph key, written again: the same bytes
    again = tmp_path / "again.geojson"
    s = scenario_file(tmp_path, lambda d: d.update(graph={"geojson": str(geojson)}), OFFICE_GENERATED)
    r = cli("map", s, "--graph-out", again)
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["graph"] == "geojson"
    assert again.read_bytes() == geojson.read_bytes()


def test_given_graph_summary(tmp_path):
    r = cli("map", OFFICE)
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    assert summary["nodes"] == 19 and sorted(summary["doors"]) == sorted(["D1", "D2", "D3", "D4", "D5", "D6A", "D6B"])


def _walled_in_start(d):
    d["map"]["walls"].append([[60, 7], [70, 7], [70, 17], [60, 17], [60, 7]])  # round G4's start


@pytest.mark.parametrize("change, says", [
    (lambda d: d["robots"][0].update(start=[40.1, 10, 0]), "robots[0].start: (40.1, 10.0) is 0.10 from a wall"),
    (lambda d: d["map"]["locations"].update(E={"center": [80, 0.3], "radius": 3}),
     "map.locations.E.center: [80.0, 0.3] is 0.3 from the walls: a robot (radius 1.25) cannot stand"),
    (lambda d: d["map"]["locations"].update(E={"center": [40.5, 30], "radius": 0.3}),
     "map.locations.E: no point of it is farther"),
    (lambda d: d["graph"]["twoway"].remove(["D5", "C"]), "map.locations.C: unreachable for robots[0] (G1)"),
    (lambda d: d["graph"]["directed"].append(["N14", "N99"]), "graph.directed[24]: unknown node 'N99'"),
    (_walled_in_start, "robots[3].start: (65.0, 12.0) is walled in"),
])
def test_scenario_checks_are_located_errors(tmp_path, change, says):
    r = cli("map", scenario_file(tmp_path, change), "--out", tmp_path / "m.png")
    assert r.exit_code == 2, r.output
    assert says in r.output and "Traceback" not in r.output
    assert not (tmp_path / "m.png").exists()


def test_a_bad_geojson_graph_is_located(tmp_path):
    bad = tmp_path / "bad.geojson"
    bad.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"id": 1}, "geometry": {"type": "Point", "coordinates": [7.5, 30]}},
        {"type": "Feature", "properties": {"id": 2, "startid": 1, "endid": 5},
         "geometry": {"type": "MultiLineString", "coordinates": [[[7.5, 30], [8, 30]]]}}]}))
    s = scenario_file(tmp_path, lambda d: d.update(graph={"geojson": str(bad)}))
    r = cli("map", s)
    assert r.exit_code == 2, r.output
    assert f"graph.geojson: {bad}: features[1].properties.endid: no node with id 5" in r.output


def test_unwritable_outputs_are_errors(tmp_path):
    r = cli("map", OFFICE, "--out", tmp_path / "no" / "such" / "dir" / "m.png")
    assert r.exit_code == 2 and "cannot write the picture" in r.output
    r = cli("map", OFFICE, "--graph-out", tmp_path / "no" / "g.geojson")
    assert r.exit_code == 2 and "cannot write the graph" in r.output
    r = cli("map", OFFICE, "--out", tmp_path / "m.xyz")
    assert r.exit_code == 2 and "cannot write the picture" in r.output
