"""`studkit.load`: one split of a dataset as (x, y) pairs in the 1-D / 2-D / 3-D views.

Only raw ranges are kept in memory: one contiguous float32 array for the split of the newest
samples the view reads, `(N, 36, n)` for 3d and `(N, 12, n)` for 1d / 2d (83 MB and 28 MB for
the paper's 36k train instances), plus each instance's newest label. Every x is built from them
on demand, a batch at a time, by the vectorised gathers of :mod:`studkit.views`, so a shuffled
batch is one gather whatever shards it spans; the 3-D view of the whole paper dataset (7 GB) is
never held unless :meth:`StudDataset.arrays` asks. Each shard fills its rows on first access
(the array's pages are mapped lazily), and a shard whose row count or column types differ from
dataset.json is refused.

A local dataset is read memory-mapped, a shard at a time. A dataset behind a URL
(`s3://...`, `hf://datasets/...`) is read in place (:mod:`studkit.format.shardfile`): a read
that needs all of a shard fetches it in one request and checks its sha256 against
checksums.sha256 first; `take` / `ds[i]` fetch only the footer and the row groups holding the
instances asked for (docs/remote.md).
"""

from __future__ import annotations

import bisect
import enum
import importlib
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.errors import DatasetFormatError, MissingDependencyError, StudkitError, UsageError
from studkit.format.checksums import parse_checksums
from studkit.format.layout import CHECKSUMS, DATASET_JSON, Layout
from studkit.format.metadata import read_metadata
from studkit.format.schema import LABEL_COLUMN_CLASSES, LABEL_COLUMNS_CONTINUOUS
from studkit.format.shardfile import ShardFile, numpy_values
from studkit.resolve import Source, resolve_dataset, resolve_source
from studkit.store import Location
from studkit.views import Normalize, SizeArg, View, ViewSpec

__all__ = ["StudDataset", "Target", "load", "resolve_dataset"]

F32 = npt.NDArray[np.float32]
I64 = npt.NDArray[np.int64]
Bools = npt.NDArray[np.bool_]

TORCH_HINT = "pip install torch==2.13.0 (or install studkit's 'bench' extra)"


class Target(enum.StrEnum):
    """What y is: the newest sample's angular or linear velocity, both, or its class index."""

    ANGULAR = "angular"
    LINEAR = "linear"
    BOTH = "both"
    CLASS = "class"

    @property
    def columns(self) -> tuple[str, ...]:
        if self is Target.BOTH:
            return LABEL_COLUMNS_CONTINUOUS  # (linear, angular)
        if self is Target.CLASS:
            return (LABEL_COLUMN_CLASSES,)
        return (self.value,)


# --------------------------------------------------------------------------- shards


@dataclass
class _Shard:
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


def _where(root: Path | Location) -> str:
    """The dataset folder's path or URL, for messages."""
    return root.url if isinstance(root, Location) else str(root)


def _shard_files(
    root: Path | Location, block: dict[str, Any], checksums: dict[str, str] | None
) -> list[ShardFile]:
    """The split's shards; for a remote dataset each with its line of checksums.sha256."""
    out = []
    for s in block["shards"]:
        rel = str(s["path"])
        if isinstance(root, Location):
            assert checksums is not None
            out.append(ShardFile(root.child(rel), int(s["rows"]), int(s["bytes"]), checksums[rel]))
        else:
            out.append(ShardFile(Layout(root).shard(rel), int(s["rows"]), int(s["bytes"])))
    return out


