"""ROS1 `.bag`, ROS2 bag folders and bare `.db3` / `.mcap` files, read through rosbags.

Only the profile's sonar and command topics are read. Hot types (PointCloud, Twist) are decoded
from their bytes with numpy (`studkit.sources.decode`); PointCloud2 and TwistStamped go through
rosbags' deserializer. The raw bytes of ROS1 bags and of indexed mcap storage come from
`_fast_read`, which uses rosbags' own index of the opened bag but cuts the messages out of each
chunk in bulk, in the order rosbags' `messages()` yields them; anything it does not handle
(sqlite3, per-message compression, unindexed mcap, a record it does not expect) is read through
`AnyReader.messages()`. A ROS2 folder whose metadata promises messages the folder reader does not
yield is read again from its storage files; if they disagree too, the recording is refused.
"""

from __future__ import annotations

import heapq
import sqlite3
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import numpy.typing as npt
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import ReaderError as Reader1Error
from rosbags.rosbag2 import ReaderError as Reader2Error
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.rosbag2.storage_mcap import decompress as mcap_decompress
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore
from tqdm import tqdm

from studkit.errors import RecordingError
from studkit.profiles import Profile, normalise_msgtype
from studkit.sources.base import F32, F64, I8, ScanStatus, SourceInfo, Stream, TimeSource, distances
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
            fast = _fast_read(reader, [sonar.connections, cmd.connections])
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


# ---------------------------------------------------------------- bulk raw reading

Raws = tuple[list[bytes], list[int]]
"""One group of connections' raw messages and log times (ns), in the order rosbags yields them."""


class _NoFastPathError(Exception):
    """Something the bulk readers do not handle: read through AnyReader.messages() instead."""


def _fast_read(reader: AnyReader, groups: list[list[Connection]]) -> list[Raws] | None:
    """Raw messages of each group of connections, or None to use AnyReader.messages().

    Any surprise (a layout not handled, a record that does not parse) gives None: the generic
    path then reads the bag, and raises rosbags' own error if the bag is damaged.
    """
    owners = {id(c.owner) for g in groups for c in g}
    if len(reader.readers) != 1 or len(owners) != 1:
        return None
    owner = next(c.owner for g in groups for c in g)
    try:
        if isinstance(owner, Reader1):
            return _ros1_raws(owner, groups)
        sources = _mcap_sources(owner, groups)
        return _mcap_raws(sources, len(groups))
    except Exception:  # any failure falls back to rosbags' reader
        return None


def _ros1_raws(bag: Reader1, groups: list[list[Connection]]) -> list[Raws]:
    """ROS1: index entries merged by time per group (as `Reader.messages`), cut chunk by chunk."""
    bio = bag.bio
    if bio is None:
        raise _NoFastPathError
    entries = [
        list(heapq.merge(*(bag.indexes[c.id] for c in g))) if len(g) > 1 else bag.indexes[g[0].id]
        for g in groups
    ]
    out: list[list[bytes]] = [[b""] * len(e) for e in entries]
    chunk_of = [np.fromiter((x.chunk_pos for x in e), np.int64, len(e)) for e in entries]
    offset_of = [np.fromiter((x.offset for x in e), np.int64, len(e)) for e in entries]
    positions = sorted({int(p) for arr in chunk_of for p in np.unique(arr)})
    for pos in positions:
        chunk = bag.chunks[pos]
        _ = bio.seek(chunk.datapos)
        packed = bio.read(chunk.datasize)
        if len(packed) != chunk.datasize:
            raise _NoFastPathError
        data = chunk.decompressor(packed)
        arr = np.frombuffer(data, dtype=np.uint8)
        for g, (where, offs) in enumerate(zip(chunk_of, offset_of, strict=True)):
            k = np.flatnonzero(where == pos)
            if not k.size:
                continue
            starts, lengths = _ros1_records(data, arr, offs[k])
            raws = out[g]
            for i, a, n in zip(k.tolist(), starts.tolist(), lengths.tolist(), strict=True):
                raws[i] = data[a : a + n]
    return [(out[g], [x.time for x in e]) for g, e in enumerate(entries)]


