"""Test-side generator of recordings with known ground truth and planted defects.

Everything here is independent of the studkit code under test: the p3dx poses are copied from
SPEC.md's table, distances, pairing, segments and instances are recomputed with plain numpy and
Python integers (nanoseconds, so decisions are exact). Bags are written through rosbags' writers
(PointCloud via `studkit.sources.bagwriter.write_bag`, PointCloud2 by our own writer).
"""

from __future__ import annotations

import bisect
import itertools
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from studkit.sources.bagwriter import BagFormat, CmdMsg, ScanMsg, write_bag

F32 = npt.NDArray[np.float32]

SONAR_TOPIC = "/RosAria/sonar"
CMD_TOPIC = "/RosAria/cmd_vel"

# SPEC.md section 1: x, y in millimetres, heading in degrees (ARIA p3dx.p).
P3DX_POSES_MM: tuple[tuple[int, int, int], ...] = (
    (69, 136, 90),
    (114, 119, 50),
    (148, 78, 30),
    (166, 27, 10),
    (166, -27, -10),
    (148, -78, -30),
    (114, -119, -50),
    (69, -136, -90),
    (-157, -136, -90),
    (-203, -119, -130),
    (-237, -78, -150),
    (-255, -27, -170),
    (-255, 27, 170),
    (-237, 78, 150),
    (-203, 119, 130),
    (-157, 136, 90),
)
N_SENSORS = 16
RANGE_MIN = 0.15
RANGE_MAX = 5.0

T0_NS = 64 * 10**9
"""Recordings start at 64 s: times below 114 s keep every 1/128 s grid time exact in float64."""
PERIOD_NS = 100_000_000
GRID_NS = 7_812_500  # 1/128 s
TIE_OFFSET_NS = 31_250_000  # 1/32 s: a tie scan sits exactly midway between two commands
PAUSE_NS = 1_000_000_000

REASONS = ("duplicate_timestamp", "malformed", "no_command", "non_finite", "point_count")


def sensor_xyh() -> tuple[
    npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]
]:
    """Mount x, y (metres) and heading (radians) of the 16 sonars, from SPEC.md."""
    arr = np.array(P3DX_POSES_MM, dtype=np.float64)
    return arr[:, 0] / 1000.0, arr[:, 1] / 1000.0, np.radians(arr[:, 2])


def centre_distance(r: float | npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Distance from the robot centre of the point `r` metres along each sensor's heading."""
    x, y, h = sensor_xyh()
    return np.asarray(np.hypot(x + r * np.cos(h), y + r * np.sin(h)), dtype=np.float64)


def bounds() -> tuple[F32, F32]:
    """Per-sensor (lower, upper) bounds of a centre distance, float32."""
    return (
        centre_distance(RANGE_MIN).astype(np.float32),
        centre_distance(RANGE_MAX).astype(np.float32),
    )


def echo_points(r: npt.NDArray[np.float64]) -> F32:
    """(16, 2) float32 points of echoes at ranges `r` along each sensor's axis."""
    x, y, h = sensor_xyh()
    return np.stack([x + r * np.cos(h), y + r * np.sin(h)], axis=-1).astype(np.float32)


def point_distance(points: F32) -> F32:
    """Paper Eq. 1: sqrt(x^2 + y^2) in float64 from float32 coordinates, rounded to float32."""
    p = points.astype(np.float64)
    return np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2).astype(np.float32)


@dataclass
class Scan:
    log_ns: int
    stamp_ns: int  # 0: no header stamp (falls back to log time)
    points: F32  # (k, 2)


@dataclass
class Cmd:
    log_ns: int
    linear: float  # float32-representable
    angular: float
    stamp_ns: int = 0  # TwistStamped only


@dataclass(frozen=True)
class Defects:
    """How many of each defect to plant (0 = none)."""

    no_command: int = 0  # length of one stretch of scans with no command within 0.1 s
    point_count: int = 0
    non_finite: int = 0
    pauses: int = 0  # 1 s pauses in the scans (commands keep coming)
    clamp_high: int = 0  # points beyond 5 m
    clamp_low: int = 0  # points closer than 0.15 m
    zero_stamps: int = 0
    duplicates: int = 0
    ties: int = 0  # scans exactly midway between two commands
    bad_cmds: int = 0  # commands with a non-finite value
    zero_cmd_stamps: int = 0  # TwistStamped commands with a zero stamp
    backwards: bool = False