class StudDataset:
    """One split of a studkit dataset in one view: `len(ds)`, `ds[i] -> (x, y)`, batches.

    x is float32 with shape :attr:`x_shape`. y is float32 (a scalar, or `[linear, angular]` for
    `target="both"`), or an int64 class index for class-labelled datasets.

    `path` is the dataset folder: a Path, or for a dataset behind a URL its
    :class:`~studkit.store.Location` (`url` is the path or URL as text either way).
    """

    def __init__(
        self,
        root: Path | Location,
        meta: dict[str, Any],
        *,
        split: str,
        spec: ViewSpec,
        target: Target,
        checksums: dict[str, str] | None = None,
    ) -> None:
        """`checksums`: {relative path: sha256} of checksums.sha256 for a remote `root` (read
        from there when not given)."""
        if isinstance(root, Location) and checksums is None:
            checksums = _checksums(root, meta, split)
        self.path = root
        self.info = meta
        self.split = split
        self.spec = spec
        self.target = target
        self.instance_length = int(meta["instance"]["length"])
        self.n_sensors = _n_sensors(meta, _where(root))
        block = meta["splits"][split]
        rows = [int(s["rows"]) for s in block["shards"]]
        if sum(rows) != int(block["rows"]):
            msg = (
                f"{_where(root)}/{DATASET_JSON}: split {split!r} has {block['rows']} rows but "
                f"its shards list {sum(rows)}"
            )
            raise DatasetFormatError(msg)
        self._offsets = np.concatenate([[0], np.cumsum(rows, dtype=np.int64)]).astype(np.int64)
        self._starts = self._offsets[:-1].tolist()
        self._shards = [
            _Shard(file, start, r)
            for file, start, r in zip(
                _shard_files(root, block, checksums), self._starts, rows, strict=True
            )
        ]
        self._ranges: F32 | None = None
        self._labels: npt.NDArray[Any] | None = None
        self._all_loaded = not rows

    @property
    def url(self) -> str:
        """The dataset folder's path or URL."""
        return _where(self.path)

    @property
    def remote(self) -> bool:
        """Read through an fsspec filesystem (not memory-mapped from a local folder)."""
        return isinstance(self.path, Location)

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the loaded shards (DataLoader workers reopen them lazily)."""
        state = self.__dict__.copy()
        state["_shards"] = [_Shard(s.file.fresh(), s.start, s.rows) for s in self._shards]
        state["_ranges"] = state["_labels"] = None
        state["_all_loaded"] = not self._shards
        return state

    # -- basic protocol

    def __len__(self) -> int:
        return int(self._offsets[-1])

    def __repr__(self) -> str:
        return (
            f"StudDataset({self.info.get('name')}@{self.info.get('version')}, "
            f"split={self.split!r}, "
            f"{len(self)} instances, x {self.x_shape}, target={self.target.value!r})"
        )

    @property
    def x_shape(self) -> tuple[int, ...]:
        """Shape of one x."""
        return self.spec.item_shape(self.n_sensors)

    @property
    def y_shape(self) -> tuple[int, ...]:
        """Shape of one y: () or (2,) for target='both'."""
        return (2,) if self.target is Target.BOTH else ()

    @property
    def classes(self) -> list[str] | None:
        """Class names of a class-labelled dataset (y indexes them), else None."""
        labels = self.info.get("labels", {})
        return list(labels.get("classes", [])) if labels.get("kind") == "classes" else None

    def __getitem__(self, index: int) -> tuple[F32, npt.NDArray[Any]]:
        if isinstance(index, bool) or not isinstance(index, int | np.integer):
            msg = f"StudDataset indices are integers, got {type(index).__name__}"
            raise TypeError(msg)
        n = len(self)
        i = int(index)
        if not -n <= i < n:
            msg = f"index {i} out of range for a split of {n} instances"
            raise IndexError(msg)
        x, y = self.take(np.array([i % n], dtype=np.int64))
        return x[0], y[0]

    # -- batches

    def take(self, indices: npt.ArrayLike) -> tuple[F32, npt.NDArray[Any]]:
        """(x, y) for the given instance indices (any order, across shards, negatives allowed).

        From a remote dataset only the row groups holding them are fetched, unless they are
        every row group of a shard: that shard is then fetched whole and verified.
        """
        return self._take(indices, whole=False)

    def _take(self, indices: npt.ArrayLike, *, whole: bool) -> tuple[F32, npt.NDArray[Any]]:
        """`take`; with `whole`, every shard touched is loaded whole (a reader that will read
        all of it anyway: a remote shard is then fetched in one request and verified)."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        n = len(self)
        if idx.size and (idx.min() < -n or idx.max() >= n):
            msg = f"indices out of range for a split of {n} instances"
            raise IndexError(msg)
        idx = np.where(idx < 0, idx + n, idx)
        ranges, labels = self._arrays_for(idx, whole=whole)
        return self.spec.transform_tail(ranges[idx]), labels[idx]

    def batches(
        self,
        batch_size: int = 256,
        *,
        shuffle: bool = False,
        seed: int | None = None,
        drop_last: bool = False,
    ) -> Iterator[tuple[F32, npt.NDArray[Any]]]:
        """(x, y) batches in index order, or in a seeded permutation (same seed, same order).

        The last batch is smaller unless `drop_last`. Shards open as the batches reach them,
        whole (a remote shard in one request, verified against checksums.sha256).
        """
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            msg = f"batch_size must be a positive integer, got {batch_size!r}"
            raise UsageError(msg)
        return self._batches(batch_size, shuffle=shuffle, seed=seed, drop_last=drop_last)

    def _batches(
        self, batch_size: int, *, shuffle: bool, seed: int | None, drop_last: bool
    ) -> Iterator[tuple[F32, npt.NDArray[Any]]]:
        n = len(self)
        stop = n - n % batch_size if drop_last else n
        if stop <= 0:
            return
        starts = np.arange(0, stop, batch_size, dtype=np.int64)
        if not shuffle:
            for a in starts.tolist():
                yield self._range(a, min(a + batch_size, stop))
            return
        order = np.random.default_rng(seed).permutation(n)[:stop]
        ranges, labels = self._arrays_for(order[:batch_size], whole=True)
        for a in starts.tolist():
            rows = order[a : a + batch_size]
            if not self._all_loaded:
                ranges, labels = self._arrays_for(rows, whole=True)
            yield self.spec.transform_tail(ranges[rows]), labels[rows]

    def arrays(self) -> tuple[F32, npt.NDArray[Any]]:
        """Every (x, y) of the split at once, in order.

        This materialises the whole split: the 3-D view of the paper's 45,078 instances at
        (66, 200) is 7 GB. Prefer :meth:`batches` for anything but small views.
        """
        n = len(self)
        y_dtype = np.int64 if self.target is Target.CLASS else np.float32
        xs = np.empty((n, *self.x_shape), dtype=np.float32)
        ys = np.empty((n, *self.y_shape), dtype=y_dtype)
        step = 1024
        for start in range(0, n, step):
            x, y = self._range(start, min(start + step, n))
            xs[start : start + len(x)] = x
            ys[start : start + len(y)] = y
        return xs, ys

    @property
    def instance_ids(self) -> list[str]:
        """`instance_id` of every instance, aligned with the indices.

        A remote shard not read yet is fetched whole (and verified) for them, which loads its
        instances too.
        """
        out: list[str] = []
        for i, shard in enumerate(self._shards):
            if shard.ids is None and shard.file.remote and not shard.loaded:
                self._open(i)
            if shard.ids is None:
                table = self._read(shard, ["instance_id"])
                shard.ids = [str(v) for v in table.column("instance_id").to_pylist()]
            out.extend(shard.ids)
        return out

    def torch(
        self,
        *,
        shuffle: bool | None = None,
        seed: int | None = None,
        rank: int | None = None,
        world_size: int | None = None,
        buffer: int | None = None,
        even: str | None = None,
    ) -> Any:
        """This split as a torch Dataset of (x, y) tensors (torch imported lazily).

        With no arguments: a map-style `torch.utils.data.Dataset` (shuffle with the DataLoader's
        sampler). With any argument: a sharded `IterableDataset` (:mod:`studkit.parallel`) where
        each DataLoader worker of each rank reads its own shards, so every instance is read once
        per epoch; `shuffle` (default True) shuffles shards and rows seeded by `seed` (default 0)
        and the epoch, and mixes within `buffer` instances (default 4096); `rank` / `world_size`
        default to torch.distributed's; `even="drop"` / `"pad"` gives every rank the same count
        (for DistributedDataParallel). Call its `set_epoch(epoch)` before each epoch.
        """
        try:
            importlib.import_module("torch.utils.data")
        except ImportError as err:
            msg = f"StudDataset.torch() needs PyTorch, which is not installed: {TORCH_HINT}"
            raise MissingDependencyError(msg) from err
        asked = (shuffle, seed, rank, world_size, buffer, even)
        if all(v is None for v in asked):
            return _torch_class()(self)
        from studkit.parallel import iterable_class

        return iterable_class()(
            self,
            shuffle=True if shuffle is None else shuffle,
            seed=0 if seed is None else seed,
            rank=rank,
            world_size=world_size,
            buffer=buffer,
            even=even,
        )

    def to_ray(self) -> Any:
        """This split in this view as a `ray.data.Dataset` of `x` / `y` rows, in index order
        (:mod:`studkit.raydata`; Ray is the `ray` extra)."""
        from studkit.raydata import to_ray

        return to_ray(self)

    # -- internals

    def _read(self, shard: _Shard, columns: list[str]) -> pa.Table:
        """Some columns of a shard (small ones: the ranges go through :meth:`_open`)."""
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

    def _check(self, shard: _Shard, pf: pq.ParquetFile, columns: list[str]) -> None:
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
            t, n = self.instance_length, self.n_sensors
            got = pf.schema_arrow.field("ranges").type
            if not _is_ranges_type(got, t, n):
                want = pa.list_(pa.list_(pa.float32(), n), t)
                msg = f"{shard.url}: column 'ranges' is {got}, dataset.json describes {want}"
                raise DatasetFormatError(msg)

    def _split_arrays(self) -> tuple[F32, npt.NDArray[Any]]:
        """The split's (N, samples, n) ranges and (N, ...) labels, allocated, not yet filled.

        np.empty maps the pages lazily, so the shards not yet loaded cost no memory.
        """
        if self._ranges is None or self._labels is None:
            n = len(self)
            y_dtype = np.int64 if self.target is Target.CLASS else np.float32
            self._ranges = np.empty((n, self.spec.samples, self.n_sensors), np.float32)
            self._labels = np.empty((n, *self.y_shape), y_dtype)
        return self._ranges, self._labels

    def _arrays_for(self, idx: I64, *, whole: bool = False) -> tuple[F32, npt.NDArray[Any]]:
        """The split's arrays, with every shard holding one of `idx` loaded (for a remote
        dataset without `whole`: the row groups holding them)."""
        if not self._all_loaded:
            which = np.searchsorted(self._offsets, idx, side="right") - 1
            parts = self.remote and not whole
            for s in np.unique(which).tolist():
                if not self._shards[s].loaded:
                    self._open(s, idx[which == s] - self._starts[s] if parts else None)
            self._all_loaded = all(sh.loaded for sh in self._shards)
        return self._split_arrays()

    def _open(self, index: int, rows: I64 | None = None) -> None:
        """Load a shard's ranges and newest labels into the split's arrays: all of it, or with
        `rows` (positions in the shard) the row groups holding them that are not loaded yet.

        A local shard is read memory-mapped. A remote one is fetched whole, verified against
        checksums.sha256 and parsed from memory when `rows` is None or its rows lie in every row
        group of the shard (counting those loaded before); otherwise only the footer and the
        needed row groups are read, by ranged requests. The loader's own reads pass `rows` only
        for remote shards; :mod:`studkit.parallel` passes them for a block of a shard that other
        readers share, local or remote.
        """
        shard = self._shards[index]
        if shard.loaded:
            return
        columns = ["ranges", *self.target.columns]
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
        self, shard: _Shard, pf: pq.ParquetFile, groups: list[int] | None, *, ids: bool
    ) -> None:
        """Decode row groups (all, or `groups` not loaded yet) into the split's arrays, one at a
        time, so the peak is the arrays plus one row group (4096 rows), not twice the shard.

        Only the newest `spec.samples` rows of each instance are kept: the view never reads
        older ones, so this is a quarter of the shard for 1d / 2d and three quarters for 3d,
        and consecutive instances are contiguous. With `ids` (every group) the instance ids are
        kept too.
        """
        t, n = self.instance_length, self.n_sensors
        counts = _group_rows(pf.metadata, shard)
        starts = (np.cumsum(counts) - counts).tolist()
        done = shard.groups if shard.groups is not None else np.zeros(len(counts), np.bool_)
        todo = range(len(counts)) if groups is None else [g for g in groups if not done[g]]
        columns = ["ranges", *self.target.columns, *(["instance_id"] if ids else [])]
        k = self.spec.samples
        split_ranges, split_labels = self._split_arrays()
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
            for j, col in enumerate(self.target.columns):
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

    def _range(self, a: int, b: int) -> tuple[F32, npt.NDArray[Any]]:
        """(x, y) of the instances a..b-1, in order, by slicing."""
        if not self._all_loaded:
            first = bisect.bisect_right(self._starts, a) - 1
            last = bisect.bisect_right(self._starts, b - 1) - 1
            for s in range(first, last + 1):
                self._open(s)
            self._all_loaded = all(sh.loaded for sh in self._shards)
        ranges, labels = self._split_arrays()
        return self.spec.transform_tail(ranges[a:b], copy=True), labels[a:b].copy()