def _u32_at(arr: npt.NDArray[np.uint8], offsets: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    if offsets.size and (offsets.min() < 0 or offsets.max() + 4 > arr.size):
        raise _NoFastPathError
    out: npt.NDArray[np.int64] = (
        arr[offsets[:, None] + np.arange(4)].view("<u4").reshape(-1).astype(np.int64)
    )
    return out


def _ros1_records(
    data: bytes, arr: npt.NDArray[np.uint8], offsets: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(data start, data length) of the MSGDATA records at `offsets` of a chunk.

    Every record must have the first one's header layout, and its `op` field must say MSGDATA
    (2); anything else (a connection record where rosbags would skip ahead) is left to rosbags.
    """
    header_len = _u32_at(arr, offsets)
    h0 = int(header_len[0])
    if not (header_len == h0).all():
        raise _NoFastPathError
    first = int(offsets[0]) + 4
    header = data[first : first + h0]
    op_at = -1
    at = 0
    while at + 4 <= len(header):
        flen = int.from_bytes(header[at : at + 4], "little")
        field = header[at + 4 : at + 4 + flen]
        if field.startswith(b"op="):
            op_at = at + 4 + 3
        at += 4 + flen
    if op_at < 0 or at != len(header):
        raise _NoFastPathError
    ops = arr[offsets + 4 + op_at] if (offsets + 4 + op_at).max() < arr.size else None
    if ops is None or not (ops == 2).all():
        raise _NoFastPathError
    lengths = _u32_at(arr, offsets + 4 + h0)
    starts = offsets + 8 + h0
    if (starts + lengths).max() > arr.size:
        raise _NoFastPathError
    return starts, lengths


def _mcap_sources(
    owner: object, groups: list[list[Connection]]
) -> list[tuple[McapReader, dict[int, int]]]:
    """The mcap storages to read, each with {storage channel id: group}, as rosbags maps them."""
    if isinstance(owner, McapReader):
        return [(owner, {c.id: g for g, conns in enumerate(groups) for c in conns})]
    if not isinstance(owner, DirectoryReader) or owner.metadata.compression_mode == "message":
        raise _NoFastPathError
    wanted = [(g, c) for g, conns in enumerate(groups) for c in conns]
    sources: list[tuple[McapReader, dict[int, int]]] = []
    for storage in owner.storages:
        if not isinstance(storage, McapReader):
            raise _NoFastPathError
        cmap: dict[int, int] = {}
        for x in storage.connections:
            match = next(
                (
                    g
                    for g, y in wanted
                    if y.topic == x.topic
                    and y.msgtype == x.msgtype
                    and y.ext == x.ext
                    and (not x.digest or not y.digest or y.digest == x.digest)
                ),
                None,
            )
            if match is not None:
                cmap[x.id] = match
        sources.append((storage, cmap))
    return sources


_MCAP_RECORD = struct.Struct("<BQ")
_MCAP_MESSAGE = struct.Struct("<HIQ")
_U8_8 = np.arange(8)


def _u64_at(arr: npt.NDArray[np.uint8], offsets: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    if offsets.size and (offsets.min() < 0 or offsets.max() + 8 > arr.size):
        raise _NoFastPathError
    out: npt.NDArray[np.int64] = (
        arr[offsets[:, None] + _U8_8].view("<u8").reshape(-1).astype(np.int64)
    )
    return out


def _scan_records(data: bytes, start: int, stop: int) -> list[tuple[int, int]]:
    """(offset, size) of every record in data[start:stop], which must hold whole records."""
    out = []
    pos = start
    while pos < stop:
        _, size = _MCAP_RECORD.unpack_from(data, pos)
        out.append((pos, size))
        pos += 9 + size
    if pos != stop:
        raise _NoFastPathError
    return out


def _chunk_by_index(
    bio: Any, chunk: Any, data: bytes
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(channel, log time, record offset) of every message of a decompressed chunk, from the
    chunk's message indexes; checked to cover every message record a full scan would find."""
    arr = np.frombuffer(data, dtype=np.uint8)
    index_at = sorted(chunk.message_index_offsets.values())
    if not index_at:
        none = np.zeros(0, np.int64)
        return none, none, none
    _ = bio.seek(index_at[0])
    block = bio.read(chunk.message_index_length)
    if len(block) != chunk.message_index_length:
        raise _NoFastPathError
    offs: list[npt.NDArray[np.int64]] = []
    pos = 0
    while pos < len(block):
        op, size = _MCAP_RECORD.unpack_from(block, pos)
        if op == 0x07:
            n = int.from_bytes(block[pos + 11 : pos + 15], "little")
            pairs = np.frombuffer(block, dtype="<u8", count=n // 8, offset=pos + 15)
            offs.append(pairs[1::2].astype(np.int64))
        pos += 9 + size
    if pos != len(block):
        raise _NoFastPathError
    at = np.sort(np.concatenate(offs)) if offs else np.zeros(0, np.int64)
    if at.size:
        if int(at[-1]) + 31 > arr.size or (arr[at] != 0x05).any():
            raise _NoFastPathError
        size = _u64_at(arr, at + 1)
        if (size < 22).any():
            raise _NoFastPathError
        end = at + 9 + size
        # Whatever lies between indexed messages must be whole records, none of them a message.
        between = np.flatnonzero(end[:-1] != at[1:])
        gaps = [(0, int(at[0]))]
        gaps += list(zip(end[between].tolist(), at[between + 1].tolist(), strict=True))
        gaps.append((int(end[-1]), len(data)))
        for a, b in gaps:
            if b < a or any(data[p] == 0x05 for p, _ in _scan_records(data, a, b)):
                raise _NoFastPathError
    elif any(data[p] == 0x05 for p, _ in _scan_records(data, 0, len(data))):
        raise _NoFastPathError
    cid = arr[at[:, None] + np.arange(9, 11)].view("<u2").reshape(-1).astype(np.int64)
    log_time = _u64_at(arr, at + 15)
    return cid, log_time, at


def _mcap_raws(sources: list[tuple[McapReader, dict[int, int]]], n_groups: int) -> list[Raws]:
    """Indexed mcap: every chunk read once, messages ordered as `McapReader.messages` orders them
    (by log time, then chunk offset, then place in the chunk), storages one after the other."""
    out: list[Raws] = [([], []) for _ in range(n_groups)]
    for storage, cmap in sources:
        bio = storage.bio
        if bio is None or not storage.chunks:
            raise _NoFastPathError
        keys: list[list[npt.NDArray[np.int64]]] = [[] for _ in range(n_groups)]
        raws: list[list[bytes]] = [[] for _ in range(n_groups)]
        wanted = np.array(sorted(cmap), dtype=np.int64)
        group_of = np.array([cmap[int(c)] for c in wanted], dtype=np.int64)
        for chunk in storage.chunks:
            if not any(chunk.channel_count.get(cid, 0) for cid in cmap):
                continue
            _ = bio.seek(chunk.chunk_start_offset + 9 + 24)
            crc = int.from_bytes(bio.read(4), "little")
            _ = bio.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
            packed = bio.read(chunk.compressed_size)
            if len(packed) != chunk.compressed_size:
                raise _NoFastPathError
            data = mcap_decompress(packed, chunk.compression, chunk.uncompressed_size, crc)
            cid, log_time, at = _chunk_by_index(bio, chunk, data)
            sizes = _u64_at(np.frombuffer(data, dtype=np.uint8), at + 1)
            first, last = chunk.message_start_time, chunk.message_end_time
            keep = np.isin(cid, wanted) & (log_time >= first) & (log_time <= last)
            slot = np.searchsorted(wanted, cid[keep])
            groups = group_of[slot] if slot.size else slot
            for g in range(n_groups):
                sel = np.flatnonzero(keep)[groups == g]
                if not sel.size:
                    continue
                starts = (at[sel] + 31).tolist()
                stops = (at[sel] + 9 + sizes[sel]).tolist()
                raws[g].extend(data[a:b] for a, b in zip(starts, stops, strict=True))
                keys[g].append(
                    np.stack(
                        [log_time[sel], np.full(sel.size, chunk.chunk_start_offset), at[sel]],
                        axis=1,
                    )
                )
        for g in range(n_groups):
            if not keys[g]:
                continue
            k = np.concatenate(keys[g])
            order = np.lexsort((k[:, 2], k[:, 1], k[:, 0]))
            if (order == np.arange(order.size)).all():
                out[g][0].extend(raws[g])
            else:
                out[g][0].extend(raws[g][i] for i in order.tolist())
            out[g][1].extend(k[order, 0].tolist())
    return out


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
