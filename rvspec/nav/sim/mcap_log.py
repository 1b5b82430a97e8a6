"""A simulation run as an MCAP file of ROS 2 messages (``rvspec simulate --mcap FILE``).

Per robot ``R`` and control step, at the simulated time:
- ``/R/odom`` (nav_msgs/msg/Odometry, frame ``map``): the pose (x, y in the scenario's
  map units; the heading as a ROS yaw quaternion, counter-clockwise from +x), the
  velocity (linear.x = v, angular.z = the turn rate in rad/s, counter-clockwise);
- ``/R/verdicts/P`` (std_msgs/msg/Bool): whether the robot's safety monitor held
  property ``P`` at that step;
- ``/R/goal`` (std_msgs/msg/String): the location it heads for, when it changes.

Written with rosbags' MCAP writer (ros2msg schemas, CDR messages), which Foxglove opens
and ``rvspec check`` reads back (rvspec/check/bags.py). rosbags leaves MCAP's checksum
fields 0 ("none"); once it has closed the file, ``add_crcs`` fills in every chunk's CRC-32,
the data section's (DataEnd) and the summary's (Footer), so that a reader that checks them
(``rvspec check``, ``mcap``'s reader with ``validate_crcs``) finds any damaged byte. Read
back, e.g., with this mapping and ``--scenario`` to label the poses as the simulator did::

    robot: G1
    namespace: /G1
    pose: {topic: odom, field: pose.pose}
"""

from __future__ import annotations

import math
import shutil
import struct
import tempfile
import zlib
from pathlib import Path

_MAGIC = b"\x89MCAP0\r\n"


def add_crcs(path: str | Path) -> None:
    """Fill in the CRC-32 fields of an MCAP file written with them 0: each chunk's (over
    its uncompressed records), the DataEnd record's (every byte before it) and the
    Footer's (the summary section and the footer's fields before the CRC)."""
    path = Path(path)
    data = bytearray(path.read_bytes())
    if data[:8] != _MAGIC or data[-8:] != _MAGIC:
        raise ValueError(f"{path}: not an MCAP file")
    footer = len(data) - 8 - 29
    pos = 8
    while pos < footer:
        op, length = struct.unpack_from("<BQ", data, pos)
        body = pos + 9
        if op == 0x06:  # chunk: times, uncompressed size, crc, compression, records
            (n,) = struct.unpack_from("<I", data, body + 28)
            compression = bytes(data[body + 32:body + 32 + n])
            (size,) = struct.unpack_from("<Q", data, body + 32 + n)
            records = bytes(data[body + 40 + n:body + 40 + n + size])
            if compression == b"zstd":
                try:
                    from compression import zstd
                except ImportError:
                    from backports import zstd
                records = zstd.decompress(records)
            elif compression:
                raise ValueError(f"{path}: chunk compression {compression!r}")
            struct.pack_into("<I", data, body + 24, zlib.crc32(records))
        elif op == 0x0F:  # data end
            struct.pack_into("<I", data, body, zlib.crc32(data[:pos]))
        pos = body + length
    (summary_start,) = struct.unpack_from("<Q", data, footer + 9)
    crc = zlib.crc32(data[summary_start or footer:footer + 25])
    struct.pack_into("<I", data, footer + 25, crc)
    path.write_bytes(data)


class McapRecorder:
    """A simulation recorder (``record(StepRecord)``, ``close()``) writing MCAP."""

    def __init__(self, path: str | Path):
        try:
            from rosbags.rosbag2 import StoragePlugin, Writer
            from rosbags.typesys import Stores, get_typestore
        except ImportError:
            raise RuntimeError("writing MCAP needs rosbags: pip install 'rvspec[ros]'") from None
        self.path = Path(path)
        self.types = get_typestore(Stores.ROS2_HUMBLE)
        # rosbags writes a bag directory; its one .mcap file is moved to `path` at the end
        self.tmp = Path(tempfile.mkdtemp(prefix=".mcap-", dir=self.path.parent or "."))
        self.writer = Writer(self.tmp / "bag", version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.goals: dict[str, str | None] = {}

    def _write(self, topic: str, msgtype: str, t_ns: int, msg) -> None:
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.connections[topic] = self.writer.add_connection(
                topic, msgtype, typestore=self.types)
        self.writer.write(conn, t_ns, self.types.serialize_cdr(msg, msgtype))

    def record(self, rec) -> None:
        T = self.types.types
        t_ns = int(round(rec.time * 1e9))
        sec, nsec = divmod(t_ns, 1_000_000_000)
        g = "geometry_msgs/msg/"
        yaw = math.pi / 2 - math.radians(rec.heading_deg)
        pose = T[g + "Pose"](
            position=T[g + "Point"](x=float(rec.x), y=float(rec.y), z=0.0),
            orientation=T[g + "Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                            w=math.cos(yaw / 2)))
        twist = T[g + "Twist"](
            linear=T[g + "Vector3"](x=float(rec.v), y=0.0, z=0.0),
            angular=T[g + "Vector3"](x=0.0, y=0.0, z=-math.radians(rec.omega)))
        import numpy as np

        odom = T["nav_msgs/msg/Odometry"](
            header=T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id="map"),
            child_frame_id=rec.robot,
            pose=T[g + "PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T[g + "TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))
        self._write(f"/{rec.robot}/odom", "nav_msgs/msg/Odometry", t_ns, odom)
        for name, holds in rec.verdicts.items():
            self._write(f"/{rec.robot}/verdicts/{name}", "std_msgs/msg/Bool", t_ns,
                        T["std_msgs/msg/Bool"](data=bool(holds)))
        if rec.goal is not None and self.goals.get(rec.robot) != rec.goal:
            self.goals[rec.robot] = rec.goal
            self._write(f"/{rec.robot}/goal", "std_msgs/msg/String", t_ns,
                        T["std_msgs/msg/String"](data=str(rec.goal)))

    def close(self) -> None:
        if self.writer is None:
            return
        try:
            self.writer.close()
            (written,) = (self.tmp / "bag").glob("*.mcap")
            add_crcs(written)
            shutil.move(str(written), self.path)
        finally:
            self.writer = None
            shutil.rmtree(self.tmp, ignore_errors=True)
