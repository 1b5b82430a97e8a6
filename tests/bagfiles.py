"""Writing small ROS bags with rosbags' own writers, for the tests."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def _types(ros1: bool):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def odometry(ts, t_ns: int, x: float, y: float, yaw: float, v: float, frame="map",
             ros1=False):
    T = ts.types
    sec, nsec = divmod(t_ns, 1_000_000_000)
    stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    header = (T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame) if ros1
              else T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame))
    g = "geometry_msgs/msg/"
    pose = T[g + "Pose"](position=T[g + "Point"](x=x, y=y, z=0.0),
                         orientation=T[g + "Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                        w=math.cos(yaw / 2)))
    twist = T[g + "Twist"](linear=T[g + "Vector3"](x=v, y=0.0, z=0.0),
                           angular=T[g + "Vector3"](x=0.0, y=0.0, z=0.0))
    return T["nav_msgs/msg/Odometry"](
        header=header, child_frame_id="base_link",
        pose=T[g + "PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T[g + "TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def write_bag(path: Path, kind: str, messages):
    """``messages``: (topic, msgtype, t_ns, make(typestore, ros1) -> message),
    in time order; ``kind``: "mcap" or "sqlite3" (ROS 2 directories), or "ros1"."""
    ros1 = kind == "ros1"
    ts = _types(ros1)
    if ros1:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
        serialize = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(path, version=9, storage_plugin=plugin)
        serialize = ts.serialize_cdr
    conns = {}
    with writer:
        for topic, msgtype, t_ns, make in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(conns[topic], t_ns, serialize(make(ts, ros1), msgtype))
    return path


def bool_msg(value: bool):
    return lambda ts, ros1: ts.types["std_msgs/msg/Bool"](data=value)


def odom_msg(t_ns, x, y, yaw, v):
    return lambda ts, ros1: odometry(ts, t_ns, x, y, yaw, v, ros1=ros1)


def mcap_records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, offset, length) of the top-level records of an MCAP file, read with struct
    (independently of rvspec's reader)."""
    import struct

    out, pos = [], 8
    while pos < len(data) - 8:
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((op, pos, length))
        pos += 9 + length
    return out
