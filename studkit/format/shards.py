"""Write instances of one split as Parquet shards (zstd, fixed-size lists), HF-style names.

A shard is written one row group (`ROW_GROUP_ROWS` instances) at a time, so memory holds one
row group's 48-sample windows, never a whole shard's. Arrow arrays are built from numpy buffers
directly (`pa.Array.from_buffers`), which also keeps pyarrow from importing pandas. Only the
string columns that repeat (`recording`, `domain`) are dictionary-encoded: dictionary pages of
the float windows would overflow and fall back to plain after costing their encoding time.
"""

from __future__ import annotations

import hashlib
import queue
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.format.layout import shard_name
from studkit.format.schema import ShardSpec
from studkit.recording import RecordingResult

I64 = npt.NDArray[np.int64]
ROW_GROUP_ROWS = 4096
DEFAULT_MAX_SHARD_ROWS = 25_000
"""About 100 MB of uncompressed STUD instances (48 x 16 float32 ranges plus labels) per shard."""
DICTIONARY_COLUMNS = ("recording", "domain", "scene")
STATISTICS_COLUMNS = ("instance_id", "recording", "segment", "end", "time", "domain")


@dataclass(frozen=True)
class Piece:
    """The instances (by position in `result.instances`) of one recording that go to a split."""

    result: RecordingResult
    positions: I64


@dataclass(frozen=True)
class ShardInfo:
    path: str
    rows: int
    bytes: int
    sha256: str

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "rows": self.rows, "bytes": self.bytes, "sha256": self.sha256}


def _primitive(values: npt.NDArray[Any], typ: pa.DataType) -> pa.Array:
    """A non-null Arrow array over the buffer of a numpy array (no copy when contiguous)."""
    flat = np.ascontiguousarray(values).reshape(-1)
    return pa.Array.from_buffers(typ, len(flat), [None, pa.py_buffer(flat)])


def _fixed(values: npt.NDArray[Any], typ: pa.DataType, *inner: int) -> pa.Array:
    arr = _primitive(values, typ)
    for size in reversed(inner):
        arr = pa.FixedSizeListArray.from_arrays(arr, size)
    return arr


def _strings(values: Sequence[str]) -> pa.Array:
    """A non-null Arrow string array, built from its offsets and UTF-8 bytes."""
    encoded = [v.encode("utf-8") for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int32)
    if encoded:
        np.cumsum(np.fromiter(map(len, encoded), np.int32, len(encoded)), out=offsets[1:])
    data = np.frombuffer(b"".join(encoded), dtype=np.uint8)
    return pa.Array.from_buffers(
        pa.string(), len(encoded), [None, pa.py_buffer(offsets), pa.py_buffer(data)]
    )


def _repeat(text: str, count: int) -> pa.Array:
    return _strings([text] * count)


def build_table(pieces: Sequence[Piece], spec: ShardSpec) -> pa.Table:
    """One Arrow table (one row per instance) from slices of recordings."""
    length, n_sensors = spec.length, spec.n_sensors
    rows = sum(int(p.positions.size) for p in pieces)
    end = np.empty(rows, np.int64)
    segment = np.empty(rows, np.int32)
    ts = np.empty((rows, length), np.float64)
    ranges = np.empty((rows, length, n_sensors), np.float32)
    linear = np.empty((rows, length), np.float32)
    angular = np.empty((rows, length), np.float32)
    action = np.zeros((rows, length), np.int8)
    bias = np.empty((rows, length), np.float32)
    ids: list[str] = []
    recs: list[str] = []
    domains: list[str] = []
    scenes: list[str] = []
    at = 0
    offsets = np.arange(length) - (length - 1)
    for p in pieces:
        inst, s = p.result.instances, p.result.sync.samples
        k = int(p.positions.size)
        e = inst.end[p.positions]
        win = e[:, None] + offsets
        sl = slice(at, at + k)
        end[sl] = e
        segment[sl] = inst.segment[p.positions]
        np.take(s.t, win, axis=0, out=ts[sl])
        np.take(s.ranges, win, axis=0, out=ranges[sl])
        np.take(s.linear, win, axis=0, out=linear[sl])
        np.take(s.angular, win, axis=0, out=angular[sl])
        np.take(s.sync_bias, win, axis=0, out=bias[sl])
        if spec.classes and s.action is not None:
            np.take(s.action, win, axis=0, out=action[sl])
        if spec.scenes:
            scenes.extend([""] * k if s.scene is None else s.scene[e].tolist())
        ids.extend(f"{inst.recording}/{x}" for x in e.tolist())
        recs.extend([inst.recording] * k)
        domains.extend([s.domain] * k)
        at += k

    labels = (
        [_fixed(action, pa.int8(), length)]
        if spec.classes
        else [_fixed(linear, pa.float32(), length), _fixed(angular, pa.float32(), length)]
    )
    arrays = [
        _strings(ids),
        _strings(recs),
        _primitive(segment, pa.int32()),
        _primitive(end, pa.int64()),
        _primitive(ts[:, -1] if rows else np.zeros(0), pa.float64()),
        _fixed(ts, pa.float64(), length),
        _fixed(ranges, pa.float32(), length, n_sensors),
        *labels,
        _fixed(bias, pa.float32(), length),
        _strings(domains),
    ]
    if spec.scenes:
        arrays.append(_strings(scenes))
    return pa.Table.from_arrays(arrays, schema=spec.schema())


