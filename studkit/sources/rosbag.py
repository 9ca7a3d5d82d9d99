"""ROS1 `.bag`, ROS2 bag folders and bare `.db3` / `.mcap` files, read through rosbags.

Only the profile's sonar and command topics are read. Hot types (PointCloud, Twist) are decoded
from their bytes with numpy (`studkit.sources.decode`); PointCloud2 and TwistStamped go through
rosbags' deserializer. The raw bytes of ROS1 bags and of indexed mcap storage are cut out of
their chunks in bulk (`studkit.sources.bulk`); anything else is read through
`AnyReader.messages()`. A ROS2 folder whose metadata promises messages the folder reader does not
yield is read again from its storage files; if they disagree too, the recording is refused.
"""

from __future__ import annotations

import sqlite3
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection
from rosbags.rosbag1 import ReaderError as Reader1Error
from rosbags.rosbag2 import ReaderError as Reader2Error
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore
from tqdm import tqdm

from studkit.errors import RecordingError
from studkit.profiles import Profile, normalise_msgtype
from studkit.sources.base import F32, F64, I8, ScanStatus, SourceInfo, Stream, TimeSource, distances
from studkit.sources.bulk import fast_read
from studkit.sources.decode import decode_pointcloud, decode_twist
from studkit.sources.hashing import sha256_source

SONAR_TYPES = frozenset({"sensor_msgs/msg/PointCloud", "sensor_msgs/msg/PointCloud2"})
CMD_TYPES = frozenset({"geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"})

_READ_ERRORS: tuple[type[BaseException], ...] = (
    AnyReaderError,
    Reader1Error,
    Reader2Error,
    SerdeError,
    struct.error,
    sqlite3.DatabaseError,
    EOFError,
    OSError,
    KeyError,
    IndexError,
    ValueError,
    AssertionError,
)


def bag_kind(path: Path) -> str:
    """`ros1`, `ros2-sqlite3` or `ros2-mcap` for a bag file or ROS2 folder."""
    if path.is_dir():
        files = [p.suffix for p in path.iterdir()]
        return "ros2-mcap" if ".mcap" in files else "ros2-sqlite3"
    return {".bag": "ros1", ".db3": "ros2-sqlite3", ".mcap": "ros2-mcap"}.get(
        path.suffix, "unknown"
    )


def default_typestore(path: Path) -> Typestore:
    """A typestore for bags that carry no message definitions."""
    return get_typestore(Stores.ROS1_NOETIC if path.suffix == ".bag" else Stores.ROS2_HUMBLE)


class _DefaultTypes:
    """Stands in for `default_typestore(path)` and builds it only if AnyReader asks for its
    types (a bag without message definitions): building one costs about 50 ms, and most bags
    carry their definitions. AnyReader only tests it for truth and reads `fielddefs`."""

    def __init__(self, path: Path) -> None:
        self._path = path

    def __bool__(self) -> bool:
        return True

    @property
    def fielddefs(self) -> Any:
        return default_typestore(self._path).fielddefs


def open_reader(path: Path) -> AnyReader:
    """An AnyReader for one bag, falling back to the default types of its kind."""
    return AnyReader([path], default_typestore=cast("Typestore", _DefaultTypes(path)))


@dataclass
class _Topic:
    """Raw bytes and log times of one topic, as read."""

    connections: list[Connection]
    msgtype: str
    raws: list[bytes]
    log_ns: list[int]
    msgs: list[Any] | None = None
    """Deserialized messages, only for types without a numpy decoder."""


@dataclass
class _Read:
    """Both topics of one recording as read, with the bag's time span."""

    sonar: _Topic
    cmd: _Topic
    is_ros1: bool
    start_ns: int
    end_ns: int


def _describe(reader: AnyReader) -> str:
    return ", ".join(f"{c.topic} [{c.msgtype}]" for c in reader.connections) or "none"


