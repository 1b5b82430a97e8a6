"""The schedule in the field. Default suite: a short T-junction run writes the schedule's
events and an animation of who waits where. Under `-m deep`: the criteria of docs/traffic.md
(`bench.field`): every shipped scenario and the two maps of bench/maps/ (not tuned on), seeds
1-20 with start jitter, both goal choices, and the office with 12 and 16 robots: 0 contacts,
0 margin breaches, 0 one-way violations, nobody with an unfinished mission more than 90 s
without a new location; and the office's jittered 20-seed round totals (plan 420, nearest 355)
not lower."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from PIL import Image

from bench.field import LIMIT, UNSEEN, meets, run
from rvspec.nav.model.scenario import load_scenario
from rvspec.nav.sim.animate import animate, waits
from rvspec.nav.sim.simulate import Simulation

ROOT = Path(__file__).resolve().parents[3]
SEEDS = range(1, 21)
JITTER = (3.0, 30.0)


def test_a_run_writes_schedule_conflict_and_negotiation_events_and_an_animation(tmp_path):
    # every robot urgent from the start (priority decides every turn), so conflicts come early
    sim = Simulation(load_scenario(ROOT / "scenarios" / "tjunction.yaml"))
    sim.map.schedule.urgent_after = 0.0
    sim.run(30)
    metrics = sim.write(tmp_path)
    gif = tmp_path / "run.gif"
    assert 30 <= animate(sim, gif, max_frames=40) <= 40
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    kinds = {e["event"] for e in events}
    assert {"schedule", "conflict", "negotiation"} <= kinds
    first = next(e for e in events if e["event"] == "schedule")
    assert first["itinerary"] and all(len(s) == 4 and s[2] <= s[3] for s in first["itinerary"])
    conflict = next(e for e in events if e["event"] == "conflict")
    assert conflict["over"] != conflict["robot"] and conflict["resource"]
    # the waits the animation draws are the waits the robots report
    found = waits(events)
    assert found, "somebody waits at the junction"
    for robot, spans in found.items():
        assert all(s <= e for s, e, *_ in spans)
        assert max(e - s for s, e, *_ in spans) <= metrics["robots"][robot]["longest_wait"] + 0.2 + 1e-9
    with Image.open(gif) as im:
        assert im.n_frames > 10 and im.size[0] > 300  # identical frames may be merged


def _cases():
    shipped = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "scenarios").glob("*.yaml"))
    for path in shipped + list(UNSEEN):
        for choice in ("plan", "nearest"):
            yield path, choice, None
    for n in (12, 16):
        for choice in ("plan", "nearest"):
            yield "scenarios/office.yaml", choice, n


@pytest.mark.deep
@pytest.mark.parametrize(("path", "choice", "robots"), list(_cases()))
def test_the_criteria(tmp_path, path, choice, robots):
    failed, rounds = [], 0
    for seed in SEEDS:
        a = run(str(ROOT / path), seed, None, 1.0, tmp_path / f"seed{seed}", choice, JITTER, robots)
        rounds += sum(a["rounds"].values())
        if not meets(a, LIMIT):
            failed.append((seed, a["contacts"], a["margin_breaches"], a["one_way_violations"],
                           a["longest_without_new_location"]))
    assert not failed, failed
    if path == "scenarios/office.yaml" and robots is None:
        assert rounds >= {"plan": 420, "nearest": 355}[choice], rounds


def test_the_animation_must_be_a_gif(tmp_path):
    from click.testing import CliRunner

    from rvspec.cli import main

    res = CliRunner().invoke(main, ["simulate", str(ROOT / "scenarios" / "office.yaml"), "--out",
                                    str(tmp_path), "--animate", str(tmp_path / "run.mp4")])
    assert res.exit_code == 2 and "--animate" in res.output and ".gif" in res.output
    assert not (tmp_path / "events.jsonl").exists()
