"""ROS bags and MCAP files as traces, through ``rosbags`` (``rvspec[ros]``).

A mapping file (``--map signals.yaml``) says which topic and field gives which
signal the spec reads::

    namespace: /G1                   # optional: relative topics are resolved in it
    orientation: {topic: odom, field: pose.pose.orientation, as: compass_deg}
    speed: {topic: odom, field: twist.twist.linear, as: norm}
    dangerously_close(obstacles): {topic: close, field: data}   # a std_msgs/Bool
    # with --scenario: label this robot's poses as the simulator does
    robot: G1
    pose: {topic: odom, field: pose.pose}

Each key other than ``namespace``, ``robot`` and ``pose`` is a Boolean or
numeric signal, or ``p(value)``: the predicate ``p`` holds for ``value`` while
the field is true. ``as`` converts the field: ``bool``, ``number`` (the
default follows the field's type), ``deg`` (radians to degrees), ``norm`` (the
length of a vector), ``yaw_deg`` (a quaternion's yaw, counter-clockwise from
+x, [0, 360)) and ``compass_deg`` (the same heading as a compass: 0 along +y,
90 along +x, clockwise, as the simulator's ``orientation``).

Topics are merged by time: each distinct log time of a message on a mapped
topic is one step, at ``time`` = the log time in seconds, and every signal
holds the last value received. Steps start once every mapped Boolean and
numeric signal (and the pose) has had a message; a predicate holds for no
value before its first message. With a scenario (``--scenario``), the pose of
``robot`` and the poses of the scenario's other robots, read from the same
pose topic in their namespaces ``/<name>/``, are labelled by the simulator's
``Labeller`` into ``inside``, ``outside``, ``orientation`` and
``dangerously_close`` (and the numeric ``clearance`` when the spec reads it); entries
of the mapping replace those labels.

Errors name the mapping file and key path, or the bag, topic and message.
A damaged bag is an error, never an internal one: an MCAP file's records are checked
before rosbags reads it (rvspec/check/mcap_records.py: lengths against the file, chunk,
data and summary CRC-32s where the file has them), and every error rosbags, apsw or
sqlite3 raise is reported with the bag and the last topic and message read, or the byte
offset. sqlite3 and ROS 1 bags carry no checksums: damage that leaves them well-formed
is read as the values it spells (docs/security.md).
"""

from __future__ import annotations

import functools
import math
import operator
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rvspec.check.mcap_records import check_mcap
from rvspec.check.traces import split_pred_key
from rvspec.errors import TraceError, short_repr

BAG_SUFFIXES = (".mcap", ".db3", ".bag")
CONVERSIONS = ("bool", "number", "deg", "norm", "yaw_deg", "compass_deg")
_RESERVED = ("namespace", "robot", "pose")


def is_bag(path: str) -> bool:
    p = Path(path)
    return p.suffix.lower() in BAG_SUFFIXES or (p.is_dir() and (p / "metadata.yaml").exists())


@dataclass(frozen=True)
class Source:
    """One mapped signal: ``name`` (and ``value`` for ``p(value)``) from a field."""

    key: str  # the mapping's key, for messages
    name: str
    value: object  # the predicate's value; None for a signal
    topic: str
    field: tuple[str, ...]
    convert: str | None


@dataclass(frozen=True)
class BagMap:
    path: str
    sources: tuple[Source, ...]
    pose: Source | None
    robot: str | None
    namespace: str

    def topics(self) -> set[str]:
        return {s.topic for s in self.sources} | ({self.pose.topic} if self.pose else set())


