"""Odometry and Bool messages read from their CDR bytes into stand-ins
(``bags.odometry_message``, ``bags.bool_message``) against rosbags' deserialiser and the
exact path's reads (``_field``, ``_convert``, ``_pose``): the same values wherever the
stand-in gives them, and None (the exact path) wherever rosbags refuses the message or
the exact path refuses a read; on whole bags, the steps and errors of the exact path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bagfiles import odometry, write_bag
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rvspec.check import bags

pytest.importorskip("rosbags")


def _store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


TS = _store()
ODOM = "nav_msgs/msg/Odometry"
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
texts = st.text(max_size=12)


def _message(t_ns, x, y, qz, qw, frame, child):
    msg = odometry(TS, t_ns, 0.0, 0.0, 0.0, 0.0, frame=frame)
    msg.child_frame_id = child
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = qz, qw
    return msg


def _source(field, convert=None, value=None):
    return bags.Source("k", "k", value, "/odom", tuple(field.split(".")), convert)


# fields and conversions a mapping may name on an Odometry (some of them refused by the
# exact path: a sub-message as a number, a Boolean of a float, the header, a covariance)
SOURCES = [_source("pose.pose.orientation", "compass_deg"), _source("twist.twist.linear", "norm"),
           _source("pose.pose.position.x"), _source("twist.twist.angular.z", "deg"),
           _source("pose.pose.orientation", "yaw_deg"), _source("pose.pose.position"),
           _source("twist.twist.linear.x", "bool"), _source("header.stamp.sec"),
           _source("pose.covariance.0"), _source("pose.pose.position.x", value="a"),
           _source("pose.pose.position.0"), _source("pose.pose.__class__")]
POSES = [None, ("pose", "pose"), ("pose",), ("twist", "twist"), ("pose", "pose", "position")]


def _exact(raw, sources, pose_field, msgtype=ODOM):
    """What the path without stand-ins reads: each source's value and the pose, or None
    where rosbags refuses the message or the exact path refuses a read."""
    try:
        msg = TS.deserialize_cdr(raw, msgtype)
    except Exception:  # noqa: BLE001 - any refusal
        return None
    try:
        out = []
        for s in sources:
            x = bags._convert(bags._field(msg, s.field), s.convert)
            if s.value is not None and not isinstance(x, bool):
                return None
            out.append(x)
        return out, (None if pose_field is None else bags._pose(bags._field(msg, pose_field)))
    except (AttributeError, IndexError, TypeError, ValueError):
        return None


def _fast(raw, sources, pose_field, read=bags.odometry_message):
    msg = read(raw)
    return None if msg is None else bags._stand_in_values(msg, sources, pose_field)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(t=st.integers(0, 2**31 - 1), x=floats, y=floats, qz=floats, qw=floats, frame=texts,
       child=texts, sources=st.lists(st.sampled_from(SOURCES), max_size=3),
       pose_field=st.sampled_from(POSES))
def test_a_stand_in_reads_what_rosbags_message_gives(t, x, y, qz, qw, frame, child, sources,
                                                     pose_field):
    raw = TS.serialize_cdr(_message(t * 1000, x, y, qz, qw, frame, child), ODOM)
    want = _exact(raw, sources, pose_field)
    got = _fast(raw, sources, pose_field)
    if got is not None:
        assert repr(got) == repr(want)  # (NaN equal to NaN)
    headless = not any(s.field[0] == "header" or "covariance" in s.field for s in sources)
    if want is not None and headless:
        assert got is not None  # a read rosbags' message gives, the stand-in gives too


@settings(max_examples=500, deadline=None)
@given(data=st.data(), frame=texts, child=texts)
def test_damaged_bytes_are_read_as_rosbags_reads_them_or_left_to_it(data, frame, child):
    """Cuts, extensions, overwritten bytes (string lengths, terminators, the
    encapsulation header): the stand-in gives rosbags' values or None, never others."""
    raw = bytearray(TS.serialize_cdr(_message(5, 1.5, -2.0, 0.3, 0.95, frame, child), ODOM))
    edit = data.draw(st.sampled_from(["cut", "extend", "poke", "poke-length"]))
    if edit == "cut":
        raw = raw[:data.draw(st.integers(0, len(raw)))]
    elif edit == "extend":
        raw += bytes(data.draw(st.integers(1, 16)))
    elif edit == "poke":
        at = data.draw(st.integers(0, len(raw) - 1))
        raw[at] = data.draw(st.integers(0, 255))
    else:  # a string's length field
        at = data.draw(st.sampled_from([12, 16 + ((len(frame.encode()) + 1 + 3) & -4)]))
        if at + 4 <= len(raw):
            raw[at:at + 4] = data.draw(st.integers(0, 2**32 - 1)).to_bytes(4, "little")
    raw = bytes(raw)
    sources = SOURCES[:4]
    got = _fast(raw, sources, ("pose", "pose"))
    if got is not None:
        assert repr(got) == repr(_exact(raw, sources, ("pose", "pose")))


