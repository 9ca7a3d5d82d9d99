"""Small real datasets for tests, and tools to corrupt them on purpose.

Datasets are written the normal way (bags through `studkit.convert`). The corruption helpers edit
shards with pyarrow and then repair what the corruption should not touch (checksums, shard
sha256/bytes, rows) by hand with hashlib, so a test can make exactly one check fire.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.convert import ConvertOptions, convert
from studkit.profiles import load_profile
from studkit.recording import SampleOptions
from studkit.sources.bagwriter import BagFormat, CmdMsg, ScanMsg, write_bag
from studkit.splits import SplitSettings

T0_NS = 1_600_000_000_000_000_000
PERIOD_NS = 100_000_000
LENGTH = 12
"""Instance length of the test datasets: short, so a corrupted sample touches few windows."""
SPLITS = ("train", "validation", "test")


def write_recordings(folder: Path) -> None:
    """Two p3dx recordings at 10 Hz; the first misses three scans, so it has two segments."""
    profile = load_profile("p3dx")
    rng = np.random.default_rng(7)
    plan = [("rec_a.bag", BagFormat.ROS1, 420), ("rec_b", BagFormat.ROS2_MCAP, 300)]
    for n, (name, fmt, count) in enumerate(plan):
        scans, cmds = [], []
        for k in range(count):
            if n == 0 and 200 <= k < 203:
                continue
            t = T0_NS + k * PERIOD_NS
            dist = rng.uniform(0.3, 4.5, size=len(profile.sensors))
            points = [
                (
                    s.x + d * math.cos(math.radians(s.heading_deg)),
                    s.y + d * math.sin(math.radians(s.heading_deg)),
                )
                for s, d in zip(profile.sensors, dist, strict=True)
            ]
            scans.append(ScanMsg(t + 1000, t, points))
            cmds.append(CmdMsg(t - 20_000_000, 0.3, 0.2 * math.sin(k / 30)))
        write_bag(folder / name, fmt, scans, cmds)


MAX_SHARD_ROWS = 250
"""Small shards, so the train split has several and shard naming is exercised."""


def build_dataset(bags: Path, out: Path, split: SplitSettings) -> Path:
    profile = load_profile("p3dx")
    samples = SampleOptions(length=LENGTH)
    options = ConvertOptions(profile, samples=samples, split=split, max_shard_rows=MAX_SHARD_ROWS)
    return convert([bags], out, options).path


def read_meta(root: Path) -> dict[str, Any]:
    return json.loads((root / "dataset.json").read_text("utf-8"))  # type: ignore[no-any-return]


def write_meta(root: Path, meta: dict[str, Any]) -> None:
    """Write dataset.json and refresh the checksum file (so only the intended change counts)."""
    (root / "dataset.json").write_text(json.dumps(meta, indent=2) + "\n", "utf-8")
    refresh_checksums(root)


def refresh_checksums(root: Path) -> None:
    """checksums.sha256 recomputed with hashlib over every other file."""
    files = sorted(p for p in root.rglob("*") if p.is_file() and p.name != "checksums.sha256")
    lines = [
        f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.relative_to(root).as_posix()}\n"
        for p in files
    ]
    (root / "checksums.sha256").write_text("".join(lines), "utf-8")


def shards(root: Path, split: str) -> list[str]:
    return [s["path"] for s in read_meta(root)["splits"][split]["shards"]]


def values(table: pa.Table, name: str) -> npt.NDArray[Any]:
    """A fixed-size-list column as a numpy array of shape (rows, length[, sensors])."""
    col = table.column(name).combine_chunks()
    shape = [table.num_rows]
    while pa.types.is_fixed_size_list(col.type):
        shape.append(col.type.list_size)
        col = col.flatten()
    return np.array(col.to_numpy(zero_copy_only=False)).reshape(shape)  # a writable copy


def with_values(table: pa.Table, name: str, new: npt.NDArray[Any]) -> pa.Table:
    """The table with column `name` rebuilt from `new`, keeping its Arrow type."""
    typ = table.schema.field(name).type
    sizes, inner = [], typ
    while pa.types.is_fixed_size_list(inner):
        sizes.append(inner.list_size)
        inner = inner.value_type
    arr: pa.Array = pa.array(np.ascontiguousarray(new).reshape(-1), inner)
    for size in reversed(sizes):
        arr = pa.FixedSizeListArray.from_arrays(arr, size)
    return table.set_column(table.schema.get_field_index(name), table.schema.field(name), arr)


def save_shard(root: Path, rel: str, table: pa.Table, *, fix_rows: bool = False) -> None:
    """Write a shard, fix its sha256/bytes (and rows, counts if asked) and the checksum file."""
    pq.write_table(table, root / rel, compression="zstd")
    data = (root / rel).read_bytes()
    meta = read_meta(root)
    for split in SPLITS:
        entry = meta["splits"][split]
        for shard in entry["shards"]:
            if shard["path"] == rel:
                shard["sha256"], shard["bytes"] = hashlib.sha256(data).hexdigest(), len(data)
                if fix_rows:
                    shard["rows"] = table.num_rows
        if fix_rows:
            entry["rows"] = sum(s["rows"] for s in entry["shards"])
            meta["counts"]["instances_per_split"][split] = entry["rows"]
    if fix_rows:
        meta["counts"]["instances"] = sum(meta["counts"]["instances_per_split"].values())
    write_meta(root, meta)


def windows(table: pa.Table) -> npt.NDArray[np.int64]:
    """(rows, LENGTH) raw sample index of every window position, from the `end` column."""
    end = table.column("end").to_numpy()
    return end[:, None] - (LENGTH - 1) + np.arange(LENGTH)  # type: ignore[no-any-return]


Edit = Callable[[npt.NDArray[np.int64], npt.NDArray[Any]], None]


def edit_samples(root: Path, recording: str, column: str, edit: Edit) -> None:
    """Apply `edit(sample_index, values)` in place to `column` of every window of a recording.

    Every window holding a raw sample sees the same edit, so the shards stay consistent with each
    other; `time` follows an edit of `timestamps`.
    """
    for split in SPLITS:
        for rel in shards(root, split):
            table = pq.read_table(root / rel)
            mine = np.asarray(table.column("recording").to_numpy(zero_copy_only=False)) == recording
            vals = values(table, column)
            before = vals.copy()
            part = vals[mine]
            edit(windows(table)[mine], part)
            vals[mine] = part
            if np.array_equal(vals, before, equal_nan=True):
                continue
            table = with_values(table, column, vals)
            if column == "timestamps":
                table = table.set_column(
                    table.schema.get_field_index("time"),
                    table.schema.field("time"),
                    pa.array(vals[:, -1], pa.float64()),
                )
            save_shard(root, rel, table)


def ids_with(root: Path, recording: str, keep: Callable[[npt.NDArray[np.int64]], Any]) -> set[str]:
    """Instance ids of a recording whose window (sample indices) satisfies `keep`, per row."""
    out: set[str] = set()
    for split in SPLITS:
        for rel in shards(root, split):
            table = pq.read_table(root / rel)
            mine = np.asarray(table.column("recording").to_numpy(zero_copy_only=False)) == recording
            hit = np.asarray(keep(windows(table)), dtype=bool) & mine
            out |= {str(i) for i in np.asarray(table.column("instance_id"))[hit]}
    return out


def covered(root: Path) -> dict[str, set[tuple[str, int]]]:
    """The (recording, sample index) pairs each split's windows hold."""
    out: dict[str, set[tuple[str, int]]] = {s: set() for s in SPLITS}
    for split in SPLITS:
        for rel in shards(root, split):
            table = pq.read_table(root / rel)
            recs = table.column("recording").to_pylist()
            for rec, win in zip(recs, windows(table).tolist(), strict=True):
                out[split].update((rec, i) for i in win)
    return out


def shared_samples(root: Path) -> int:
    """Raw samples held by more than one split."""
    cov = covered(root)
    return len(
        (cov["train"] & cov["validation"]) | (cov["train"] | cov["validation"]) & cov["test"]
    )


def newest_1d(root: Path, split: str, length: int = 12) -> tuple[npt.NDArray[Any], Any]:
    """The 1-D view (newest `length` samples, flattened) and angular label of a split, rebuilt
    from its shards in dataset.json order with pyarrow alone (not the loader)."""
    meta = json.loads((root / "dataset.json").read_text("utf-8"))
    xs, ys = [], []
    for shard in meta["splits"][split]["shards"]:
        t = pq.read_table(root / shard["path"], columns=["ranges", "angular"])
        ranges = np.array(t.column("ranges").to_pylist(), dtype=np.float32)
        xs.append(ranges[:, -length:, :].reshape(len(ranges), -1))
        ys.append(np.array(t.column("angular").to_pylist(), dtype=np.float32)[:, -1])
    return np.concatenate(xs), np.concatenate(ys)