def load_map(path: str) -> BagMap:
    """Read and validate a mapping file; errors carry the key path."""
    import yaml

    from rvspec.nav.model.safe_yaml import YamlInputError, decode, load_yaml

    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise TraceError(f"cannot read the mapping file: {e.strerror}", path) from None
    try:
        data = load_yaml(decode(raw))
    except YamlInputError as e:
        where = f"{e.path}: " if e.path else ""
        raise TraceError(f"invalid YAML: {where}{e.message}", path, e.line, e.column) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        raise TraceError(f"invalid YAML: {getattr(e, 'problem', None) or e}", path,
                         mark.line + 1 if mark else None,
                         mark.column + 1 if mark else None) from None
    if not isinstance(data, dict) or not data:
        raise TraceError("the mapping file must be a mapping from signal names to "
                         "{topic: ..., field: ...}", path)

    def fail(where, message):
        return TraceError(f"{where}: {message}", path)

    namespace = data.get("namespace", "")
    if not isinstance(namespace, str):
        raise fail("namespace", f"must be a topic namespace such as /G1, got {namespace!r}")
    namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
    robot = data.get("robot")
    if robot is not None and not isinstance(robot, str):
        raise fail("robot", f"must be a robot's name, got {robot!r}")

    def source(key, entry, name, value):
        if not isinstance(entry, dict):
            raise fail(key, "must be a mapping {topic: ..., field: ..., as: ...}")
        unknown = set(entry) - {"topic", "field", "as"}
        if unknown:
            raise fail(f"{key}.{sorted(unknown)[0]}", "unknown key (expected topic, field, as)")
        for k in ("topic", "field"):
            if k not in entry:
                raise fail(key, f"missing '{k}'")
            if not isinstance(entry[k], str) or not entry[k].strip():
                raise fail(f"{key}.{k}", f"must be a non-empty string, got {entry[k]!r}")
        convert = entry.get("as")
        if convert is not None and convert not in CONVERSIONS:
            raise fail(f"{key}.as", f"must be one of {', '.join(CONVERSIONS)}, got {convert!r}")
        topic = entry["topic"].strip()
        if not topic.startswith("/"):
            topic = f"{namespace}/{topic}"
        parts = tuple(entry["field"].strip().split("."))
        if any(not p.isidentifier() and not p.isdigit() for p in parts):
            raise fail(f"{key}.field", f"must be dotted field names such as pose.pose.position, "
                       f"got {entry['field']!r}")
        return Source(key, name, value, topic, parts, convert)

    sources = []
    for key, entry in data.items():
        if key in _RESERVED:
            continue
        if not isinstance(key, str):
            raise fail(repr(key), "a signal name must be a string")
        pred = split_pred_key(key) if "(" in key else None
        if pred is None and not key.isidentifier():
            raise fail(key, "must be a signal name or p(value)")
        name, value = pred if pred else (key, None)
        sources.append(source(key, entry, name, value))
    pose = source("pose", data["pose"], "pose", None) if "pose" in data else None
    return BagMap(path, tuple(sources), pose, robot, namespace)


# ---------------------------------------------------------------- values


def _field(msg, path: tuple[str, ...]):
    x = msg
    for p in path:
        if p.isdigit():
            x = x[int(p)]
        else:
            x = getattr(x, p)
    return x


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _convert(x, convert: str | None):
    """A field's value as the monitor reads it; ValueError with the reason."""
    if convert in ("yaw_deg", "compass_deg"):
        if not all(hasattr(x, k) for k in "xyzw"):
            raise ValueError("is not a quaternion (x, y, z, w)")
        yaw = math.degrees(_yaw(x))
        return (yaw if convert == "yaw_deg" else 90.0 - yaw) % 360.0
    if convert == "norm":
        if not all(hasattr(x, k) for k in "xyz"):
            raise ValueError("is not a vector (x, y, z)")
        return math.sqrt(x.x * x.x + x.y * x.y + x.z * x.z)
    if convert == "bool" or (convert is None and isinstance(x, bool)):
        if isinstance(x, bool):
            return x
        if isinstance(x, int) and x in (0, 1):
            return bool(x)
        raise ValueError(f"is not a Boolean: {x!r}")
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        try:
            x = x.item()  # numpy scalars
        except AttributeError:
            kind = getattr(x, "__msgtype__", type(x).__name__)
            raise ValueError(f"is not a number but a {kind}") from None
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ValueError(f"is not a number: {x!r}")
    x = float(x)
    if x != x:
        raise ValueError("is NaN")
    return math.degrees(x) if convert == "deg" else x


