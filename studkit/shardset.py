"""One split's shards read into memory: the newest samples and the newest label of each instance.

:class:`ShardSet` holds a split's rows in one contiguous float32 array `(N, samples, n)` of the
newest `samples` rows of each instance's ranges (all a view reads: 12 of 48 for 1d / 2d, 36 for
3d) and one array of each instance's newest labels. Both are allocated on first use with
np.empty, whose pages are mapped lazily, so a shard not read yet costs no memory. Each shard
fills its rows on first access, one row group at a time: all of it, or (a `take` from a remote
dataset, a block of a shard shared by parallel readers) only the row groups holding the rows
asked for. A shard whose row count or column types differ from dataset.json is refused.

How a shard's bytes are fetched (memory-mapped, whole and verified, or by ranged requests) is
:mod:`studkit.format.shardfile`; turning the arrays into views is :mod:`studkit.views`.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.errors import DatasetFormatError, StudkitError
from studkit.format.shardfile import ShardFile, numpy_values

__all__ = ["Shard", "ShardSet"]

F32 = npt.NDArray[np.float32]
I64 = npt.NDArray[np.int64]
Bools = npt.NDArray[np.bool_]


@dataclass
class Shard:
    """One shard of the split: rows `start:start + rows` of the split's arrays once loaded."""

    file: ShardFile
    start: int
    rows: int
    loaded: bool = False
    """Every row group is in the split's arrays."""
    groups: Bools | None = None
    """Per row group, loaded (a remote shard read in parts); None until a part is read."""
    ids: list[str] | None = None

    @property
    def url(self) -> str:
        return self.file.url


