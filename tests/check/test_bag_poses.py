"""The poses of Odometry messages read from their CDR bytes (``bags.odometry_pose``)
against rosbags' deserialiser and ``bags._pose`` (the path without it): equal wherever
it gives a pose, and None wherever rosbags refuses the message or the pose is not
finite; on whole bags, the steps are those of the exact path."""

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


def _exact(raw):
    """What the path without odometry_pose gives: the pose, or None where rosbags
    refuses the message or _pose refuses the pose."""
    try:
        msg = TS.deserialize_cdr(raw, ODOM)
    except Exception:  # noqa: BLE001 - any refusal
        return None
    try:
        return bags._pose(bags._field(msg, ("pose", "pose")))
    except ValueError:
        return None


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(t=st.integers(0, 2**31 - 1), x=floats, y=floats, qz=floats, qw=floats, frame=texts,
       child=texts)
def test_a_pose_read_from_bytes_is_rosbags_pose(t, x, y, qz, qw, frame, child):
    raw = TS.serialize_cdr(_message(t * 1000, x, y, qz, qw, frame, child), ODOM)
    want = _exact(raw)
    got = bags.odometry_pose(raw)
    assert got == want or (got is None and want is None)
    if want is not None:
        assert got is not None  # no refusal of a message rosbags reads (with a finite pose)


@settings(max_examples=500, deadline=None)
@given(data=st.data(), frame=texts, child=texts)
def test_damaged_bytes_are_read_as_rosbags_reads_them_or_left_to_it(data, frame, child):
    """Cuts, extensions, overwritten bytes (string lengths, terminators, the
    encapsulation header): odometry_pose gives rosbags' pose or None, never another."""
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
    got = bags.odometry_pose(raw)
    if got is not None:
        assert got == _exact(raw)


def test_big_endian_and_nonstandard_definitions_take_the_exact_path(tmp_path):
    msg = _message(5, 1.0, 2.0, 0.0, 1.0, "map", "base")
    raw = bytearray(TS.serialize_cdr(msg, ODOM))
    raw[1] = 0  # big-endian encapsulation: rosbags reads it (as other values)
    assert bags.odometry_pose(bytes(raw)) is None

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
        args = (reader, reader.connections, {}, _MapStub(), object(), {})
        assert bags._direct_pose_connections(*args) == set()


class _MapStub:
    class pose:  # noqa: N801 - the shape of BagMap.pose
        topic, field = "/G1/odom", ("pose", "pose")


def _steps(path, mapping, scenario, direct: bool, monkeypatch, read=None):
    """The bag's steps, with poses read from bytes (``direct``; ``read`` counts the
    poses so read) or all through rosbags' deserialiser."""
    real = bags.odometry_pose

    def counted(raw):
        p = real(raw)
        if read is not None and p is not None:
            read.append(1)
        return p

    monkeypatch.setattr(bags, "odometry_pose", counted if direct else lambda raw: None)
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