def _pose(msg):
    """(x, y, compass heading in radians) of a geometry_msgs Pose (or a message
    with one under ``pose``)."""
    if not hasattr(msg, "position") and hasattr(msg, "pose"):
        msg = msg.pose
    p, q = msg.position, msg.orientation
    x, y = float(p.x), float(p.y)
    heading = math.pi / 2 - _yaw(q)
    if not all(math.isfinite(v) for v in (x, y, heading)):
        raise ValueError("has a coordinate that is not finite")
    return x, y, heading


# Messages read from their CDR bytes without rosbags' deserialiser, into stand-ins that
# have the fields of the real message that are read here (floats, Booleans) and no other
ODOMETRY, BOOL = "nav_msgs/msg/Odometry", "std_msgs/msg/Bool"
_U32 = struct.Struct("<I")
_POSE_TWIST = struct.Struct("<7d288x6d")  # pose, its covariance (skipped), twist
# after the two strings (8-aligned): pose 7 doubles and a 36-double covariance, twist 6
# doubles and a 36-double covariance
_ODOMETRY_TAIL = 8 * (7 + 36 + 6 + 36)


class _Vector:
    __slots__ = ("x", "y", "z")

    def __init__(self, x, y, z):
        self.x, self.y, self.z = x, y, z


class _Quaternion:
    __slots__ = ("x", "y", "z", "w")

    def __init__(self, x, y, z, w):
        self.x, self.y, self.z, self.w = x, y, z, w


class _Pose:
    __slots__ = ("position", "orientation")

    def __init__(self, position, orientation):
        self.position, self.orientation = position, orientation


class _Twist:
    __slots__ = ("linear", "angular")

    def __init__(self, linear, angular):
        self.linear, self.angular = linear, angular


class _PoseWithCovariance:  # its covariance is not read from bytes: a path to it fails here
    __slots__ = ("pose",)

    def __init__(self, pose):
        self.pose = pose


class _TwistWithCovariance:
    __slots__ = ("twist",)

    def __init__(self, twist):
        self.twist = twist


class _Odometry:  # no header, child_frame_id: a path to them fails here
    __slots__ = ("pose", "twist")

    def __init__(self, pose, twist):
        self.pose, self.twist = pose, twist


class _Bool:
    __slots__ = ("data",)

    def __init__(self, data):
        self.data = data


def odometry_message(raw) -> _Odometry | None:
    """A standard nav_msgs/Odometry message in little-endian CDR as a stand-in with its
    pose and twist (floats), read from its bytes; None whenever rosbags' deserialiser
    might refuse the message or read it differently (big-endian, a string length out of
    range or without its terminator, a string not UTF-8, bytes missing, or more than
    CDR's 3 of padding after it): the caller then deserialises it with rosbags.

    Sound because it makes exactly the reads and checks of rosbags' generated
    deserialiser for that type (rosbags/serde/cdr.py): the header's stamp (two 4-byte
    ints), frame_id and child_frame_id (a uint32 length counting the NUL, which must be
    there, UTF-8 text), 8-byte alignment (from the end of the 4-byte encapsulation
    header), then the doubles in order (the covariances' too: their bytes must be
    there), and at the end at most 3 bytes left over. The caller uses it only for
    connections whose type definition is the standard one (the same definition
    digest), so the offsets are those of the type rosbags reads."""
    n = len(raw) - 4  # the data after the encapsulation header (offsets below are in it)
    if n < 16 or raw[0] != 0 or raw[1] != 1:
        return None
    p = 8  # after header.stamp: sec, nanosec
    for _ in range(2):  # header.frame_id, child_frame_id: 4-aligned, length, text, NUL
        p = (p + 3) & -4
        if p + 4 > n:
            return None
        end = p + 4 + _U32.unpack_from(raw, 4 + p)[0]
        if end <= p + 4 or end > n or raw[3 + end] != 0:
            return None
        text = bytes(raw[8 + p:3 + end])
        if not text.isascii():
            try:
                text.decode()
            except UnicodeDecodeError:
                return None
        p = end
    p = (p + 7) & -8
    if p + _ODOMETRY_TAIL > n or p + _ODOMETRY_TAIL + 3 < n:
        return None
    x, y, z, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz = _POSE_TWIST.unpack_from(raw, 4 + p)
    return _Odometry(
        _PoseWithCovariance(_Pose(_Vector(x, y, z), _Quaternion(qx, qy, qz, qw))),
        _TwistWithCovariance(_Twist(_Vector(vx, vy, vz), _Vector(wx, wy, wz))))