def _pick(
    reader: AnyReader, topic: str, allowed: frozenset[str], role: str, opt: str, path: str
) -> _Topic:
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        msg = (
            f"no {role} topic {topic} in this recording (topics: {_describe(reader)}); "
            f"pass {opt} or a --profile that names the right topic"
        )
        raise RecordingError(path, msg)
    types = {normalise_msgtype(c.msgtype) for c in conns}
    if len(types) != 1 or not types <= allowed:
        msg = (
            f"{role} topic {topic} has type {', '.join(sorted(types))}; "
            f"studkit reads {' or '.join(sorted(allowed))}"
        )
        raise RecordingError(path, msg)
    return _Topic(conns, types.pop(), [], [])


_HOT_TYPES = frozenset({"sensor_msgs/msg/PointCloud", "geometry_msgs/msg/Twist"})


def _has_big_endian(raws: Sequence[bytes]) -> bool:
    """True when any CDR message is big-endian (the numpy decoders read little-endian only)."""
    return any(len(raw) > 1 and raw[1] != 1 for raw in raws)


def _read_topics(
    path: Path, profile: Profile, spath: str, progress: bool
) -> tuple[_Read, dict[str, int]]:
    """Read both topics' raw messages (deserializing non-hot types) and the promised counts."""
    reader = open_reader(path)
    with reader:
        sonar = _pick(reader, profile.sonar_topic, SONAR_TYPES, "sonar", "--sonar-topic", spath)
        cmd = _pick(reader, profile.cmd_topic, CMD_TYPES, "command", "--cmd-topic", spath)
        by_conn: dict[int, _Topic] = {id(c): sonar for c in sonar.connections}
        by_conn.update({id(c): cmd for c in cmd.connections})
        conns = sonar.connections + cmd.connections
        bar = tqdm(
            total=sum(c.msgcount for c in conns),
            desc=Path(spath).name,
            unit="msg",
            disable=not progress,
            leave=False,
            mininterval=0.5,
        )
        with bar:
            fast = fast_read(reader, [sonar.connections, cmd.connections])
            if fast is not None:
                (sonar.raws, sonar.log_ns), (cmd.raws, cmd.log_ns) = fast
                bar.update(len(sonar.raws) + len(cmd.raws))
            else:
                for conn, ns, raw in reader.messages(connections=conns):
                    topic = by_conn[id(conn)]
                    topic.raws.append(raw)
                    topic.log_ns.append(ns)
                    if len(topic.raws) % 1024 == 0:
                        bar.update(1024)
        promised = {
            profile.sonar_topic: sum(c.msgcount for c in sonar.connections),
            profile.cmd_topic: sum(c.msgcount for c in cmd.connections),
        }
        for topic in (sonar, cmd):
            if topic.msgtype not in _HOT_TYPES or (reader.is2 and _has_big_endian(topic.raws)):
                topic.msgs = [reader.deserialize(raw, topic.msgtype) for raw in topic.raws]
        read = _Read(sonar, cmd, not reader.is2, reader.start_time, reader.end_time)
    return read, promised


def _storage_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix in {".db3", ".mcap"})


def _counts(read: _Read, profile: Profile) -> dict[str, int]:
    return {profile.sonar_topic: len(read.sonar.raws), profile.cmd_topic: len(read.cmd.raws)}


def _read_verified(path: Path, profile: Profile, spath: str, progress: bool) -> _Read:
    """Read, and check the yield against the counts the bag promises (metadata.yaml for a ROS2
    folder, the summary statistics of an mcap file): a shortfall is refused, never dropped."""
    read, promised = _read_topics(path, profile, spath, progress)
    got = _counts(read, profile)
    if got == promised:
        return read
    files = _storage_files(path) if path.is_dir() else []
    if len(files) == 1:
        read, _ = _read_topics(files[0], profile, spath, progress)
        got = _counts(read, profile)
        if got == promised:
            return read
    detail = "; ".join(f"{t}: {promised[t]} promised, {got[t]} read" for t in promised)
    what = "metadata.yaml promises" if path.is_dir() else "the bag's summary promises"
    msg = (
        f"{what} messages the storage does not yield ({detail}); "
        "the bag's index or metadata is inconsistent, re-record or reindex it"
    )
    raise RecordingError(spath, msg)


ROS1_MAGIC = b"#ROSBAG V2.0\n"


