"""A simulated run written as MCAP (rvspec/nav/sim/mcap_log.py) and read back by
``rvspec check`` (rvspec/check/bags.py) with the scenario's labelling: per robot,
the labelled observations equal those the simulator's monitors read, step for
step, and the verdicts of the scenario's safety spec equal the run's own."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from bagfiles import mcap_records
from click.testing import CliRunner

from rvspec.check.bags import bag_steps, load_map
from rvspec.check.run import run_check
from rvspec.cli import main
from rvspec.codegen.compile import load_spec

pytest.importorskip("rosbags")

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "office.yaml"


class Capture:
    def __init__(self):
        self.records, self.closed = [], False

    def record(self, rec):
        self.records.append(rec)

    def close(self):
        self.closed = True


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """``rvspec simulate --mcap`` for 1.6 s, the simulator's records captured too."""
    from rvspec.nav.sim import simulate

    out = tmp_path_factory.mktemp("sim")
    capture = Capture()
    original = simulate.run_scenario

    def with_capture(*args, recorders=(), **kw):
        return original(*args, recorders=[*recorders, capture], **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(simulate, "run_scenario", with_capture)
        result = CliRunner().invoke(main, ["simulate", str(SCENARIO), "--duration", "1.6",
                                           "--out", str(out), "--quiet",
                                           "--mcap", str(out / "run.mcap")])
    assert result.exit_code == 0, result.output
    assert capture.closed
    return out, capture.records


def robot_map(out: Path, robot: str) -> Path:
    path = out / f"{robot}.yaml"
    path.write_text(f"robot: {robot}\nnamespace: /{robot}\npose: {{topic: odom, field: pose.pose}}\n")
    return path


@pytest.fixture(scope="module")
def labelled(run):
    """Per robot: its records, and the states read back from the MCAP."""
    out, records = run
    robots = sorted({r.robot for r in records})
    assert len(robots) == 4
    return {robot: ([r for r in records if r.robot == robot],
                    [s for _, s in bag_steps(str(out / "run.mcap"),
                                             load_map(str(robot_map(out, robot))), str(SCENARIO))])
            for robot in robots}


def test_observations_round_trip(labelled):
    for mine, states in labelled.values():
        assert len(states) == len(mine) == 9  # time 0 and 8 steps of 0.2 s
        for rec, state in zip(mine, states, strict=True):
            assert state["time"] == pytest.approx(rec.time, abs=1e-9)
            assert set(state["inside"]) == set(rec.observation["inside"])
            assert set(state["dangerously_close"]) == set(rec.observation["dangerously_close"])
            assert state["orientation"] == pytest.approx(rec.observation["orientation"], abs=1e-9)


def first_failures(mine):
    return {name: next((i for i, r in enumerate(mine) if not r.verdicts[name]), None)
            for name in mine[0].verdicts}


def test_verdicts_round_trip(labelled):
    """The safety spec over the states read back, for every robot."""
    module = load_spec(ROOT / "specs" / "safety.rv")
    for robot, (mine, states) in labelled.items():
        report = run_check(module, ((None, s) for s in states), robot)
        got = {p.name: p.step for p in report.properties}
        for name, step in first_failures(mine).items():
            assert got[name] == step, (robot, name)


def test_check_command_round_trip(run):
    out, records = run
    mine = [r for r in records if r.robot == "G2"]
    result = CliRunner().invoke(main, [
        "check", str(ROOT / "specs" / "safety.rv"), "--trace", str(out / "run.mcap"),
        "--map", str(robot_map(out, "G2")), "--scenario", str(SCENARIO), "--format", "json"])
    report = json.loads(result.output)
    assert report["steps"] == len(mine)
    got = {p["property"]: p.get("step") for p in report["properties"]}
    for name, step in first_failures(mine).items():
        assert got[name] == step, name


def test_a_violation_round_trips(run, tmp_path):
    """A spec the run violates (G1 is inside the region it starts in): the
    step and time found in the MCAP are the run's."""
    out, records = run
    g1 = [r for r in records if r.robot == "G1"]
    region = sorted(g1[0].observation["inside"])[0]
    spec = tmp_path / "away.rv"
    spec.write_text(f"property AWAY = not inside({region}) or orientation > 400\n")
    result = CliRunner().invoke(main, [
        "check", str(spec), "--trace", str(out / "run.mcap"), "--map", str(robot_map(out, "G1")),
        "--scenario", str(SCENARIO), "--format", "json"])
    assert result.exit_code == 1
    (p,) = json.loads(result.output)["properties"]
    assert (p["step"], p["time"]) == (0, 0.0)


def test_mcap_holds_ros2_messages(run):
    from mcap.reader import make_reader

    out, _ = run
    with open(out / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics["/G1/odom"] == "nav_msgs/msg/Odometry"
    assert topics["/G3/verdicts/CA"] == "std_msgs/msg/Bool"
    assert topics["/G2/goal"] == "std_msgs/msg/String"
    assert {summary.schemas[c.schema_id].encoding for c in summary.channels.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert not [p for p in out.iterdir() if p.name.startswith(".mcap-")]


def test_mcap_carries_crcs_that_mcap_validates(run):
    """Every chunk's CRC, the data section's and the summary's are filled in, and mcap's
    own reader, validating CRCs, reads every message."""
    import struct
    import zlib

    from mcap.reader import make_reader

    out, records = run
    data = (out / "run.mcap").read_bytes()
    top = mcap_records(data)
    chunks = [(pos, n) for op, pos, n in top if op == 0x06]
    assert chunks
    for pos, _ in chunks:
        assert struct.unpack_from("<I", data, pos + 9 + 24)[0] != 0
    (end_at,) = [pos for op, pos, _ in top if op == 0x0F]
    assert struct.unpack_from("<I", data, end_at + 9)[0] == zlib.crc32(data[:end_at])
    assert struct.unpack_from("<I", data, len(data) - 8 - 4)[0] != 0
    with open(out / "run.mcap", "rb") as f:
        count = sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages())
    with open(out / "run.mcap", "rb") as f:  # the stream reader checks the data section's
        from mcap.stream_reader import StreamReader

        assert sum(1 for _ in StreamReader(f, validate_crcs=True).records) > count
    assert count == sum(2 + len(r.verdicts) for r in records) - sum(
        1 for i, r in enumerate(records) if r.goal is None or any(
            q.robot == r.robot and q.goal == r.goal for q in records[:i]))


@pytest.mark.parametrize("where, message", [
    ("chunk", "damaged MCAP file: the chunk's checksum does not match: its data are not "
              "those written"),
    ("index", "damaged MCAP file: the data section's checksum does not match"),
    ("summary", "damaged MCAP file: the summary's checksum does not match"),
])
def test_one_flipped_bit_is_damage(run, tmp_path, where, message):
    out, _ = run
    data = bytearray((out / "run.mcap").read_bytes())
    top = mcap_records(data)
    if where == "chunk":
        pos, n = next((pos, n) for op, pos, n in top if op == 0x06)
        at = pos + 9 + n - 100  # inside the chunk's records, past its header
    elif where == "index":
        at = next(pos for op, pos, _ in top if op == 0x07) + 9 + 3
    else:
        at = next(pos for op, pos, _ in top if op == 0x0B) + 9 + 1  # the statistics
    data[at] ^= 0x10
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    result = CliRunner().invoke(main, [
        "check", str(ROOT / "specs" / "safety.rv"), "--trace", str(damaged),
        "--map", str(robot_map(out, "G1")), "--scenario", str(SCENARIO)])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"{damaged}: error: {message}"), result.stderr
    assert "at byte offset" in result.stderr