def bool_message(raw) -> _Bool | None:
    """A std_msgs/Bool in little-endian CDR, as rosbags reads it (one byte, any byte but
    0 true; at most 3 bytes after it), or None (the caller deserialises it)."""
    if not 5 <= len(raw) <= 8 or raw[0] != 0 or raw[1] != 1:
        return None
    return _Bool(raw[4] != 0)


_STAND_INS = {ODOMETRY: odometry_message, BOOL: bool_message}


def _stand_in_values(msg, sources, pose_field):
    """What the exact path reads from a message, from its stand-in: each source's
    converted value and the pose (``pose_field`` None: not read); None when any read
    fails there (the exact path then reads the real message, and says what is wrong).
    A field is read with ``attrgetter`` (the stand-ins have attributes only: a path
    with an index fails on them as ``_field`` fails there)."""
    try:
        out = []
        for s in sources:
            x = _convert(_getter(s.field)(msg), s.convert)
            if s.value is not None and not isinstance(x, bool):
                return None
            out.append(x)
        return out, (None if pose_field is None else _pose(_getter(pose_field)(msg)))
    except Exception:  # noqa: BLE001 - whatever it is, the exact path says it
        return None


@functools.cache
def _getter(field: tuple[str, ...]):
    return operator.attrgetter(".".join(field))


# ---------------------------------------------------------------- reading


def bag_steps(path: str, bag_map: BagMap, scenario: str | None = None, clearance: bool = False
              ) -> Iterator[tuple[None, dict]]:
    """(None, state) steps of a bag, merged by time as the module docstring says; with
    `clearance`, the scenario's labels include the numeric `clearance` signal."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise TraceError("reading ROS bags and MCAP needs rosbags: pip install 'rvspec[ros]'",
                         path) from None
    labeller = others_topics = None
    if scenario is not None:
        labeller, others_topics = _labelling(bag_map, scenario)
    elif bag_map.pose is not None:
        raise TraceError("pose: a pose is labelled through a scenario: give --scenario",
                         bag_map.path)
    wanted = bag_map.topics() | set(others_topics or {})
    by_topic: dict[str, list[Source]] = {}
    for s in bag_map.sources:
        by_topic.setdefault(s.topic, []).append(s)
    p = Path(path)
    if not p.exists():
        raise TraceError("cannot read trace: No such file or directory", path)
    for mcap in _mcap_files(p):
        check_mcap(mcap, path if mcap == p else str(mcap))
    try:
        reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as e:  # noqa: BLE001 - rosbags raises many kinds for a bad file
        raise TraceError(f"cannot read the bag: {_reason(e)}", path) from None
    try:
        present = {c.topic for c in reader.connections}
        for topic in sorted(bag_map.topics() - present):
            known = ", ".join(short_repr(t)[1:-1] for t in sorted(present)[:40]) or "none"
            more = f" and {len(present) - 40} more" if len(present) > 40 else ""
            raise TraceError(f"the bag has no topic {short_repr(topic)[1:-1]} (it has: "
                             f"{known}{more})", path)
        connections = [c for c in reader.connections if c.topic in wanted]
        yield from _merge(reader, connections, by_topic, bag_map, labeller, others_topics, path,
                          clearance)
    finally:
        try:
            reader.close()
        except Exception:  # noqa: BLE001, S110 - closing a damaged bag may fail too
            pass


def _mcap_files(p: Path) -> list[Path]:
    """The MCAP files rosbags will read for ``p`` (a file, or a bag directory)."""
    if p.is_dir():
        return sorted(p.glob("*.mcap"))
    return [p] if p.suffix.lower() == ".mcap" else []


def _reason(e: BaseException) -> str:
    """A reader's exception as a short message: what kind of damage, where if it says."""
    import sqlite3

    causes = [e]
    while len(causes) < 8:
        inner = causes[-1].__cause__ or causes[-1].__context__
        if inner is None:
            break
        causes.append(inner)
    def database(c):  # rosbags reads sqlite3 through apsw, or the standard library's module
        return isinstance(c, sqlite3.Error) or type(c).__module__.split(".")[0] == "apsw"

    root = next((c for c in causes if database(c)), e)
    text = str(root) or type(root).__name__
    if len(text) > 300:
        text = text[:300] + "..."
    if database(root):
        return f"the sqlite3 database is damaged or not a database ({text})"
    if isinstance(root, (MemoryError, OverflowError, RecursionError)):
        return f"a length or count in the file is out of range ({type(root).__name__}: {text})"
    if type(root).__name__ in ("ReaderError", "AnyReaderError", "DeserializationError"):
        return text
    return f"{type(root).__name__}: {text}"


