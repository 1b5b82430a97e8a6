"""ROS bags and MCAP files as traces (rvspec/check/bags.py), written by rosbags' own
writers (ROS 2 with MCAP and sqlite3 storage, ROS 1), checked through the
command line: verdicts equal those of the same steps merged independently
here, and bad bags and mapping files give located errors."""

from __future__ import annotations

import json
import math

import pytest
from bagfiles import bool_msg, odom_msg, write_bag
from click.testing import CliRunner

from rvspec.check.run import run_check
from rvspec.cli import main
from rvspec.codegen.compile import load_spec_text

pytest.importorskip("rosbags")

SPEC = """
property E = 75 < orientation < 105
property S = historically[0:2] (speed < 3)
property C = never dangerously_close(obstacles)
property T = once[0s:0.2s] (speed > 0.5)
"""

MAP = """\
orientation: {topic: /odom, field: pose.pose.orientation, as: compass_deg}
speed: {topic: /odom, field: twist.twist.linear, as: norm}
dangerously_close(obstacles): {topic: /close, field: data}
"""


def scenario_messages(n=20, turn_at=10, fast_at=5, close_at=15):
    """Odometry every 0.1 s (compass heading 90, then 200 from ``turn_at``;
    speed 1, 5 at ``fast_at``), a Bool on /close after steps 0 and ``close_at``."""
    msgs, expected = [], []
    close = False
    for k in range(n):
        t = k * 100_000_000
        compass = 90.0 if k < turn_at else 200.0
        v = 5.0 if k == fast_at else 1.0
        msgs.append(("/odom", "nav_msgs/msg/Odometry", t,
                     odom_msg(t, 1.0, 2.0, math.radians(90.0 - compass), v)))
        expected.append({"time": t / 1e9, "orientation": compass, "speed": v,
                         "dangerously_close": frozenset({"obstacles"} if close else ())})
        if k in (0, close_at):
            close = k == close_at
            msgs.append(("/close", "std_msgs/msg/Bool", t + 50_000_000, bool_msg(close)))
            expected.append(dict(expected[-1], time=(t + 50_000_000) / 1e9,
                                 dangerously_close=frozenset({"obstacles"} if close else ())))
    return msgs, expected


def check(*args):
    result = CliRunner().invoke(main, ["check", *map(str, args), "--format", "json"])
    return result.exit_code, result.output


def expected_report(expected):
    module = load_spec_text(SPEC, "spec.rv")
    r = run_check(module, ((None, s) for s in expected), "x")
    return r.steps, {p.name: (p.holds, p.step, p.time) for p in r.properties}


@pytest.fixture
def files(tmp_path):
    (tmp_path / "spec.rv").write_text(SPEC)
    (tmp_path / "map.yaml").write_text(MAP)
    return tmp_path


@pytest.mark.parametrize("kind", ["mcap", "sqlite3", "ros1", "mcap-file", "db3-file"])
def test_bag_verdicts(files, kind):
    msgs, expected = scenario_messages()
    storage = {"mcap-file": "mcap", "db3-file": "sqlite3"}.get(kind, kind)
    path = write_bag(files / ("run.bag" if kind == "ros1" else "run"), storage, msgs)
    if kind.endswith("-file"):  # the storage file inside the bag directory, on its own
        path = next(path.glob("*.mcap" if storage == "mcap" else "*.db3"))
    code, out = check(files / "spec.rv", "--trace", path, "--map", files / "map.yaml")
    report = json.loads(out)
    steps, want = expected_report(expected)
    assert report["steps"] == steps == 22
    got = {p["property"]: (p["holds"], p.get("step"), p.get("time"))
           for p in report["properties"]}
    assert got == want
    assert not want["E"][0] and not want["S"][0] and not want["C"][0]
    assert code == 1


def test_predicate_absent_until_its_first_message_and_namespaces(files):
    msgs, _ = scenario_messages()
    msgs = [(f"/G1{t}", ty, ts, m) for t, ty, ts, m in msgs if t == "/odom"]
    msgs.append(("/G1/close", "std_msgs/msg/Bool", 1_550_000_000, bool_msg(True)))
    path = write_bag(files / "ns", "mcap", msgs)
    (files / "ns.yaml").write_text("namespace: G1\n" + MAP.replace("/odom", "odom")
                                   .replace("/close", "close"))
    code, out = check(files / "spec.rv", "--trace", path, "--map", files / "ns.yaml")
    got = {p["property"]: p for p in json.loads(out)["properties"]}
    assert got["C"]["step"] == 16 and got["C"]["time"] == pytest.approx(1.55)