ALL_DEFECTS = Defects(
    no_command=7,
    point_count=3,
    non_finite=4,
    pauses=1,
    clamp_high=5,
    clamp_low=3,
    zero_stamps=4,
    duplicates=2,
    ties=3,
    bad_cmds=2,
)


@dataclass
class Recording:
    """One recording's messages, plus what was planted where."""

    name: str
    scans: list[Scan]
    cmds: list[Cmd]
    stamped_cmd: bool = False
    planted: dict[str, int] = field(default_factory=dict)
    tie_scans: list[int] = field(default_factory=list)


def _f32(v: float) -> float:
    return float(np.float32(v))


def make_recording(
    name: str,
    n_scans: int = 300,
    *,
    seed: int = 0,
    defects: Defects = Defects(),
    stamped_cmd: bool = False,
    cmd_period_ns: int = PERIOD_NS,
) -> Recording:
    """A p3dx recording at 10 Hz with commands at about 10 Hz and the given defects planted."""
    rng = np.random.default_rng(seed)
    n = n_scans
    # Disjoint scan indices for every per-scan defect: those that reject a scan or break a
    # segment in the first half, those that keep it (ties, clamps, zero stamps) in the second.
    first = list(rng.permutation(np.arange(min(60, n // 3), n // 2)))
    second = list(rng.permutation(np.arange(n // 2, n - 10)))
    taken: set[int] = set()

    def pick(count: int, pool: list[Any], spacing: int = 3) -> list[int]:
        out: list[int] = []
        while len(out) < count:
            k = int(pool.pop())
            if all(abs(k - t) > spacing for t in taken):
                out.append(k)
                taken.add(k)
        return sorted(out)

    stretch: list[int] = []
    if defects.no_command:
        a = 20
        stretch = list(range(a, a + defects.no_command))
        taken.update(range(a - 3, a + defects.no_command + 3))
    pause_at = pick(defects.pauses, first, 8)
    bad_count = pick(defects.point_count, first)
    bad_finite = pick(defects.non_finite, first)
    dups = pick(defects.duplicates, first, 4)
    back = pick(1, first) if defects.backwards else []
    zero = pick(defects.zero_stamps, second)
    ties = pick(defects.ties, second, 4)
    clamp_scans = pick(max(defects.clamp_high, defects.clamp_low), second)

    # Stamps: 10 Hz with +-3 ms jitter, shifted by a pause; log 2-9 ms after the stamp.
    stamps: list[int] = []
    shift = 0
    for k in range(n):
        if k in pause_at:
            shift += PAUSE_NS
        jitter = int(rng.integers(-3_000_000, 3_000_000))
        stamps.append(T0_NS + 500_000_000 + k * PERIOD_NS + shift + jitter)
    for k in ties:
        stamps[k] = round(stamps[k] / GRID_NS) * GRID_NS
    logs = [s + int(rng.integers(2_000_000, 9_000_000)) for s in stamps]
    for k in back:
        stamps[k] = stamps[k - 1] - 50_000_000

    ranges = rng.uniform(0.3, 4.6, size=(n, N_SENSORS))
    points: list[F32] = [echo_points(ranges[k]) for k in range(n)]
    for i, k in enumerate(bad_count):
        extra = 1 if i % 2 else -1
        r = rng.uniform(0.3, 4.6, size=N_SENSORS + 1)
        points[k] = echo_points(r[:N_SENSORS])
        points[k] = (
            points[k][: N_SENSORS + extra] if extra < 0 else np.vstack([points[k], points[k][:1]])
        )
    for i, k in enumerate(bad_finite):
        p = points[k].copy()
        p[i % N_SENSORS, i % 2] = (np.nan, np.inf, -np.inf)[i % 3]
        points[k] = p
    for i in range(defects.clamp_high):
        k, s = clamp_scans[i], (3 * i + 1) % N_SENSORS
        r = ranges[k].copy()
        r[s] = 6.0 + i
        points[k] = echo_points(r)
        ranges[k] = r
    for i in range(defects.clamp_low):
        k, s = clamp_scans[i], (3 * i + 2) % N_SENSORS
        r = ranges[k].copy()
        r[s] = 0.05
        points[k] = echo_points(r)
        ranges[k] = r
    scans = [Scan(logs[k], 0 if k in zero else stamps[k], points[k]) for k in range(n)]

    # Commands every `cmd_period_ns`, their phase drifting over +-0.45 periods against the scans.
    end_ns = stamps[-1] + 200_000_000
    cmd_t: list[int] = []
    j = 0
    while True:
        t = (
            T0_NS
            + 500_000_000
            + j * cmd_period_ns
            + int(0.45 * cmd_period_ns * math.sin(j / 23.0))
            + int(rng.integers(-2_000_000, 2_000_000))
        )
        if t > end_ns:
            break
        cmd_t.append(t)
        j += 1
    placed: list[int] = []

    def place(*times: int) -> None:
        nonlocal cmd_t
        cmd_t = [t for t in cmd_t if all(abs(t - p) > 10_000_000 for p in times)]
        placed.extend(times)

    if stretch:
        lo = stamps[stretch[0]] - 105_000_000
        hi = stamps[stretch[-1]] + 105_000_000
        cmd_t = [t for t in cmd_t if not lo < t < hi]
        place(stamps[stretch[0] - 1] - 30_000_000, stamps[stretch[-1] + 1] + 30_000_000)
    for k in ties:
        cmd_t = [t for t in cmd_t if abs(t - stamps[k]) > 60_000_000]
        place(stamps[k] - TIE_OFFSET_NS, stamps[k] + TIE_OFFSET_NS)
    cmd_t += placed
    cmd_t.sort()
    cmds: list[Cmd] = []
    for t in cmd_t:
        lat = int(rng.integers(1_000_000, 4_000_000)) if stamped_cmd else 0
        cmds.append(
            Cmd(
                log_ns=t + lat,
                linear=_f32(rng.uniform(-0.2, 0.7)),
                angular=_f32(rng.uniform(-1.0, 1.0)),
                stamp_ns=t if stamped_cmd else 0,
            )
        )
    # Extra commands with a non-finite value (dropped), 10 ms after a good one, away from ties.
    avoid = [stamps[k] for k in ties] + [stamps[k] for k in stretch]

    def clear(idx: int) -> bool:
        t = cmds[idx].log_ns
        return all(abs(t - a) > 400_000_000 for a in avoid)

    spots = [i for i in range(len(cmds) // 3, len(cmds) - 5) if clear(i)]
    for i in range(defects.bad_cmds):
        c = cmds[spots[17 * i]]
        bad = Cmd(c.log_ns + 10_000_000, c.linear, math.nan if i % 2 else math.inf, 0)
        if stamped_cmd:
            bad.stamp_ns = c.stamp_ns + 10_000_000
        cmds.append(bad)
    if stamped_cmd:
        for i in range(defects.zero_cmd_stamps):
            cmds[spots[17 * i + 5]].stamp_ns = 0
    cmds.sort(key=lambda c: c.log_ns)
    # A duplicate is the previous scan published again 1 ms later (an extra message), so the
    # only thing that breaks its segment is the rejected scan between two good neighbours.
    for k in sorted(dups, reverse=True):
        prev = scans[k - 1]
        scans.insert(k, Scan(prev.log_ns + 1_000_000, prev.stamp_ns, prev.points.copy()))
    ties = [k + sum(1 for d in dups if d <= k) for k in ties]
    planted = {
        "no_command": len(stretch),
        "point_count": len(bad_count),
        "non_finite": len(bad_finite),
        "pauses": len(pause_at),
        "clamp_high": defects.clamp_high,
        "clamp_low": defects.clamp_low,
        "zero_stamps": len(zero),
        "duplicate_timestamp": len(dups),
        "ties": len(ties),
        "bad_cmds": defects.bad_cmds,
        "zero_cmd_stamps": defects.zero_cmd_stamps if stamped_cmd else 0,
    }
    return Recording(name, scans, cmds, stamped_cmd, planted, ties)


# ---------------------------------------------------------------- writing bags


def write_recording(
    rec: Recording,
    path: Path,
    fmt: BagFormat,
    *,
    pointcloud2: bool = False,
    sonar_topic: str = SONAR_TOPIC,
    cmd_topic: str = CMD_TOPIC,
) -> Path:
    """Write `rec` as a ROS1 `.bag` or a ROS2 folder (PointCloud through studkit's bagwriter)."""
    if not pointcloud2:
        return write_bag(
            path,
            fmt,
            [
                ScanMsg(s.log_ns, s.stamp_ns, [(float(x), float(y)) for x, y in s.points])
                for s in rec.scans
            ],
            [CmdMsg(c.log_ns, c.linear, c.angular, c.stamp_ns) for c in rec.cmds],
            sonar_topic=sonar_topic,
            cmd_topic=cmd_topic,
            stamped_cmd=rec.stamped_cmd,
        )
    return _write_pointcloud2(rec, path, fmt, sonar_topic, cmd_topic)


def write_bare(rec: Recording, path: Path, fmt: BagFormat, **kw: Any) -> Path:
    """Write a ROS2 bag and keep only its storage file (`.db3` or `.mcap`) at `path`."""
    folder = path.parent / f".{path.stem}-folder"
    write_recording(rec, folder, fmt, **kw)
    storage = next(p for p in folder.iterdir() if p.suffix in {".db3", ".mcap"})
    storage.rename(path)
    shutil.rmtree(folder)
    return path


def _time(store: Any, ns: int) -> Any:
    return store.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(store: Any, ns: int, seq: int) -> Any:
    header = store.types["std_msgs/msg/Header"]
    if "seq" in header.__dataclass_fields__:
        return header(seq=seq, stamp=_time(store, ns), frame_id="sonar_frame")
    return header(stamp=_time(store, ns), frame_id="sonar_frame")


def _cloud2(store: Any, scan: Scan, seq: int) -> Any:
    """PointCloud2 with float32 x, y, z and 4 bytes of padding per point (point_step 16)."""
    k = len(scan.points)
    rec = np.zeros(k, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("pad", "<f4")])
    rec["x"] = scan.points[:, 0]
    rec["y"] = scan.points[:, 1]
    rec["z"] = 0.25
    rec["pad"] = 12345.0
    pf = store.types["sensor_msgs/msg/PointField"]
    fields = [pf(name=nm, offset=4 * i, datatype=7, count=1) for i, nm in enumerate("xyz")]
    return store.types["sensor_msgs/msg/PointCloud2"](
        header=_header(store, scan.stamp_ns, seq),
        height=1,
        width=k,
        fields=fields,
        is_bigendian=False,
        point_step=16,
        row_step=16 * k,
        data=np.frombuffer(rec.tobytes(), dtype=np.uint8),
        is_dense=False,
    )


def _write_pointcloud2(
    rec: Recording, path: Path, fmt: BagFormat, sonar_topic: str, cmd_topic: str
) -> Path:
    ros1 = fmt is BagFormat.ROS1
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    sonar_type = "sensor_msgs/msg/PointCloud2"
    cmd_type = "geometry_msgs/msg/TwistStamped" if rec.stamped_cmd else "geometry_msgs/msg/Twist"
    vec = store.types["geometry_msgs/msg/Vector3"]
    items: list[tuple[int, int, bytes]] = []
    for i, s in enumerate(rec.scans):
        items.append((s.log_ns, 0, bytes(serialize(_cloud2(store, s, i), sonar_type))))
    for i, c in enumerate(rec.cmds):
        twist = store.types["geometry_msgs/msg/Twist"](
            linear=vec(x=c.linear, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=c.angular)
        )
        msg = (
            store.types[cmd_type](header=_header(store, c.stamp_ns, i), twist=twist)
            if rec.stamped_cmd
            else twist
        )
        items.append((c.log_ns, 1, bytes(serialize(msg, cmd_type))))
    items.sort(key=lambda it: (it[0], it[1]))
    writer: Any
    if ros1:
        writer = Writer1(path)
    else:
        plugin = StoragePlugin.MCAP if fmt is BagFormat.ROS2_MCAP else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        conns = [
            writer.add_connection(sonar_topic, sonar_type, typestore=store),
            writer.add_connection(cmd_topic, cmd_type, typestore=store),
        ]
        for log_ns, which, raw in items:
            writer.write(conns[which], log_ns, raw)
    return path


def rewrite_with_mcap_library(src: Path, dst: Path, index: str, chunk_size: int) -> Path:
    """Re-write a rosbags mcap with the `mcap` package's writer (as rosbag2's C++ plugin lays
    files out: channels and schemas inside chunks, CRCs, zstd), with or without indexes."""
    from mcap.writer import CompressionType, IndexType
    from mcap.writer import Writer as McapWriter
    from rosbags.highlevel import AnyReader

    with AnyReader([src]) as reader:
        storage: Any = reader.connections[0].owner
        schemas = {s.name: s for s in storage.schemas.values()}
        raws = [(ns, c.topic, c.msgtype, bytes(raw)) for c, ns, raw in reader.messages()]
    kinds = {
        "all": IndexType.ALL,
        "chunk": IndexType.CHUNK,
        "none": IndexType.NONE,
    }
    with dst.open("wb") as fh:
        writer: Any = McapWriter(
            fh,
            chunk_size=chunk_size,
            compression=CompressionType.ZSTD,
            index_types=kinds[index],
            use_summary_offsets=index != "none",
            use_statistics=index != "none",
        )
        writer.start(profile="ros2", library="studkit-tests")
        channels: dict[str, int] = {}
        for _, topic, msgtype, _ in raws:
            if topic not in channels:
                s = schemas[msgtype]
                sid = writer.register_schema(name=s.name, encoding=s.encoding, data=s.data.encode())
                channels[topic] = writer.register_channel(
                    topic=topic,
                    message_encoding="cdr",
                    schema_id=sid,
                    metadata={"offered_qos_profiles": ""},
                )
        for i, (ns, topic, _, raw) in enumerate(raws):
            writer.add_message(channels[topic], log_time=ns, data=raw, publish_time=ns, sequence=i)
        writer.finish()
    return dst


# ---------------------------------------------------------------- expected results


@dataclass
class Expected:
    """What a conversion of one recording must give, computed by hand from the ground truth."""

    recording: str
    scans_read: int
    rejected: dict[str, int]
    header_fallbacks: int
    commands_read: int
    commands_rejected: int
    clamped_low: int
    clamped_high: int
    scan_t_ns: list[int]  # time of every scan read
    scan_reason: list[str | None]  # None = accepted
    raw_ranges: F32  # (scans, 16) unclamped distances, NaN where not decodable
    t_ns: list[int]  # accepted samples
    ranges: F32  # (m, 16) clamped
    linear: F32
    angular: F32
    bias_ns: list[int]
    scan_index: list[int]
    cmd_index: list[int]  # index into the good commands
    segment: list[int]
    ends: list[int]
    inst_segment: list[int]
    good_cmd_t_ns: list[int]

    @property
    def accepted(self) -> int:
        return len(self.t_ns)

    @property
    def t(self) -> npt.NDArray[np.float64]:
        return np.array([ns / 10**9 for ns in self.t_ns], dtype=np.float64)

    @property
    def bias(self) -> F32:
        return np.array([b / 10**9 for b in self.bias_ns], dtype=np.float64).astype(np.float32)

    @property
    def n_segments(self) -> int:
        return len(set(self.segment))

    @property
    def ids(self) -> list[str]:
        return [f"{self.recording}/{e}" for e in self.ends]

    def window(self, end: int, length: int) -> list[int]:
        return list(range(end - length + 1, end + 1))


class GeneratorError(AssertionError):
    """The generated data has a decision too close to a threshold: change the seed."""


def _on_grid(*ns: int) -> bool:
    return all(v % GRID_NS == 0 for v in ns)


def expect(
    rec: Recording,
    *,
    recording: str | None = None,
    sync: str = "nearest",
    tolerance: float = 0.1,
    max_gap: float = 0.15,
    length: int = 48,
    stride: int = 1,
    time_source: str = "header",
) -> Expected:
    """Accepted samples, rejections, segments and instances of `rec`, by SPEC.md sections 2-3."""
    tol_ns = round(tolerance * 10**9)
    gap_ns = round(max_gap * 10**9)
    lo, hi = bounds()
    header = time_source == "header"

    def scan_time(s: Scan) -> int:
        return s.stamp_ns if header and s.stamp_ns != 0 else s.log_ns

    def cmd_time(c: Cmd) -> int:
        if rec.stamped_cmd and header and c.stamp_ns != 0:
            return c.stamp_ns
        return c.log_ns

    good = [c for c in rec.cmds if math.isfinite(c.linear) and math.isfinite(c.angular)]
    ct = [cmd_time(c) for c in good]
    if any(b < a for a, b in itertools.pairwise(ct)):
        raise GeneratorError("command times go backwards")
    st = [scan_time(s) for s in rec.scans]
    fallbacks = sum(1 for s in rec.scans if header and s.stamp_ns == 0)

    rejected = dict.fromkeys(REASONS, 0)
    reasons: list[str | None] = []
    raw = np.full((len(rec.scans), N_SENSORS), np.nan, dtype=np.float32)
    acc_t: list[int] = []
    acc_r: list[F32] = []
    acc_cmd: list[int] = []
    acc_bias: list[int] = []
    acc_idx: list[int] = []
    low = high = 0
    for i, s in enumerate(rec.scans):
        reason: str | None = None
        d = None
        if len(s.points) != N_SENSORS:
            reason = "point_count"
        else:
            d = point_distance(s.points)
            if not np.isfinite(d).all():
                reason = "non_finite"
            else:
                raw[i] = d
        if reason is None and i > 0 and st[i] == st[i - 1]:
            reason = "duplicate_timestamp"
        j = -1
        if reason is None:
            t = st[i]
            k = bisect.bisect_left(ct, t)
            if sync == "hold":
                j = bisect.bisect_right(ct, t) - 1
                if j >= 0 and abs(t - ct[j]) < 1000 and not _on_grid(t, ct[j]):
                    raise GeneratorError(f"scan {i} nearly coincides with a command")
            else:
                prev = t - ct[k - 1] if k > 0 else None
                nxt = ct[k] - t if k < len(ct) else None
                if prev is not None and (nxt is None or prev <= nxt):
                    j = k - 1
                elif nxt is not None:
                    j = k
                if prev is not None and nxt is not None:
                    if prev == nxt and not _on_grid(t, ct[k - 1], ct[k]):
                        raise GeneratorError(f"accidental tie at scan {i}")
                    if prev != nxt and abs(prev - nxt) < 1000:
                        raise GeneratorError(f"near tie at scan {i}")
            if j < 0:
                reason = "no_command"
            else:
                b = t - ct[j]
                if abs(abs(b) - tol_ns) < 1000:
                    raise GeneratorError(f"scan {i}: bias too close to the tolerance")
                if abs(b) >= tol_ns:
                    reason = "no_command"
        reasons.append(reason)
        if reason is not None:
            rejected[reason] += 1
            continue
        assert d is not None
        low += int((d < lo).sum())
        high += int((d > hi).sum())
        acc_r.append(np.minimum(np.maximum(d, lo), hi))
        acc_t.append(st[i])
        acc_cmd.append(j)
        acc_bias.append(st[i] - ct[j])
        acc_idx.append(i)

    segment: list[int] = []
    seg = 0
    for m in range(len(acc_t)):
        if m > 0:
            step = acc_t[m] - acc_t[m - 1]
            if abs(step - gap_ns) < 1000:
                raise GeneratorError("a step too close to max_gap")
            if step > gap_ns or acc_idx[m] != acc_idx[m - 1] + 1:
                seg += 1
        segment.append(seg)
    ends: list[int] = []
    inst_seg: list[int] = []
    start = 0
    while start < len(segment):
        stop = start
        while stop < len(segment) and segment[stop] == segment[start]:
            stop += 1
        m = stop - start
        if m >= length:
            for q in range((m - length) // stride + 1):
                ends.append(start + length - 1 + q * stride)
                inst_seg.append(segment[start])
        start = stop

    ranges = np.array(acc_r, dtype=np.float32).reshape(-1, N_SENSORS)
    return Expected(
        recording=recording or rec.name,
        scans_read=len(rec.scans),
        rejected=rejected,
        header_fallbacks=fallbacks,
        commands_read=len(rec.cmds),
        commands_rejected=len(rec.cmds) - len(good),
        clamped_low=low,
        clamped_high=high,
        scan_t_ns=st,
        scan_reason=reasons,
        raw_ranges=raw,
        t_ns=acc_t,
        ranges=ranges,
        linear=np.array([good[j].linear for j in acc_cmd], dtype=np.float32),
        angular=np.array([good[j].angular for j in acc_cmd], dtype=np.float32),
        bias_ns=acc_bias,
        scan_index=acc_idx,
        cmd_index=acc_cmd,
        segment=segment,
        ends=ends,
        inst_segment=inst_seg,
        good_cmd_t_ns=ct,
    )


# ---------------------------------------------------------------- splits, by SPEC.md section 5

SPLIT_NAMES = ("train", "validation", "test")


def block_split(
    exp: Expected,
    *,
    seed: int,
    block_size: int,
    ratios: tuple[float, float, float] = (0.8, 0.1, 0.1),
    length: int = 48,
) -> dict[int, str | None]:
    """Split of each instance (by end) under `block`; None for one dropped for leakage."""
    import hashlib

    out: dict[int, str | None] = {}
    kept: dict[str, set[int]] = {s: set() for s in SPLIT_NAMES}
    position = 0
    for n, (end, seg) in enumerate(zip(exp.ends, exp.inst_segment, strict=True)):
        position = 0 if n == 0 or exp.inst_segment[n - 1] != seg else position + 1
        block = position // block_size
        key = f"{seed}/{exp.recording}/{seg}/{block}".encode()
        u = int.from_bytes(hashlib.sha256(key).digest()[:8], "big") / 2**64
        split = "test"
        if u < ratios[0]:
            split = "train"
        elif u < ratios[0] + ratios[1]:
            split = "validation"
        window = set(exp.window(end, length))
        if any(window & kept[o] for o in SPLIT_NAMES if o != split):
            out[end] = None
        else:
            kept[split] |= window
            out[end] = split
    return out


# ---------------------------------------------------------------- reading a written dataset


@dataclass
class Rows:
    """Every row of every shard of a dataset, as numpy arrays."""

    split: list[str]
    instance_id: list[str]
    recording: list[str]
    segment: npt.NDArray[np.int32]
    end: npt.NDArray[np.int64]
    time: npt.NDArray[np.float64]
    timestamps: npt.NDArray[np.float64]
    ranges: F32
    linear: F32
    angular: F32
    sync_bias: F32
    domain: list[str]

    def __len__(self) -> int:
        return len(self.instance_id)

    def where(self, recording: str) -> npt.NDArray[np.int64]:
        """Row positions of one recording, ordered by end."""
        pos = np.array([i for i, r in enumerate(self.recording) if r == recording], dtype=np.int64)
        return pos[np.argsort(self.end[pos], kind="stable")] if pos.size else pos


def _flat(col: Any, *shape: int, dtype: type[np.generic]) -> npt.NDArray[Any]:
    arr = col.combine_chunks()
    for _ in shape:
        arr = arr.flatten()
    return np.asarray(arr.to_numpy(zero_copy_only=False), dtype=dtype).reshape(-1, *shape)


def read_rows(root: Path, *, length: int = 48, n_sensors: int = N_SENSORS) -> Rows:
    """Read the shards listed in dataset.json (checking rows, bytes and sha256 on the way)."""
    import hashlib
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = json.loads((root / "dataset.json").read_text("utf-8"))
    tables: list[Any] = []
    splits: list[str] = []
    for split in SPLIT_NAMES:
        for shard in meta["splits"][split]["shards"]:
            path = root / shard["path"]
            data = path.read_bytes()
            assert len(data) == shard["bytes"], path
            assert hashlib.sha256(data).hexdigest() == shard["sha256"], path
            table = pq.read_table(path)
            assert table.num_rows == shard["rows"], path
            tables.append(table)
            splits += [split] * table.num_rows
    files = (
        sorted(p.name for p in (root / "data").glob("*.parquet"))
        if (root / "data").exists()
        else []
    )
    listed = sorted(
        Path(s["path"]).name for sp in SPLIT_NAMES for s in meta["splits"][sp]["shards"]
    )
    assert files == listed, (files, listed)
    if not tables:
        raise AssertionError(f"{root}: no shards")
    t = pa.concat_tables(tables)
    return Rows(
        split=splits,
        instance_id=t.column("instance_id").to_pylist(),
        recording=t.column("recording").to_pylist(),
        segment=np.asarray(t.column("segment").to_numpy(), dtype=np.int32),
        end=np.asarray(t.column("end").to_numpy(), dtype=np.int64),
        time=np.asarray(t.column("time").to_numpy(), dtype=np.float64),
        timestamps=_flat(t.column("timestamps"), length, dtype=np.float64),
        ranges=_flat(t.column("ranges"), length, n_sensors, dtype=np.float32),
        linear=_flat(t.column("linear"), length, dtype=np.float32),
        angular=_flat(t.column("angular"), length, dtype=np.float32),
        sync_bias=_flat(t.column("sync_bias"), length, dtype=np.float32),
        domain=t.column("domain").to_pylist(),
    )


def assert_rows_match(rows: Rows, exp: Expected, *, length: int = 48) -> npt.NDArray[np.int64]:
    """Every row of `exp.recording` equals the instance computed by hand; returns the rows' ends."""
    pos = rows.where(exp.recording)
    ends = rows.end[pos]
    known = dict(zip(exp.ends, exp.inst_segment, strict=True))
    missing = [int(e) for e in ends if int(e) not in known]
    assert not missing, f"{exp.recording}: rows with ends no instance has: {missing[:5]}"
    assert len(set(ends.tolist())) == len(ends), f"{exp.recording}: an end written twice"
    win = ends[:, None] - (length - 1) + np.arange(length)
    t = exp.t
    np.testing.assert_array_equal(rows.segment[pos], [known[int(e)] for e in ends])
    assert [rows.instance_id[i] for i in pos] == [f"{exp.recording}/{e}" for e in ends]
    np.testing.assert_allclose(rows.timestamps[pos], t[win], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rows.time[pos], t[ends], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(rows.time[pos], rows.timestamps[pos][:, -1])
    np.testing.assert_array_equal(rows.ranges[pos], exp.ranges[win])
    np.testing.assert_array_equal(rows.linear[pos], exp.linear[win])
    np.testing.assert_array_equal(rows.angular[pos], exp.angular[win])
    np.testing.assert_array_max_ulp(rows.sync_bias[pos], exp.bias[win], maxulp=1)
    assert {rows.domain[i] for i in pos} <= {"real"}
    return ends


# ---------------------------------------------------------------- a corpus of recordings


@dataclass(frozen=True)
class Item:
    """One recording of a corpus: its ground truth, where it was written and how."""

    rec: Recording
    path: Path
    kind: str  # what dataset.json's sources[].kind must say
    pointcloud2: bool = False


@dataclass(frozen=True)
class Corpus:
    root: Path
    items: dict[str, Item]

    def expected(self, **kw: Any) -> dict[str, Expected]:
        return {name: expect(it.rec, **kw) for name, it in self.items.items()}


CORPUS_BLOCK_SIZE = 60
"""Small blocks (above the 48-sample window), so every split gets instances from the corpus."""

STAMPED_DEFECTS = Defects(**{**ALL_DEFECTS.__dict__, "zero_cmd_stamps": 2})

# name, format, layout (file / folder / bare), PointCloud2, TwistStamped, seed
CORPUS_PLAN: tuple[tuple[str, BagFormat, str, bool, bool, int], ...] = (
    ("ros1_pc", BagFormat.ROS1, "file", False, False, 1),
    ("mcap_pc", BagFormat.ROS2_MCAP, "folder", False, False, 2),
    ("sqlite_pc", BagFormat.ROS2_SQLITE3, "folder", False, False, 3),
    ("bare_db3", BagFormat.ROS2_SQLITE3, "bare", False, False, 4),
    ("bare_mcap", BagFormat.ROS2_MCAP, "bare", False, False, 5),
    ("ros1_stamped", BagFormat.ROS1, "file", False, True, 6),
    ("mcap_stamped", BagFormat.ROS2_MCAP, "folder", False, True, 7),
    ("ros1_cloud2", BagFormat.ROS1, "file", True, False, 8),
    ("sqlite_cloud2", BagFormat.ROS2_SQLITE3, "folder", True, False, 9),
)


def build_corpus(root: Path, n_scans: int = 400) -> Corpus:
    """Every storage layout, message type variant and defect, one recording each, under root."""
    root.mkdir(parents=True, exist_ok=True)
    items: dict[str, Item] = {}
    for name, fmt, layout, pc2, stamped, seed in CORPUS_PLAN:
        defects = STAMPED_DEFECTS if stamped else ALL_DEFECTS
        rec = make_recording(name, n_scans, seed=seed, defects=defects, stamped_cmd=stamped)
        if layout == "bare":
            suffix = ".db3" if fmt is BagFormat.ROS2_SQLITE3 else ".mcap"
            path = write_bare(rec, root / f"{name}{suffix}", fmt, pointcloud2=pc2)
        else:
            path = root / (f"{name}.bag" if fmt is BagFormat.ROS1 else name)
            write_recording(rec, path, fmt, pointcloud2=pc2)
        items[name] = Item(rec, path, fmt.value, pc2)
    return Corpus(root, items)