def _guarded(messages, path: str, counts: dict):
    """``reader.messages()``, its errors located after the last message read."""
    last = None
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except Exception as e:  # noqa: BLE001 - rosbags raises many kinds for a bad file
            where = "before its first message" if last is None else (
                f"after message {counts[last[0]]} of topic {last[0]} "
                f"(log time {last[1] / 1e9:g} s)")
            raise TraceError(f"cannot read the bag {where}: {_reason(e)}", path) from None
        last = (item[0].topic, item[1])
        yield item


def _labelling(bag_map: BagMap, scenario_path: str):
    from rvspec.nav.model.scenario import load_scenario
    from rvspec.nav.model.world import World
    from rvspec.nav.trajectory.labelling import Labeller

    if bag_map.pose is None or bag_map.robot is None:
        raise TraceError("with --scenario the mapping needs 'robot' (its name in the "
                         "scenario) and 'pose' ({topic: ..., field: ...})", bag_map.path)
    scenario = load_scenario(scenario_path)
    robots = {r.name: r for r in scenario.robots}
    if bag_map.robot not in robots:
        raise TraceError(f"robot: the scenario has no robot {bag_map.robot!r} (it has: "
                         f"{', '.join(robots)})", bag_map.path)
    me = robots[bag_map.robot]
    labeller = Labeller(World.from_scenario(scenario), me.radius, scenario.planner.safety_margin)
    # the other robots' poses: the same topic name in their own namespaces
    relative = bag_map.pose.topic[len(bag_map.namespace):] if bag_map.namespace and \
        bag_map.pose.topic.startswith(bag_map.namespace + "/") else bag_map.pose.topic
    others = {f"/{r.name}{relative}": r.radius for r in scenario.robots if r is not me}
    return labeller, others


def _stand_in_connections(reader, connections) -> dict:
    """Connection id -> (the reader of its messages' stand-ins (``_STAND_INS``), its
    topic), for the ROS 2 connections of a type there whose definition in the bag (with
    its nested types) has the digest of the ROS 2 Humble one."""
    if not getattr(reader, "is2", False):
        return {}
    from rosbags.typesys import Stores, get_typestore

    standard = get_typestore(Stores.ROS2_HUMBLE)
    out = {}
    for name, read in _STAND_INS.items():
        try:
            if reader.typestore.generate_msgdef(name)[1] != standard.generate_msgdef(name)[1]:
                continue
        except Exception:  # noqa: BLE001, S112 - a bag without the type, or a definition rosbags refuses
            continue
        out.update({c.id: (read, c.topic) for c in connections if c.msgtype == name})
    return out


