"""A simulation run as an MCAP file of ROS 2 messages (``rvspec simulate --mcap FILE``).

Per robot ``R`` and control step, at the simulated time:
- ``/R/odom`` (nav_msgs/msg/Odometry, frame ``map``): the pose (x, y in the scenario's
  map units; the heading as a ROS yaw quaternion, counter-clockwise from +x), the
  velocity (linear.x = v, angular.z = the turn rate in rad/s, counter-clockwise);
- ``/R/verdicts/P`` (std_msgs/msg/Bool): whether the robot's safety monitor held
  property ``P`` at that step;
- ``/R/goal`` (std_msgs/msg/String): the location it heads for, when it changes.

Written with rosbags' MCAP writer (ros2msg schemas, CDR messages), which Foxglove opens
and ``rvspec check`` reads back (rvspec/check/bags.py), e.g. with this mapping and
``--scenario`` to label the poses as the simulator did::

    robot: G1
    namespace: /G1
    pose: {topic: odom, field: pose.pose}
"""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path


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
            shutil.move(str(written), self.path)
        finally:
            self.writer = None
            shutil.rmtree(self.tmp, ignore_errors=True)
