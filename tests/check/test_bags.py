"""ROS bags and MCAP files as traces (rvspec/check/bags.py), written by rosbags' own
writers (ROS 2 with MCAP and sqlite3 storage, ROS 1), checked through the
command line: verdicts equal those of the same steps merged independently
here, and bad bags and mapping files give located errors."""

from __future__ import annotations

import json
import math

import pytest
from bagfiles import bool_msg, mcap_records, odom_msg, write_bag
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


# ---------------------------------------------------------------- damaged bags


def _mcap_file(files, n=6):
    msgs, _ = scenario_messages(n=n)
    k = len(list(files.glob("run*")))
    bag = write_bag(files / f"run{k}", "mcap", msgs)
    return next(bag.glob("*.mcap"))


def _damage(files, edit):
    """Check a copy of a rosbags-written MCAP (no checksums) changed by ``edit``."""
    import struct

    path = _mcap_file(files)
    data = bytearray(path.read_bytes())
    edit(data, mcap_records(data), struct)
    path.write_bytes(bytes(data))
    return path, check(files / "spec.rv", "--trace", path, "--map", files / "map.yaml")


def _chunk(records):
    return next((pos, length) for op, pos, length in records if op == 0x06)


def _first_message(data, records):
    """The file offset of the first message record in the first chunk (no compression)."""
    import struct

    pos, length = _chunk(records)
    at, end = pos + 49, pos + 9 + length
    while at < end:
        op, n = struct.unpack_from("<BQ", data, at)
        if op == 0x05:
            return at
        at += 9 + n
    raise AssertionError("no message in the chunk")


@pytest.mark.parametrize("edit, message", [
    # a length field of 3 GB: refused before anything is read
    (lambda d, r, s: s.pack_into("<Q", d, _chunk(r)[0] + 1, 3_000_000_000),
     "a record (opcode 0x06) of 3000000000 bytes runs past the end of the file"),
    (lambda d, r, s: s.pack_into("<Q", d, _chunk(r)[0] + 9 + 16, 3_000_000_000),
     "a chunk of 3000000000 bytes uncompressed"),
    (lambda d, r, s: s.pack_into("<Q", d, _chunk(r)[0] + 9 + 16, 2**64 - 1),
     "a chunk of 18446744073709551615 bytes uncompressed"),
    # a message's length inside the chunk
    (lambda d, r, s: s.pack_into("<Q", d, _first_message(d, r) + 1, 2**63),
     "runs past the end of its chunk"),
    # the summary's chunk index pointing elsewhere
    (lambda d, r, s: s.pack_into("<Q", d, next(p for o, p, _ in r if o == 0x08) + 9 + 16, 9),
     "the summary indexes a chunk at byte offset 9, where there is none"),
    (lambda d, r, s: d.__setitem__(slice(len(d) - 3, len(d)), b"\x00\x00\x00"),
     "it does not end with the MCAP magic bytes (cut short?)"),
])
def test_damaged_mcap_is_a_located_error(files, edit, message):
    import time
    import tracemalloc

    tracemalloc.start()
    start = time.perf_counter()
    path, (code, out) = _damage(files, edit)
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert code == 2, out
    assert out.startswith(f"{path}: error: damaged MCAP file: ") and message in out, out
    assert "at byte offset" in out
    assert seconds < 5 and peak < 64 * 2**20, (seconds, peak)


def test_a_message_with_a_changed_channel_or_time_is_not_dropped(files):
    """Without checksums a changed channel id or log time would drop the message from
    rosbags' reading without a word: it is damage."""
    path, (code, out) = _damage(files, lambda d, r, s: s.pack_into(
        "<H", d, _first_message(d, r) + 9, 77))
    assert code == 2 and "a message of channel 77, which is not defined before it" in out, out
    path, (code, out) = _damage(files, lambda d, r, s: s.pack_into(
        "<Q", d, _first_message(d, r) + 9 + 6, 10**18))
    assert code == 2 and "a message logged at 1000000000000000000 ns, outside its chunk's " \
        "time range [0, " in out, out


def test_a_damaged_db3_is_a_located_error(files):
    msgs, _ = scenario_messages()
    bag = write_bag(files / "run", "sqlite3", msgs)
    db3 = next(bag.glob("*.db3"))
    data = bytearray(db3.read_bytes())
    data[100:4096] = bytes(len(data[100:4096]))  # the sqlite header's page and schema
    db3.write_bytes(bytes(data))
    code, out = check(files / "spec.rv", "--trace", db3, "--map", files / "map.yaml")
    assert code == 2 and out.startswith(f"{db3}: error: cannot read the bag") and \
        "the sqlite3 database is damaged" in out, out


def test_a_cut_ros1_bag_is_a_located_error(files):
    msgs, _ = scenario_messages()
    bag = write_bag(files / "run.bag", "ros1", msgs)
    data = bag.read_bytes()
    for cut in (len(data) // 2, len(data) - 10, 13):
        bag.write_bytes(data[:cut])
        code, out = check(files / "spec.rv", "--trace", bag, "--map", files / "map.yaml")
        assert code == 2 and out.startswith(f"{bag}: error: cannot read the bag"), out


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_mcap_of_the_mcap_library_is_read(files, compression):
    """An MCAP file of another writer (the mcap library's: compressed chunks, message
    indexes, summary offsets, chunk and data-section CRCs) passes the checks and gives
    the verdicts of the same messages written by rosbags; one flipped byte in a chunk
    is damage."""
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    msgs, expected = scenario_messages()
    path = files / f"other-{compression}.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=2000, compression=CompressionType[compression.upper()],
                   enable_data_crcs=True)
        w.start(profile="ros2", library="test")
        channels = {}
        for topic, msgtype, t_ns, make in msgs:
            if topic not in channels:
                schema = w.register_schema(msgtype, "ros2msg",
                                           ts.generate_msgdef(msgtype)[0].encode())
                channels[topic] = w.register_channel(topic, "cdr", schema)
            w.add_message(channels[topic], t_ns, ts.serialize_cdr(make(ts, False), msgtype),
                          t_ns)
        w.finish()
    code, out = check(files / "spec.rv", "--trace", path, "--map", files / "map.yaml")
    report = json.loads(out)
    steps, want = expected_report(expected)
    assert report["steps"] == steps
    assert {p["property"]: (p["holds"], p.get("step"), p.get("time"))
            for p in report["properties"]} == want
    data = bytearray(path.read_bytes())
    chunk = next(pos for op, pos, _ in mcap_records(data) if op == 0x06)
    data[chunk + 200] ^= 0x01
    path.write_bytes(bytes(data))
    code, out = check(files / "spec.rv", "--trace", path, "--map", files / "map.yaml")
    assert code == 2 and f"{path}: error: damaged MCAP file: " in out, out