def _chunks(pieces: Sequence[Piece], max_rows: int) -> list[list[Piece]]:
    """Pieces regrouped so every group but the last holds exactly `max_rows` instances."""
    groups: list[list[Piece]] = [[]]
    room = max_rows
    for p in pieces:
        pos = p.positions
        while pos.size:
            take, pos = pos[:room], pos[room:]
            groups[-1].append(Piece(p.result, take))
            room -= take.size
            if room == 0:
                groups.append([])
                room = max_rows
    return [g for g in groups if g]


def _tables(group: Sequence[Piece], spec: ShardSpec) -> Iterator[pa.Table]:
    """The row groups of one shard, built one at a time."""
    for chunk in _chunks(group, ROW_GROUP_ROWS):
        yield build_table(chunk, spec)


class _ShardWriter(threading.Thread):
    """Encodes one shard's row groups, in order, while the caller builds the next ones.

    pyarrow releases the GIL while it encodes and compresses, so building (numpy gathers) and
    writing overlap. One thread writes one file, in the order given: the bytes do not depend on
    the threading. After an error the thread keeps taking tables (and drops them) until told to
    stop, so the producer never blocks on a full queue.
    """

    def __init__(self, path: Path, schema: pa.Schema) -> None:
        super().__init__(name=f"studkit-shard-{path.name}", daemon=True)
        self.path = path
        self.schema = schema
        self.rows = 0
        self.error: BaseException | None = None
        self._queue: queue.Queue[pa.Table | None] = queue.Queue(maxsize=2)

    def run(self) -> None:
        try:
            with pq.ParquetWriter(
                self.path,
                self.schema,
                compression="zstd",
                use_dictionary=list(DICTIONARY_COLUMNS),
                write_statistics=list(STATISTICS_COLUMNS),
            ) as writer:
                while (table := self._queue.get()) is not None:
                    writer.write_table(table, row_group_size=ROW_GROUP_ROWS)
                    self.rows += table.num_rows
        except BaseException as err:  # re-raised by wait() in the caller's thread
            self.error = err
            while self._queue.get() is not None:
                pass

    def put(self, table: pa.Table) -> None:
        self._queue.put(table)

    def close(self) -> None:
        """No more tables: finish the file (call once, always)."""
        self._queue.put(None)

    def wait(self) -> None:
        self.join()
        if self.error is not None:
            raise self.error


MAX_ACTIVE_SHARDS = 2
"""Shards being encoded at once (each holds at most three row groups in memory)."""


def write_split(
    root: Path, split: str, pieces: Sequence[Piece], *, spec: ShardSpec, max_rows: int
) -> list[ShardInfo]:
    """Write a split's shards under `root/data/`; returns their path, rows, bytes and sha256."""
    groups = _chunks(pieces, max_rows)
    schema = spec.schema()
    writers: list[_ShardWriter] = []
    try:
        for i, group in enumerate(groups):
            if len(writers) >= MAX_ACTIVE_SHARDS:
                writers[-MAX_ACTIVE_SHARDS].wait()
            path = root / shard_name(split, i, len(groups))
            path.parent.mkdir(parents=True, exist_ok=True)
            writer = _ShardWriter(path, schema)
            writer.start()
            writers.append(writer)
            try:
                for table in _tables(group, spec):
                    if writer.error is not None:
                        break
                    writer.put(table)
            finally:
                writer.close()
    finally:
        for w in writers:
            w.join()
    out: list[ShardInfo] = []
    for i, w in enumerate(writers):
        w.wait()
        data = w.path.read_bytes()
        rel = shard_name(split, i, len(groups))
        out.append(ShardInfo(rel, w.rows, len(data), hashlib.sha256(data).hexdigest()))
    return out
