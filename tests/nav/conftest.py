"""Shared fixtures of the navigation tests: the office scenario and one 600 s run of it."""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import pytest

from rvspec.nav.model.scenario import load_scenario
from rvspec.nav.sim.simulate import run_scenario

ROOT = Path(__file__).resolve().parents[2]
OFFICE = ROOT / "scenarios" / "office.yaml"


@pytest.fixture(scope="session")
def office():
    return load_scenario(OFFICE)


@pytest.fixture(scope="session")
def office_run(tmp_path_factory):
    """The office scenario simulated for 600 s, once per test session."""
    out = tmp_path_factory.mktemp("office")
    metrics = run_scenario(OFFICE, duration=600, out_dir=out, progress=False)
    tracks = defaultdict(list)
    with open(out / "trajectories.csv", newline="") as f:
        for row in csv.DictReader(f):
            tracks[row["robot"]].append(
                (float(row["time"]), float(row["x"]), float(row["y"]), float(row["heading_deg"]),
                 float(row["v"]), float(row["omega"]))
            )
    return out, metrics, dict(tracks)