def _group_rows(metadata: pq.FileMetaData, shard: _Shard) -> list[int]:
    """Rows per row group, which must add up to the shard's rows."""
    counts = [metadata.row_group(g).num_rows for g in range(metadata.num_row_groups)]
    if sum(counts) != shard.rows:
        msg = f"{shard.url}: row groups hold {sum(counts)} rows, the footer says {shard.rows}"
        raise DatasetFormatError(msg)
    return counts


def _needed_groups(metadata: pq.FileMetaData, shard: _Shard, rows: I64) -> list[int] | None:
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


def _n_sensors(meta: dict[str, Any], root: str) -> int:
    shape = meta.get("fields", {}).get("ranges", {}).get("shape")
    sensors = meta.get("profile", {}).get("sensors", [])
    if isinstance(shape, list) and len(shape) == 2:
        n = int(shape[1])
        if sensors and len(sensors) != n:
            msg = (
                f"{root}/{DATASET_JSON}: fields.ranges has {n} sensors but the profile "
                f"lists {len(sensors)}"
            )
            raise DatasetFormatError(msg)
        return n
    if sensors:
        return len(sensors)
    msg = (
        f"{root}/{DATASET_JSON}: cannot tell the sensor count (no fields.ranges shape, no sensors)"
    )
    raise DatasetFormatError(msg)