class ShardSet:
    """A split's shards and the arrays they fill: `arrays()`, loaded as the reads need them.

    `length` and `n_sensors` describe a shard's ranges (`(length, n_sensors)` per row);
    `samples` of the newest rows are kept. `labels` are the label columns kept (their newest
    value per row), into an array of `label_shape` per instance and `label_dtype`.
    """

    def __init__(
        self,
        files: list[ShardFile],
        *,
        length: int,
        n_sensors: int,
        samples: int,
        labels: tuple[str, ...],
        label_shape: tuple[int, ...],
        label_dtype: type[np.generic],
    ) -> None:
        rows = [f.rows for f in files]
        self.offsets = np.concatenate([[0], np.cumsum(rows, dtype=np.int64)]).astype(np.int64)
        """Split index of each shard's first row, then the split's length."""
        self.starts: list[int] = self.offsets[:-1].tolist()
        self.shards = [
            Shard(f, start, r) for f, start, r in zip(files, self.starts, rows, strict=True)
        ]
        self.length = length
        self.n_sensors = n_sensors
        self.samples = samples
        self.labels = labels
        self.label_shape = label_shape
        self.label_dtype = label_dtype
        self._ranges: F32 | None = None
        self._labels: npt.NDArray[Any] | None = None
        self.all_loaded = not rows
        """Every shard is loaded: the arrays hold the whole split."""

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the loaded shards (DataLoader workers reopen them lazily)."""
        state = self.__dict__.copy()
        state["shards"] = [Shard(s.file.fresh(), s.start, s.rows) for s in self.shards]
        state["_ranges"] = state["_labels"] = None
        state["all_loaded"] = not self.shards
        return state

    # -- the split's arrays

    def arrays(self) -> tuple[F32, npt.NDArray[Any]]:
        """The split's (N, samples, n) ranges and (N, ...) labels, allocated, not yet filled.

        np.empty maps the pages lazily, so the shards not yet loaded cost no memory.
        """
        if self._ranges is None or self._labels is None:
            n = len(self)
            self._ranges = np.empty((n, self.samples, self.n_sensors), np.float32)
            self._labels = np.empty((n, *self.label_shape), self.label_dtype)
        return self._ranges, self._labels

    def arrays_for(self, idx: I64, *, whole: bool = False) -> tuple[F32, npt.NDArray[Any]]:
        """The split's arrays, with every shard holding one of `idx` loaded (for a remote
        dataset without `whole`: the row groups holding them)."""
        if not self.all_loaded:
            which = np.searchsorted(self.offsets, idx, side="right") - 1
            for s in np.unique(which).tolist():
                shard = self.shards[s]
                if not shard.loaded:
                    parts = shard.file.remote and not whole
                    self.open(s, idx[which == s] - self.starts[s] if parts else None)
            self.all_loaded = all(sh.loaded for sh in self.shards)
        return self.arrays()

    def arrays_through(self, a: int, b: int) -> tuple[F32, npt.NDArray[Any]]:
        """The split's arrays, with every shard holding one of the instances a..b-1 loaded."""
        if not self.all_loaded:
            first = bisect.bisect_right(self.starts, a) - 1
            last = bisect.bisect_right(self.starts, b - 1) - 1
            for s in range(first, last + 1):
                self.open(s)
            self.all_loaded = all(sh.loaded for sh in self.shards)
        return self.arrays()

    def instance_ids(self) -> list[str]:
        """`instance_id` of every instance, in split order (a remote shard not read yet is
        fetched whole and verified for them, which loads its instances too)."""
        out: list[str] = []
        for i, shard in enumerate(self.shards):
            if shard.ids is None and shard.file.remote and not shard.loaded:
                self.open(i)
            if shard.ids is None:
                table = self._read(shard, ["instance_id"])
                shard.ids = [str(v) for v in table.column("instance_id").to_pylist()]
            out.extend(shard.ids)
        return out

    # -- one shard

    def open(self, index: int, rows: I64 | None = None) -> None:
        """Load a shard's ranges and newest labels into the split's arrays: all of it, or with
        `rows` (positions in the shard) the row groups holding them that are not loaded yet.

        A local shard is read memory-mapped. A remote one is fetched whole, verified against
        checksums.sha256 and parsed from memory when `rows` is None or its rows lie in every row
        group of the shard (counting those loaded before); otherwise only the footer and the
        needed row groups are read, by ranged requests. The loader's own reads pass `rows` only
        for remote shards; :mod:`studkit.parallel` passes them for a block of a shard that other
        readers share, local or remote.
        """
        shard = self.shards[index]
        if shard.loaded:
            return
        columns = ["ranges", *self.labels]
        file = shard.file
        if not file.remote:
            pf = file.local()
            self._check(shard, pf, columns)
            need = None if rows is None else _needed_groups(pf.metadata, shard, rows)
            if need != []:
                self._fill(shard, pf, need, ids=False)
            return
        need = None if rows is None or file.small else _needed_groups(file.footer(), shard, rows)
        if need == []:
            return
        if need is None:
            pf = file.whole()
            self._check(shard, pf, [*columns, "instance_id"])
            self._fill(shard, pf, None, ids=True)
            return
        with file.ranged() as pf:
            self._check(shard, pf, columns)
            self._fill(shard, pf, need, ids=False)

    def _fill(
        self, shard: Shard, pf: pq.ParquetFile, groups: list[int] | None, *, ids: bool
    ) -> None:
        """Decode row groups (all, or `groups` not loaded yet) into the split's arrays, one at a
        time, so the peak is the arrays plus one row group (4096 rows), not twice the shard.

        Only the newest `samples` rows of each instance are kept: the view never reads older
        ones, so this is a quarter of the shard for 1d / 2d and three quarters for 3d, and
        consecutive instances are contiguous. With `ids` (every group) the instance ids are
        kept too.
        """
        t, n = self.length, self.n_sensors
        counts = _group_rows(pf.metadata, shard)
        starts = (np.cumsum(counts) - counts).tolist()
        done = shard.groups if shard.groups is not None else np.zeros(len(counts), np.bool_)
        todo = range(len(counts)) if groups is None else [g for g in groups if not done[g]]
        columns = ["ranges", *self.labels, *(["instance_id"] if ids else [])]
        k = self.samples
        split_ranges, split_labels = self.arrays()
        ranges = split_ranges[shard.start : shard.start + shard.rows]
        labels = split_labels[shard.start : shard.start + shard.rows].reshape(shard.rows, -1)
        found: list[str] = []
        for group in todo:
            try:
                table = pf.read_row_group(group, columns=columns)
            except StudkitError:
                raise
            except (pa.ArrowException, OSError) as err:
                msg = f"{shard.url}: cannot read row group {group} ({err}); the shard is damaged"
                raise DatasetFormatError(msg) from err
            m, pos = table.num_rows, starts[group]
            if m != counts[group]:
                msg = f"{shard.url}: row group {group} holds {m} rows, its footer {counts[group]}"
                raise DatasetFormatError(msg)
            values = numpy_values(table.column("ranges"), 2, shard.url, "ranges")
            ranges[pos : pos + m] = values.reshape(m, t, n)[:, t - k :]
            for j, col in enumerate(self.labels):
                vals = numpy_values(table.column(col), 1, shard.url, col)
                if vals.size != m * t:
                    msg = f"{shard.url}: column {col!r} does not hold {t} values per row"
                    raise DatasetFormatError(msg)
                labels[pos : pos + m, j] = vals.reshape(m, t)[:, -1]
            if ids:
                found.extend(str(v) for v in table.column("instance_id").to_pylist())
            done[group] = True
        if ids and groups is None:
            shard.ids = found
        shard.groups = done
        shard.loaded = bool(done.all())
        pa.default_memory_pool().release_unused()  # hand the decoding buffers back to the OS

    def _read(self, shard: Shard, columns: list[str]) -> pa.Table:
        """Some columns of a shard (small ones: the ranges go through :meth:`open`)."""
        try:
            if not shard.file.remote:
                pf = shard.file.local()
                self._check(shard, pf, [])
                return pf.read(columns=columns)
            with shard.file.ranged() as pf:
                self._check(shard, pf, [])
                return pf.read(columns=columns)
        except StudkitError:
            raise
        except (pa.ArrowException, OSError, KeyError) as err:
            msg = f"{shard.url}: cannot read columns {columns} ({err}); the shard is damaged"
            raise DatasetFormatError(msg) from err

    def _check(self, shard: Shard, pf: pq.ParquetFile, columns: list[str]) -> None:
        """The footer's row count, the `columns` and the ranges type against dataset.json."""
        if pf.metadata.num_rows != shard.rows:
            msg = (
                f"{shard.url}: {pf.metadata.num_rows} rows, but dataset.json says {shard.rows}; "
                "the dataset is damaged or was edited, convert it again"
            )
            raise DatasetFormatError(msg)
        names = pf.schema_arrow.names
        for col in columns:
            if col not in names:
                msg = f"{shard.url}: no column {col!r}; the shard does not match dataset.json"
                raise DatasetFormatError(msg)
        if "ranges" in columns:
            t, n = self.length, self.n_sensors
            got = pf.schema_arrow.field("ranges").type
            if not _is_ranges_type(got, t, n):
                want = pa.list_(pa.list_(pa.float32(), n), t)
                msg = f"{shard.url}: column 'ranges' is {got}, dataset.json describes {want}"
                raise DatasetFormatError(msg)


