"""Vectorised numpy decoders of raw ROS message bytes, for the hot topics of a conversion.

`sensor_msgs/PointCloud` and `geometry_msgs/Twist` are decoded for all messages at once from
their serialized bytes (ROS1 and little-endian CDR), without building a Python object per message.
They are tested equal to rosbags' own deserializer. Truncated bytes are marked MALFORMED; the
reader sends topics with big-endian CDR messages through rosbags' deserializer instead.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from studkit.sources.base import F32, F64, I8, ScanStatus, distances

I64 = npt.NDArray[np.int64]


class _Buffer:
    """All messages of one topic joined into one byte array, with each message's offset."""

    def __init__(self, raws: Sequence[bytes | memoryview]) -> None:
        self.lengths = np.fromiter(map(len, raws), dtype=np.int64, count=len(raws))
        self.starts = np.zeros(len(raws), dtype=np.int64)
        if len(raws) > 1:
            np.cumsum(self.lengths[:-1], out=self.starts[1:])
        self.data = np.frombuffer(b"".join(raws), dtype=np.uint8)
        self.ends = self.starts + self.lengths
        self.uniform = bool(len(raws)) and bool((self.lengths == self.lengths[0]).all())

    def u32(self, offsets: I64) -> I64:
        """Little-endian uint32 at absolute `offsets` (caller checks bounds)."""
        out: I64 = self._bytes(offsets, 4).view("<u4").reshape(-1).astype(np.int64)
        return out

    def _bytes(self, offsets: I64, nbytes: int) -> npt.NDArray[np.uint8]:
        """(len(offsets), nbytes) bytes starting at absolute `offsets` (caller checks bounds).

        When every message has the same length and the field sits at the same place in each
        (the usual case: one frame_id, one point count), rows of a 2-D view are copied instead
        of gathering byte by byte.
        """
        n = len(self.lengths)
        if n and len(offsets) and self.uniform:
            width = int(self.lengths[0])
            row, rel = np.divmod(offsets, width) if width else (offsets, offsets)
            if width and (rel == rel[0]).all():
                a = int(rel[0])
                out: npt.NDArray[np.uint8] = self.data.reshape(n, width)[row, a : a + nbytes]
                return out
        idx = offsets[:, None] + np.arange(nbytes)
        gathered: npt.NDArray[np.uint8] = self.data[idx]
        return gathered

    def f64(self, offsets: I64, count: int) -> F64:
        out: F64 = self._bytes(offsets, 8 * count).view("<f8").reshape(len(offsets), count)
        return out

    def f32(self, offsets: I64, count: int) -> F32:
        out: F32 = self._bytes(offsets, 4 * count).view("<f4").reshape(len(offsets), count)
        return out


def _stamp(buf: _Buffer, at: I64, ok: npt.NDArray[np.bool_]) -> F64:
    """Header stamps (seconds) read at `at` = offset of the sec field; 0 where not ok."""
    out = np.zeros(len(at), dtype=np.float64)
    if ok.any():
        sec = buf.u32(at[ok])
        nsec = buf.u32(at[ok] + 4)
        # ROS2 sec is int32: reinterpret values above 2^31 as negative.
        sec = np.where(sec >= 2**31, sec - 2**32, sec)
        out[ok] = sec + nsec * 1e-9
    return out


def decode_pointcloud(
    raws: Sequence[bytes | memoryview], *, n_points: int, cdr: bool
) -> tuple[F32, I8, F64]:
    """Decode `sensor_msgs/PointCloud` messages into (distances, status, header stamps).

    distances is (m, n_points) float32 (NaN where status is not OK), stamps 0.0 where absent.
    """
    m = len(raws)
    ranges = np.full((m, n_points), np.nan, dtype=np.float32)
    status = np.full(m, ScanStatus.MALFORMED, dtype=np.int8)
    if m == 0:
        return ranges, status, np.zeros(0)
    buf = _Buffer(raws)
    base = buf.starts + (4 if cdr else 0)  # CDR: skip the encapsulation header
    sec_at = base + (0 if cdr else 4)  # ROS1 starts with a uint32 seq
    frame_len_at = sec_at + 8
    ok = buf.ends >= frame_len_at + 4
    if cdr:
        enc = buf.data[np.minimum(buf.starts + 1, len(buf.data) - 1)]
        ok &= enc == 1  # CDR_LE; big-endian is left to the deserializer
    frame_len = np.zeros(m, dtype=np.int64)
    frame_len[ok] = buf.u32(frame_len_at[ok])
    count_at = frame_len_at + 4 + frame_len
    if cdr:
        count_at = base + ((count_at - base + 3) // 4) * 4  # align 4, relative to the CDR body
    ok &= buf.ends >= count_at + 4
    count = np.full(m, -1, dtype=np.int64)
    count[ok] = buf.u32(count_at[ok])
    points_at = count_at + 4
    good_count = ok & (count == n_points)
    fits = good_count & (buf.ends >= points_at + 12 * n_points)
    stamps = _stamp(buf, sec_at, ok)
    status[ok & (count != n_points)] = ScanStatus.POINT_COUNT
    if fits.any():
        xyz = buf.f32(points_at[fits], 3 * n_points).reshape(-1, n_points, 3)
        d, st = distances(xyz[..., :2])
        ranges[fits] = d
        status[fits] = st
        ranges[fits & (status != ScanStatus.OK)] = np.nan
    return ranges, status, stamps


def decode_twist(raws: Sequence[bytes | memoryview], *, cdr: bool) -> tuple[F32, F32, I8]:
    """Decode `geometry_msgs/Twist` messages into (linear.x, angular.z, status)."""
    m = len(raws)
    linear = np.full(m, np.nan, dtype=np.float32)
    angular = np.full(m, np.nan, dtype=np.float32)
    status = np.full(m, ScanStatus.MALFORMED, dtype=np.int8)
    if m == 0:
        return linear, angular, status
    buf = _Buffer(raws)
    body = buf.starts + (4 if cdr else 0)
    ok = buf.ends >= body + 48
    if cdr:
        enc = buf.data[np.minimum(buf.starts + 1, len(buf.data) - 1)]
        ok &= enc == 1
    if ok.any():
        values = buf.f64(body[ok], 6)
        linear[ok] = values[:, 0].astype(np.float32)
        angular[ok] = values[:, 5].astype(np.float32)
        status[ok] = ScanStatus.OK
    return linear, angular, status