def _unreadable(path: Path, spath: str, err: BaseException) -> RecordingError:
    """The one-line error for a bag rosbags cannot read, saying what rosbags found wrong.

    A `.bag` that does not start with the ROS1 magic line is said to be no bag at all (rosbags
    reports some such files as a failure to decode UTF-8).
    """
    detail = str(err).strip() or type(err).__name__
    if path.is_file() and path.suffix == ".bag" and path.stat().st_size:
        with path.open("rb") as fh:
            if fh.read(len(ROS1_MAGIC)) != ROS1_MAGIC:
                detail = "not a ROS1 bag: it does not start with '#ROSBAG V2.0'"
    msg = f"cannot read as a ROS bag ({detail}); check the file is a complete, indexed bag"
    return RecordingError(spath, msg)


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + float(msg.header.stamp.nanosec) * 1e-9


def _pointcloud(msgs: Sequence[Any], n: int) -> tuple[F32, I8, F64]:
    """x, y of deserialized PointCloud messages (the path for big-endian CDR)."""
    m = len(msgs)
    ranges = np.full((m, n), np.nan, dtype=np.float32)
    status = np.full(m, ScanStatus.POINT_COUNT, dtype=np.int8)
    stamps = np.array([_stamp(x) for x in msgs], dtype=np.float64)
    for i, msg in enumerate(msgs):
        if len(msg.points) == n:
            xy = np.array([[p.x, p.y] for p in msg.points], dtype=np.float32)[None]
            d, st = distances(xy)
            ranges[i], status[i] = d[0], st[0]
    ranges[status != ScanStatus.OK] = np.nan
    return ranges, status, stamps


def _pointcloud2(msgs: Sequence[Any], n: int) -> tuple[F32, I8, F64]:
    """x, y of PointCloud2 messages (float32 or float64 fields) -> distances, status, stamps."""
    m = len(msgs)
    ranges = np.full((m, n), np.nan, dtype=np.float32)
    status = np.full(m, ScanStatus.MALFORMED, dtype=np.int8)
    stamps = np.array([_stamp(x) for x in msgs], dtype=np.float64)
    for i, msg in enumerate(msgs):
        fields = {f.name: f for f in msg.fields}
        if "x" not in fields or "y" not in fields:
            continue
        if msg.height * msg.width != n:
            status[i] = ScanStatus.POINT_COUNT
            continue
        order = ">" if msg.is_bigendian else "<"
        kinds = {7: "f4", 8: "f8"}
        if fields["x"].datatype not in kinds or fields["y"].datatype not in kinds:
            continue
        dtype = np.dtype(
            {
                "names": ["x", "y"],
                "formats": [order + kinds[fields[k].datatype] for k in ("x", "y")],
                "offsets": [fields["x"].offset, fields["y"].offset],
                "itemsize": msg.point_step,
            }
        )
        data = np.asarray(msg.data, dtype=np.uint8).tobytes()
        if len(data) < n * msg.point_step:
            continue
        pts = np.frombuffer(data, dtype=dtype, count=n)
        xy = np.stack([pts["x"], pts["y"]], axis=-1)[None]
        d, st = distances(xy)
        ranges[i] = d[0]
        status[i] = st[0]
    ranges[status != ScanStatus.OK] = np.nan
    return ranges, status, stamps


def _choose_time(stamps: F64, log_ns: Sequence[int], source: TimeSource) -> tuple[F64, int]:
    log: F64 = np.asarray(log_ns, dtype=np.int64).astype(np.float64) * 1e-9
    if source is TimeSource.LOG:
        return log, 0
    use_log = stamps == 0.0
    chosen: F64 = np.where(use_log, log, stamps)
    return chosen, int(use_log.sum())