@cache
def _torch_class() -> type:
    """`TorchStudDataset`, built on first use so that torch is imported only when asked for."""
    torch = importlib.import_module("torch")
    base: Any = importlib.import_module("torch.utils.data").Dataset

    class TorchStudDataset(base):  # type: ignore[misc]
        """A map-style torch Dataset over a StudDataset; `__getitems__` gathers a whole batch."""

        def __init__(self, source: StudDataset) -> None:
            self.source = source

        def __len__(self) -> int:
            return len(self.source)

        def __getitem__(self, index: int) -> tuple[Any, Any]:
            x, y = self.source[index]
            return torch.from_numpy(x), torch.as_tensor(y)

        def __getitems__(self, indices: list[int]) -> list[tuple[Any, Any]]:
            xs, ys = self.source.take(np.asarray(indices, dtype=np.int64))
            tx, ty = torch.from_numpy(xs), torch.from_numpy(np.ascontiguousarray(ys))
            return [(tx[j], ty[j]) for j in range(len(indices))]

    TorchStudDataset.__module__ = __name__
    TorchStudDataset.__qualname__ = "TorchStudDataset"
    return TorchStudDataset


def __getattr__(name: str) -> Any:
    """`studkit.loader.TorchStudDataset`, made on first lookup (so pickle in workers finds it)."""
    if name == "TorchStudDataset":
        return _torch_class()
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)


