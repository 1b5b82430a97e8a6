"""Runs on occupancy grids, each checked by the audit's own grid geometry (exact distances to
the occupied squares, not the planner's distance transform): the office rasterised to a grid
and synthetic buildings no one tuned for; a bad map through the command line is exit 2.

Default suite: 60 s of the office grid, 60 s of a building (seed 5). Under `-m deep`: the
office grid over 600 s with rounds within 15% of the vector office's, buildings of three more
seeds over 600 s.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from bench.maps import building_scenario
from rvspec.cli import main
from rvspec.nav.model.scenario import load_scenario
from rvspec.nav.sim.audit import audit
from rvspec.nav.sim.simulate import run_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def _clean(a):
    assert a["contacts"] == 0, a
    assert a["margin_breaches"] == 0, a
    assert a["one_way_violations"] == 0, a
    assert a["monitor_violations"] == 0, a


def _run(path, out, duration=None):
    metrics = run_scenario(path, duration=duration, out_dir=out, progress=False)
    return metrics, audit(load_scenario(path), out)


def test_office_grid_short_run_is_clean(tmp_path):
    metrics, a = _run(SCENARIOS / "office_grid.yaml", tmp_path, duration=60)
    _clean(a)
    # the audit measures to the squares exactly: never closer than the planner's bound says
    assert a["min_wall_clearance"] >= min(r["min_wall_clearance"] for r in metrics["robots"].values()) - 1e-3
    assert sum(r["locations_reached"] for r in metrics["robots"].values()) >= 4


def test_building_short_run_is_clean(tmp_path):
    path = building_scenario(tmp_path, 5, 3, 60)
    metrics, a = _run(path, tmp_path / "out")
    _clean(a)
    assert sum(r["locations_reached"] for r in metrics["robots"].values()) >= 2


def test_bad_map_is_exit_2_through_the_cli(tmp_path):
    (tmp_path / "map.yaml").write_text("image: map.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
                                       "occupied_thresh: 0.65\nfree_thresh: 0.25\n")
    (tmp_path / "map.pgm").write_bytes(b"P5\n10 10\n255\n" + b"\xfe" * 50)  # half the pixels
    text = (SCENARIOS / "office_grid.yaml").read_text().replace("maps/office_grid.yaml", str(tmp_path / "map.yaml"))
    text = text.replace("../specs/", str(SCENARIOS.parent / "specs") + "/")
    (tmp_path / "s.yaml").write_text(text)
    r = CliRunner().invoke(main, ["simulate", str(tmp_path / "s.yaml"), "--quiet", "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    assert "s.yaml: map.occupancy:" in r.output and "map.pgm: byte 63: truncated" in r.output, r.output


@pytest.mark.deep
def test_office_grid_600_s_matches_the_vector_office(tmp_path):
    metrics, a = _run(SCENARIOS / "office_grid.yaml", tmp_path / "grid")
    _clean(a)
    vector, _ = _run(SCENARIOS / "office.yaml", tmp_path / "walls")
    rounds = {n: r["rounds"] for n, r in metrics["robots"].items()}
    base = {n: r["rounds"] for n, r in vector["robots"].items()}
    # all rounds within 15% of the vector office's, no robot more than one round off
    assert abs(sum(rounds.values()) - sum(base.values())) <= 0.15 * sum(base.values()), (rounds, base)
    assert all(abs(rounds[n] - base[n]) <= 1 for n in base), (rounds, base)


@pytest.mark.deep
@pytest.mark.parametrize("seed", [2, 3, 4])
def test_buildings_600_s(tmp_path, seed):
    path = building_scenario(tmp_path, seed, 4, 600)
    metrics, a = _run(path, tmp_path / "out")
    _clean(a)
    assert all(r["rounds"] >= 1 for r in metrics["robots"].values()), metrics