@pytest.mark.parametrize("mapping, message", [
    ("orientation: {topic: /odom, field: pose.pose.orientation, as: radians}",
     "map.yaml: error: orientation.as: must be one of bool, number, deg, norm"),
    ("orientation: {topic: /odom}", "map.yaml: error: orientation: missing 'field'"),
    ("orientation: {topic: /odom, field: x, colour: red}",
     "map.yaml: error: orientation.colour: unknown key"),
    ("orientation: {topic: 3, field: x}", "orientation.topic: must be a non-empty string"),
    ("orientation: {topic: /odom, field: 'pose..x'}", "orientation.field: must be dotted"),
    ("- a\n- b", "must be a mapping from signal names"),
    ("orientation: [", "map.yaml:2:1: error: invalid YAML"),
])
def test_mapping_errors(files, mapping, message):
    msgs, _ = scenario_messages(n=3)
    path = write_bag(files / "run", "mcap", msgs)
    (files / "map.yaml").write_text(mapping + "\n")
    code, out = check(files / "spec.rv", "--trace", path, "--map", files / "map.yaml")
    assert code == 2 and message in out, out


@pytest.mark.parametrize("mapping, message", [
    (MAP.replace("/close", "/bump"), "error: the bag has no topic /bump (it has: /close, /odom)"),
    (MAP.replace("twist.twist.linear", "twist.twist.speed"),
     "error: topic /odom, message 1 (log time 0 s): a nav_msgs/msg/Odometry has no field "
     "'twist.twist.speed' (mapping speed.field)"),
    (MAP.replace("as: norm", "as: number"),
     "error: topic /odom, message 1 (log time 0 s): field 'twist.twist.linear' is not a "
     "number but a geometry_msgs/msg/Vector3 (mapping speed)"),
    (MAP.replace("field: data", "field: data, as: compass_deg"),
     "error: topic /close, message 1 (log time 0.05 s): field 'data' is not a quaternion"),
    (MAP.replace("dangerously_close(obstacles): {topic: /close, field: data}",
                 "dangerously_close(obstacles): {topic: /odom, field: twist.twist.linear.x}"),
     "topic /odom, message 1 (log time 0 s): field 'twist.twist.linear.x' must be a Boolean"),
])
def test_bag_errors_name_topic_and_message(files, mapping, message):
    msgs, _ = scenario_messages(n=3)
    path = write_bag(files / "run", "mcap", msgs)
    (files / "map.yaml").write_text(mapping)
    code, out = check(files / "spec.rv", "--trace", path, "--map", files / "map.yaml")
    assert code == 2 and message in out, out


def test_cli_misuse(files):
    msgs, _ = scenario_messages(n=3)
    path = write_bag(files / "run", "mcap", msgs)
    code, out = check(files / "spec.rv", "--trace", path)
    assert code == 2 and "needs --map FILE" in out
    (files / "t.jsonl").write_text("{}\n")
    code, out = check(files / "spec.rv", "--trace", files / "t.jsonl", "--map", files / "map.yaml")
    assert code == 2 and "--map and --scenario are for ROS bags" in out
    code, out = check(files / "spec.rv", "--trace", files / "none.mcap", "--map",
                      files / "map.yaml")
    assert code == 2 and "none.mcap" in out
    (files / "bad.mcap").write_bytes(b"not an mcap file")
    code, out = check(files / "spec.rv", "--trace", files / "bad.mcap", "--map",
                      files / "map.yaml")
    assert code == 2 and "bad.mcap: error: cannot read the bag" in out


def test_bag_all_and_explain(files):
    msgs, expected = scenario_messages()
    path = write_bag(files / "run", "mcap", msgs)
    code, out = check(files / "spec.rv", "--trace", path, "--map", files / "map.yaml",
                      "--all", "--explain")
    report = json.loads(out)
    _, want = expected_report(expected)
    for p in report["properties"]:
        if p["holds"]:
            continue
        first = p["violations"][0]
        assert first["from"] == p["step"] == want[p["property"]][1]
        assert sum(v["count"] for v in p["violations"]) == p["violating_steps"]
        proof = first["explanation"]
        assert (proof["step"], proof["value"]) == (p["step"], False)
        assert proof["location"].startswith(str(files / "spec.rv"))
    assert code == 1