# --------------------------------------------------------------------------- load


def _choose_target(target: Target | str | None, meta: dict[str, Any], where: str) -> Target:
    kind = meta.get("labels", {}).get("kind", "continuous")
    fields = meta.get("fields", {})
    if target is None:
        chosen = Target.CLASS if kind == "classes" else Target.ANGULAR
    else:
        try:
            chosen = Target(target)
        except ValueError:
            choices = ", ".join(repr(t.value) for t in Target)
            msg = f"unknown target {target!r}; choose one of {choices}"
            raise UsageError(msg) from None
    missing = [c for c in chosen.columns if c not in fields]
    if missing:
        have = [t.value for t in Target if all(c in fields for c in t.columns)]
        msg = (
            f"dataset {where} has no {'/'.join(missing)} labels for target {chosen.value!r} "
            f"(its labels are {kind}); targets it offers: {', '.join(have) or 'none'}"
        )
        raise UsageError(msg)
    return chosen


def _statistics(
    meta: dict[str, Any], n: int, where: str
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    stats = meta.get("statistics", {}).get("ranges", {})
    mean, std = stats.get("mean"), stats.get("std")
    ok = all(
        isinstance(v, list) and len(v) == n and all(isinstance(e, int | float) for e in v)
        for v in (mean, std)
    )
    if not ok:
        msg = (
            f"{where}/{DATASET_JSON}: no per-sensor train statistics.ranges mean/std for "
            f"{n} sensors (is the train split empty?); use normalize='paper' or None"
        )
        raise DatasetFormatError(msg)
    return tuple(float(v) for v in mean), tuple(float(v) for v in std)


def _checksums(root: Location, meta: dict[str, Any], split: str) -> dict[str, str]:
    """checksums.sha256 of a remote dataset, which must list each shard of `split` with the
    sha256 dataset.json gives it."""
    where = root.child(CHECKSUMS)
    try:
        listed = parse_checksums(where.read_text(), where.url)
    except FileNotFoundError as err:
        msg = f"{where.url}: missing; the dataset is incomplete: publish or convert it again"
        raise DatasetFormatError(msg) from err
    except (ValueError, UnicodeDecodeError) as err:
        msg = f"{where.url}: not a checksum file ({err}); the dataset is damaged"
        raise DatasetFormatError(msg) from err
    for s in meta["splits"][split]["shards"]:
        rel, digest = str(s["path"]), str(s["sha256"])
        if listed.get(rel) != digest:
            got = "does not list it" if rel not in listed else f"says {listed[rel][:16]}..."
            msg = (
                f"{where.url}: {got} for {rel}, dataset.json says {digest[:16]}...; the dataset "
                "is damaged or half-replaced: publish or convert it again"
            )
            raise DatasetFormatError(msg)
    return listed


def load(
    source: Source,
    *,
    view: View | str = "2d",
    split: str = "train",
    length: int | None = None,
    size: SizeArg = "auto",
    normalize: Normalize | str | None = None,
    target: Target | str | None = None,
    revision: str | None = None,
) -> StudDataset:
    """Open one split of a dataset as (x, y) pairs in a 1-D / 2-D / 3-D view (SPEC.md section 6).

    `source`: a dataset folder, or a name under `$STUDKIT_HOME/datasets` (`stud` takes the newest
    version, `stud@1.0.0`, `stud/1.0.0` or `stud==1.0.0` one, `stud==1.*` the newest 1.x), or a
    Hub id `hf://NS/NAME` (downloaded and verified; `revision`: a tag like `v1.0.0`, or
    `hf://NS/NAME@v1.0.0`), or the URL of a dataset folder read in place without downloading it
    (`s3://bucket/stud/1.0.0`, `hf://datasets/NS/NAME@v1.0.0`, `file:///...`; docs/remote.md),
    or a :class:`~studkit.store.Location`.
    `length`: L (default 12; the 3d view reads 3L). `size`: (height, width) of each 2d / 3d
    channel, `"auto"` = (66, 200) for 2d and 3d and no resize for 1d, None = the raw (L, n).
    `normalize`: None, `"paper"` ((x - 2.5) / 5) or `"standard"` (the train split's per-sensor
    mean and std from dataset.json). `target`: None = angular velocity, or the class index for
    class-labelled data; else `"angular"`, `"linear"`, `"both"` ([linear, angular]) or `"class"`.
    """
    root = resolve_source(source, revision=revision)
    where = _where(root)
    meta = read_metadata(root)
    splits = meta["splits"]
    if split not in splits:
        msg = f"unknown split {split!r} of {where}; its splits are {', '.join(splits)}"
        raise UsageError(msg)
    mean = std = None
    if normalize is not None and normalize == Normalize.STANDARD:
        mean, std = _statistics(meta, _n_sensors(meta, where), where)
    spec = ViewSpec.create(view, length=length, size=size, normalize=normalize, mean=mean, std=std)
    spec.check_instance_length(int(meta["instance"]["length"]))
    chosen = _choose_target(target, meta, where)
    checksums = _checksums(root, meta, split) if isinstance(root, Location) else None
    return StudDataset(root, meta, split=split, spec=spec, target=chosen, checksums=checksums)