def read_rosbag(
    path: Path,
    profile: Profile,
    *,
    recording: str,
    time_source: TimeSource = TimeSource.HEADER,
    display: str | None = None,
    progress: bool = False,
) -> Stream:
    """Read one bag (file or ROS2 folder) into a :class:`Stream` of scans and commands."""
    spath = display or str(path)
    if not path.exists():
        raise RecordingError(spath, "no such file or folder")
    try:
        read = _read_verified(path, profile, spath, progress)
        sonar, cmd, cdr = read.sonar, read.cmd, not read.is_ros1
        n = profile.n_sensors
        if sonar.msgs is None:
            ranges, status, stamps = decode_pointcloud(sonar.raws, n_points=n, cdr=cdr)
        elif sonar.msgtype == "sensor_msgs/msg/PointCloud":
            ranges, status, stamps = _pointcloud(sonar.msgs, n)
        else:
            ranges, status, stamps = _pointcloud2(sonar.msgs, n)
        if cmd.msgs is None:
            linear, angular, cstatus = decode_twist(cmd.raws, cdr=cdr)
            cmd_stamps = np.zeros(len(cmd.raws))
        else:
            stamped = cmd.msgtype == "geometry_msgs/msg/TwistStamped"
            twists = [m.twist if stamped else m for m in cmd.msgs]
            linear = np.array([t.linear.x for t in twists], dtype=np.float32)
            angular = np.array([t.angular.z for t in twists], dtype=np.float32)
            cstatus = np.zeros(len(twists), dtype=np.int8)
            cmd_stamps = (
                np.array([_stamp(m) for m in cmd.msgs], dtype=np.float64)
                if stamped
                else np.zeros(len(twists))
            )
        start, end = read.start_ns, read.end_ns
    except RecordingError:
        raise
    except _READ_ERRORS as err:
        raise _unreadable(path, spath, err) from err

    scan_time, fallbacks = _choose_time(stamps, sonar.log_ns, time_source)
    cmd_time, _ = _choose_time(cmd_stamps, cmd.log_ns, time_source)
    good_cmd = (cstatus == ScanStatus.OK) & np.isfinite(linear) & np.isfinite(angular)
    digest, size = sha256_source(path)
    info = SourceInfo(
        recording=recording,
        file=spath,
        kind=bag_kind(path),
        sha256=digest,
        bytes=size,
        messages={profile.sonar_topic: len(sonar.raws), profile.cmd_topic: len(cmd.raws)},
        topics={profile.sonar_topic: sonar.msgtype, profile.cmd_topic: cmd.msgtype},
        time_span=(start * 1e-9, end * 1e-9) if sonar.raws else (0.0, 0.0),
    )
    return Stream(
        info=info,
        scan_time=scan_time,
        scan_status=status,
        ranges=ranges,
        cmd_time=cmd_time[good_cmd],
        linear=linear[good_cmd],
        angular=angular[good_cmd],
        commands_rejected=int((~good_cmd).sum()),
        header_fallbacks=fallbacks,
    )


@dataclass(frozen=True)
class TopicSummary:
    topic: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class BagSummary:
    """What `studkit inspect` shows of one bag."""

    path: str
    kind: str
    topics: list[TopicSummary]
    start: float
    end: float

    @property
    def duration(self) -> float:
        return max(0.0, self.end - self.start)

    def fits(self, profile: Profile) -> bool:
        """True when the bag has the profile's sonar and command topics with readable types."""
        types = {t.topic: normalise_msgtype(t.msgtype) for t in self.topics}
        return (
            types.get(profile.sonar_topic) in SONAR_TYPES
            and types.get(profile.cmd_topic) in CMD_TYPES
        )


def inspect_bag(path: Path, *, display: str | None = None) -> BagSummary:
    """Topics, types, message counts and time span of a bag, without decoding messages."""
    spath = display or str(path)
    if not path.exists():
        raise RecordingError(spath, "no such file or folder")
    try:
        with open_reader(path) as reader:
            topics = [
                TopicSummary(c.topic, normalise_msgtype(c.msgtype), c.msgcount)
                for c in sorted(reader.connections, key=lambda c: c.topic)
            ]
            start, end = reader.start_time, reader.end_time
    except _READ_ERRORS as err:
        raise _unreadable(path, spath, err) from err
    empty = not any(t.count for t in topics)
    return BagSummary(
        spath, bag_kind(path), topics, 0.0 if empty else start * 1e-9, 0.0 if empty else end * 1e-9
    )