def _group_rows(metadata: pq.FileMetaData, shard: Shard) -> list[int]:
    """Rows per row group, which must add up to the shard's rows."""
    counts = [metadata.row_group(g).num_rows for g in range(metadata.num_row_groups)]
    if sum(counts) != shard.rows:
        msg = f"{shard.url}: row groups hold {sum(counts)} rows, the footer says {shard.rows}"
        raise DatasetFormatError(msg)
    return counts


def _needed_groups(metadata: pq.FileMetaData, shard: Shard, rows: I64) -> list[int] | None:
    """The row groups holding `rows` not loaded yet; None when `rows` touch every row group of
    the shard (read it whole), [] when those they touch are all loaded."""
    counts = _group_rows(metadata, shard)
    starts = np.cumsum(counts) - counts
    touched = np.unique(np.searchsorted(starts, rows, side="right") - 1)
    if touched.size == len(counts):
        return None
    done = shard.groups
    return [int(g) for g in touched if done is None or not done[g]]


def _is_ranges_type(typ: pa.DataType, length: int, n: int) -> bool:
    """fixed_size_list<fixed_size_list<float32>[n]>[length], whatever the child field names."""
    if not pa.types.is_fixed_size_list(typ) or typ.list_size != length:
        return False
    inner = typ.value_type
    return bool(
        pa.types.is_fixed_size_list(inner)
        and inner.list_size == n
        and pa.types.is_float32(inner.value_type)
    )
