"""Write instances of one split as Parquet shards (zstd, fixed-size lists), HF-style names."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.format.layout import shard_name
from studkit.format.schema import arrow_schema
from studkit.recording import RecordingResult

I64 = npt.NDArray[np.int64]
ROW_GROUP_ROWS = 4096
DEFAULT_MAX_SHARD_ROWS = 25_000
"""About 100 MB of uncompressed STUD instances (48 x 16 float32 ranges plus labels) per shard."""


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


def _fixed(values: npt.NDArray[Any], *inner: int) -> pa.Array:
    arr: pa.Array = pa.array(values.reshape(-1))
    for size in reversed(inner):
        arr = pa.FixedSizeListArray.from_arrays(arr, size)
    return arr


def build_table(pieces: Sequence[Piece], *, length: int, n_sensors: int) -> pa.Table:
    """One Arrow table (one row per instance) from slices of recordings."""
    cols: dict[str, list[npt.NDArray[Any]]] = {
        k: [] for k in ("end", "segment", "timestamps", "ranges", "linear", "angular", "sync_bias")
    }
    ids: list[str] = []
    recs: list[str] = []
    domains: list[str] = []
    for p in pieces:
        inst, s = p.result.instances, p.result.sync.samples
        end = inst.end[p.positions]
        win = end[:, None] - (length - 1) + np.arange(length)
        cols["end"].append(end)
        cols["segment"].append(inst.segment[p.positions])
        cols["timestamps"].append(s.t[win])
        cols["ranges"].append(s.ranges[win])
        cols["linear"].append(s.linear[win])
        cols["angular"].append(s.angular[win])
        cols["sync_bias"].append(s.sync_bias[win])
        ids.extend(f"{inst.recording}/{e}" for e in end.tolist())
        recs.extend([inst.recording] * len(end))
        domains.extend([s.domain] * len(end))

    def cat(key: str, dtype: type[np.generic], *shape: int) -> npt.NDArray[Any]:
        parts = cols[key]
        return (
            np.concatenate(parts).astype(dtype, copy=False)
            if parts
            else np.zeros((0, *shape), dtype)
        )

    ts = cat("timestamps", np.float64, length)
    schema = arrow_schema(length=length, n_sensors=n_sensors)
    arrays = [
        pa.array(ids, pa.string()),
        pa.array(recs, pa.string()),
        pa.array(cat("segment", np.int32), pa.int32()),
        pa.array(cat("end", np.int64), pa.int64()),
        pa.array(ts[:, -1] if len(ts) else np.zeros(0), pa.float64()),
        _fixed(ts, length),
        _fixed(cat("ranges", np.float32, length, n_sensors), length, n_sensors),
        _fixed(cat("linear", np.float32, length), length),
        _fixed(cat("angular", np.float32, length), length),
        _fixed(cat("sync_bias", np.float32, length), length),
        pa.array(domains, pa.string()),
    ]
    return pa.Table.from_arrays(arrays, schema=schema)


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


def write_split(
    root: Path, split: str, pieces: Sequence[Piece], *, length: int, n_sensors: int, max_rows: int
) -> list[ShardInfo]:
    """Write a split's shards under `root/data/`; returns their path, rows, bytes and sha256."""
    groups = _chunks(pieces, max_rows)
    out: list[ShardInfo] = []
    for i, group in enumerate(groups):
        rel = shard_name(split, i, len(groups))
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        table = build_table(group, length=length, n_sensors=n_sensors)
        pq.write_table(
            table,
            path,
            compression="zstd",
            row_group_size=ROW_GROUP_ROWS,
            write_statistics=["instance_id", "recording", "segment", "end", "time", "domain"],
        )
        data = path.read_bytes()
        out.append(ShardInfo(rel, table.num_rows, len(data), hashlib.sha256(data).hexdigest()))
    return out