def _merge(reader, connections, by_topic, bag_map, labeller, others_topics, path, clearance=False):
    values: dict[str, object] = {}  # signal -> last value
    preds: dict[str, dict] = {}  # predicate -> {value: holds}
    needed = {s.name for s in bag_map.sources if s.value is None}
    pose = None
    other_poses: dict[str, tuple] = {}
    counts: dict[str, int] = {}
    pending_time = None

    def state_at(t_ns):
        state = {}
        if labeller is not None:
            others = [(x, y, others_topics[topic]) for topic, (x, y, _) in other_poses.items()]
            state.update(labeller.observe(pose[0], pose[1], pose[2], others, clearance))
        state.update(values)
        for name, table in preds.items():
            state[name] = frozenset(v for v, holds in table.items() if holds)
        state["time"] = t_ns / 1e9
        return state

    def ready():
        return needed <= values.keys() and (labeller is None or pose is not None)

    # connections whose messages are read from their bytes, into stand-ins: the reader,
    # the sources on the topic, the pose's field if the topic gives a labelled pose
    stand_ins = {
        ident: (read, tuple(by_topic.get(topic, ())), bag_map.pose.field if labeller is not None
                and (topic == bag_map.pose.topic or topic in others_topics) else None)
        for ident, (read, topic) in _stand_in_connections(reader, connections).items()}
    for conn, t_ns, raw in _guarded(reader.messages(connections=connections), path, counts):
        topic = conn.topic
        index = counts[topic] = counts.get(topic, 0) + 1
        if pending_time is not None and t_ns != pending_time and ready():
            yield None, state_at(pending_time)
        pending_time = t_ns
        plan = stand_ins.get(conn.id)
        if plan is not None:
            read, sources, pose_field = plan
            msg = read(raw)
            got = None if msg is None else _stand_in_values(msg, sources, pose_field)
            if got is not None:
                for s, x in zip(sources, got[0], strict=True):
                    if s.value is None:
                        values[s.name] = x
                    else:
                        preds.setdefault(s.name, {})[s.value] = x
                if pose_field is not None:
                    if topic == bag_map.pose.topic:
                        pose = got[1]
                    else:
                        other_poses[topic] = got[1]
                continue

        def bad(message, topic=topic, index=index, t_ns=t_ns):
            return TraceError(f"topic {topic}, message {index} (log time {t_ns / 1e9:g} s): "
                              f"{message}", path)

        try:
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as e:  # noqa: BLE001 - a corrupt message
            raise bad(f"cannot decode the {conn.msgtype} message: {_reason(e)}") from None
        for s in by_topic.get(topic, ()):
            try:
                x = _field(msg, s.field)
            except (AttributeError, IndexError, TypeError):
                raise bad(f"a {conn.msgtype} has no field {'.'.join(s.field)!r} "
                          f"(mapping {s.key}.field)") from None
            try:
                x = _convert(x, s.convert)
            except ValueError as e:
                raise bad(f"field {'.'.join(s.field)!r} {e} (mapping {s.key})") from None
            if s.value is None:
                values[s.name] = x
            else:
                if not isinstance(x, bool):
                    raise bad(f"field {'.'.join(s.field)!r} must be a Boolean to give "
                              f"{s.key} (mapping {s.key})")
                preds.setdefault(s.name, {})[s.value] = x
        if labeller is not None and (topic == bag_map.pose.topic or topic in others_topics):
            try:
                p = _pose(_field(msg, bag_map.pose.field))
            except (AttributeError, IndexError, TypeError):
                raise bad(f"field {'.'.join(bag_map.pose.field)!r} is not a pose "
                          "(position, orientation) (mapping pose.field)") from None
            except ValueError as e:
                raise bad(f"the pose {e}") from None
            if topic == bag_map.pose.topic:
                pose = p
            else:
                other_poses[topic] = p
    if pending_time is not None and ready():
        yield None, state_at(pending_time)
