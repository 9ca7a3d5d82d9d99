"""Write sonar scans and commands as a ROS bag through rosbags' writers.

Used by the demo, by the simulator's bag output and by the tests: the same topics and types as
the real robot, so written bags take the same path through `convert` as recorded ones.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore


class BagFormat(enum.StrEnum):
    ROS1 = "ros1"
    ROS2_MCAP = "ros2-mcap"
    ROS2_SQLITE3 = "ros2-sqlite3"


@dataclass(frozen=True)
class ScanMsg:
    """One sonar message: log time, header stamp (0 = none) and the (x, y) of each point."""

    log_ns: int
    stamp_ns: int
    points: Sequence[tuple[float, float]]


@dataclass(frozen=True)
class CmdMsg:
    """One command message: log time, header stamp (TwistStamped only), linear.x, angular.z."""

    log_ns: int
    linear: float
    angular: float
    stamp_ns: int = 0


def _time(store: Any, ns: int) -> Any:
    return store.types["builtin_interfaces/msg/Time"](
        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000
    )


def _header(store: Any, ns: int, frame: str, seq: int) -> Any:
    header = store.types["std_msgs/msg/Header"]
    if "seq" in header.__dataclass_fields__:  # ROS1 headers carry a sequence number
        return header(seq=seq, stamp=_time(store, ns), frame_id=frame)
    return header(stamp=_time(store, ns), frame_id=frame)


def _pointcloud(store: Any, msg: ScanMsg, seq: int) -> Any:
    p32 = store.types["geometry_msgs/msg/Point32"]
    return store.types["sensor_msgs/msg/PointCloud"](
        header=_header(store, msg.stamp_ns, "base_link", seq),
        points=[p32(x=float(x), y=float(y), z=0.0) for x, y in msg.points],
        channels=[],
    )


def _twist(store: Any, msg: CmdMsg, stamped: bool, seq: int) -> Any:
    vec = store.types["geometry_msgs/msg/Vector3"]
    twist = store.types["geometry_msgs/msg/Twist"](
        linear=vec(x=float(msg.linear), y=0.0, z=0.0),
        angular=vec(x=0.0, y=0.0, z=float(msg.angular)),
    )
    if not stamped:
        return twist
    return store.types["geometry_msgs/msg/TwistStamped"](
        header=_header(store, msg.stamp_ns, "base_link", seq), twist=twist
    )


def write_bag(
    path: Path,
    fmt: BagFormat,
    scans: Iterable[ScanMsg],
    cmds: Iterable[CmdMsg],
    *,
    sonar_topic: str = "/RosAria/sonar",
    cmd_topic: str = "/RosAria/cmd_vel",
    stamped_cmd: bool = False,
) -> Path:
    """Write a bag (a `.bag` file or a ROS2 folder) holding the scans and commands, by log time."""
    ros1 = fmt is BagFormat.ROS1
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    cmd_type = "geometry_msgs/msg/TwistStamped" if stamped_cmd else "geometry_msgs/msg/Twist"
    sonar_type = "sensor_msgs/msg/PointCloud"
    items: list[tuple[int, int, str, Any]] = [
        (m.log_ns, 0, sonar_type, _pointcloud(store, m, i)) for i, m in enumerate(scans)
    ]
    items += [(m.log_ns, 1, cmd_type, _twist(store, m, stamped_cmd, i)) for i, m in enumerate(cmds)]
    items.sort(key=lambda it: (it[0], it[1]))
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    writer: Any
    if ros1:
        writer = Writer1(path)
    else:
        plugin = StoragePlugin.MCAP if fmt is BagFormat.ROS2_MCAP else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        conns = {
            sonar_type: writer.add_connection(sonar_topic, sonar_type, typestore=store),
            cmd_type: writer.add_connection(cmd_topic, cmd_type, typestore=store),
        }
        for log_ns, _, msgtype, msg in items:
            writer.write(conns[msgtype], log_ns, serialize(msg, msgtype))
    return path