@pytest.mark.parametrize("raw", [b"\x00\x01\x00\x00" + bytes([v]) + pad
                                 for v in (0, 1, 2, 255) for pad in (b"", b"\0" * 3, b"\0" * 4)]
                         + [b"\x00\x01\x00\x00", b"\x00\x00\x00\x00\x01",
                            b"\x01\x01\x00\x00\x01"])
def test_a_bool_stand_in_is_rosbags_bool(raw):
    sources = [_source("data", value="a"), _source("data")]
    got = _fast(raw, sources, None, bags.bool_message)
    want = _exact(raw, sources, None, "std_msgs/msg/Bool")
    assert got == want or (got is None and raw[:2] != b"\x00\x01")


def test_big_endian_and_nonstandard_definitions_take_the_exact_path(tmp_path):
    msg = _message(5, 1.0, 2.0, 0.0, 1.0, "map", "base")
    raw = bytearray(TS.serialize_cdr(msg, ODOM))
    raw[1] = 0  # big-endian encapsulation: rosbags reads it (as other values)
    assert bags.odometry_message(bytes(raw)) is None

    # a bag whose nav_msgs/msg/Odometry is another type of that name
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    own = get_typestore(Stores.EMPTY)
    own.register(get_types_from_msg("float64 x\nfloat64 y", ODOM))
    with Writer(tmp_path / "own", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/G1/odom", ODOM, typestore=own)
        w.write(c, 1, own.serialize_cdr(own.types[ODOM](x=1.0, y=2.0), ODOM))
    with AnyReader([tmp_path / "own"], default_typestore=TS) as reader:
        assert bags._stand_in_connections(reader, reader.connections) == {}


def _steps(path, mapping, scenario, direct: bool, monkeypatch, read=None):
    """The bag's steps, with poses read from bytes (``direct``; ``read`` counts the
    poses so read) or all through rosbags' deserialiser."""
    real = bags._stand_in_values

    def counted(*args):
        got = real(*args)
        if read is not None and got is not None:
            read.append(1)
        return got

    monkeypatch.setattr(bags, "_stand_in_values", counted if direct else lambda *a: None)
    try:
        return list(bags.bag_steps(str(path), bags.load_map(str(mapping)), str(scenario)))
    finally:
        monkeypatch.undo()


@pytest.mark.parametrize("kind", ["mcap", "sqlite3"])
def test_bag_steps_equal_with_and_without_reading_poses_from_bytes(tmp_path, kind,
                                                                   monkeypatch):
    """Two robots of the office scenario moving on their own paths (seeded, not the
    simulator's), one with a pose that is not finite midway (the exact path's error)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    scenario = root / "scenarios" / "office.yaml"
    rng = np.random.default_rng(7)
    msgs = []
    for k in range(60):
        t = k * 100_000_000
        for name, (x0, y0) in (("G1", (3.0, 3.0)), ("G2", (6.0, 4.0))):
            x, y = x0 + 0.1 * k + rng.normal(0, 0.05), y0 + rng.normal(0, 0.05)
            yaw = float(rng.uniform(-math.pi, math.pi))
            msgs.append((f"/{name}/odom", ODOM, t + (name == "G2"),
                         lambda ts, ros1, t=t, x=x, y=y, yaw=yaw:
                         odometry(ts, t, x, y, yaw, 1.0)))
    bag = write_bag(tmp_path / f"b-{kind}", kind, msgs)
    mapping = tmp_path / "map.yaml"
    mapping.write_text("robot: G1\nnamespace: /G1\npose: {topic: odom, field: pose.pose}\n")
    read = []
    fast = _steps(bag, mapping, scenario, True, monkeypatch, read)
    exact = _steps(bag, mapping, scenario, False, monkeypatch)
    assert len(fast) == 120 and fast == exact and len(read) == 120

    msgs[50] = (msgs[50][0], ODOM, msgs[50][2],
                lambda ts, ros1: odometry(ts, 2_500_000_000, math.inf, 0.0, 0.0, 1.0))
    bad = write_bag(tmp_path / f"bad-{kind}", kind, msgs)
    errors = []
    for direct in (True, False):
        with pytest.raises(bags.TraceError) as e:
            _steps(bad, mapping, scenario, direct, monkeypatch)
        errors.append(str(e.value))
    assert errors[0] == errors[1] and "not finite" in errors[0]
