"""`studkit.load`: one split of a dataset as (x, y) pairs in the 1-D / 2-D / 3-D views.

Only raw ranges are kept in memory: one contiguous float32 array for the split of the newest
samples the view reads, `(N, 36, n)` for 3d and `(N, 12, n)` for 1d / 2d (83 MB and 28 MB for
the paper's 36k train instances), plus each instance's newest label. Every x is built from them
on demand, a batch at a time, by the vectorised gathers of :mod:`studkit.views`, so a shuffled
batch is one gather whatever shards it spans; the 3-D view of the whole paper dataset (7 GB) is
never held unless :meth:`StudDataset.arrays` asks. Each shard fills its rows on first access
(the array's pages are mapped lazily), and a shard whose row count or column types differ from
dataset.json is refused.
"""

from __future__ import annotations

import bisect
import enum
import importlib
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.constants import studkit_home
from studkit.errors import (
    DatasetFormatError,
    DatasetNotFoundError,
    MissingDependencyError,
    UsageError,
)
from studkit.format.layout import DATASET_JSON, Layout
from studkit.format.metadata import read_metadata
from studkit.format.schema import LABEL_COLUMN_CLASSES, LABEL_COLUMNS_CONTINUOUS
from studkit.views import Normalize, SizeArg, View, ViewSpec

__all__ = ["StudDataset", "Target", "load", "resolve_dataset"]

F32 = npt.NDArray[np.float32]
I64 = npt.NDArray[np.int64]

TORCH_HINT = "pip install torch==2.13.0 (or install studkit's 'bench' extra)"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_VERSION_GLOB = re.compile(r"^(0|[1-9]\d*)\.(?:(0|[1-9]\d*)\.)?\*$")
HUB_PREFIX = "hf://"
_SEMVER = re.compile(r"^(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)(?:-([0-9A-Za-z.-]+))?$")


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


# --------------------------------------------------------------------------- finding a dataset


def _semver_key(text: str) -> tuple[Any, ...] | None:
    """Sort key in semantic-version precedence (1.10.0 > 1.9.0 > 1.9.0-rc.1), None if not semver."""
    m = _SEMVER.match(text)
    if m is None:
        return None
    core = (int(m[1]), int(m[2]), int(m[3]))
    if m[4] is None:
        return (*core, 1, ())
    parts = tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in m[4].split("."))
    return (*core, 0, parts)


def _versions(folder: Path) -> list[str]:
    """Versions of a named dataset, oldest first; dot folders and non-semver names skipped."""
    found = []
    for child in folder.iterdir():
        key = _semver_key(child.name)
        if child.is_dir() and not child.name.startswith(".") and key is not None:
            found.append((key, child.name))
    return [name for _, name in sorted(found)]


def _parse_name(text: str) -> tuple[str, str | None] | None:
    """`name`, `name@1.2.0`, `name/1.2.0`, `name==1.2.0` or `name==1.*` as (name, version
    or pattern); None if it is no such thing."""
    if "==" in text:
        name, _, pattern = text.partition("==")
        known = _semver_key(pattern) is not None or _VERSION_GLOB.match(pattern)
        return (name, pattern) if _NAME.match(name) and known else None
    for sep in ("@", "/"):
        if sep in text:
            name, _, version = text.partition(sep)
            if _NAME.match(name) and _semver_key(version) is not None:
                return name, version
            return None
    return (text, None) if _NAME.match(text) else None


def _pick(versions: list[str], wanted: str) -> str | None:
    """`wanted` itself, or the newest of `versions` matching a pattern like 1.* or 1.2.*."""
    if not wanted.endswith("*"):
        return wanted if wanted in versions else None
    prefix = wanted[:-1]
    matching = [v for v in versions if v.startswith(prefix) and "-" not in v]
    return matching[-1] if matching else None


def _remote(name: str, version: str | None, home: Path, path: Path) -> Path:
    """A catalogued name that is not local: fetched from its Hub repository, or a clear error."""
    from studkit.hub.catalogue import repo_for

    repo_id = repo_for(name)
    hint = "convert one, set STUDKIT_HOME or pass a dataset folder"
    if repo_id is None or (version is not None and version.endswith("*")):
        msg = f"no dataset {name!r} under {home} (and no folder {path}); {hint}"
        raise DatasetNotFoundError(msg)
    from studkit.errors import HubError
    from studkit.hub.download import fetch

    try:
        return fetch(repo_id, f"v{version}" if version else None)
    except HubError as err:
        msg = (
            f"no dataset {name!r} under {home}, and fetching hf://{repo_id} failed ({err}); "
            f"{hint}, or set HF_ENDPOINT to a reachable Hub"
        )
        raise DatasetNotFoundError(msg) from err


def _hub(text: str, revision: str | None) -> Path:
    """`hf://NS/NAME` or `hf://NS/NAME@REV`, downloaded and verified."""
    from studkit.hub.download import fetch

    repo, _, rev = text.removeprefix(HUB_PREFIX).partition("@")
    return fetch(repo, rev or revision)


def resolve_dataset(source: str | os.PathLike[str], *, revision: str | None = None) -> Path:
    """The folder of a dataset given as a folder path, a name under `$STUDKIT_HOME/datasets` or
    a Hub id.

    A bare name takes its newest version by semantic-version order; `name@1.2.0`, `name/1.2.0` or
    `name==1.2.0` picks one, `name==1.*` the newest 1.x. An existing folder always wins over a
    name. A catalogued name (`stud`) that is not local is fetched from the Hub. `hf://NS/NAME`
    (with `revision=`, a tag like v1.0.0, or `hf://NS/NAME@v1.0.0`) is downloaded into the
    Hugging Face cache and every file checked against checksums.sha256 before use.
    """
    if isinstance(source, str) and source.startswith(HUB_PREFIX):
        return _hub(source, revision)
    path = Path(source).expanduser()
    if path.is_dir():
        if not (path / DATASET_JSON).is_file():
            msg = f"no studkit dataset in {path}: it has no {DATASET_JSON}"
            raise DatasetNotFoundError(msg)
        return path
    text = os.fspath(source)
    parsed = _parse_name(text) if not isinstance(source, Path) else None
    home = studkit_home() / "datasets"
    if parsed is None:
        msg = f"no dataset folder {path} (and {text!r} is not a dataset name like stud@1.0.0)"
        raise DatasetNotFoundError(msg)
    name, version = parsed
    folder = home / name
    versions = _versions(folder) if folder.is_dir() else []
    if not versions:
        return _remote(name, version, home, path)
    if version is None:
        version = versions[-1]
    elif (picked := _pick(versions, version)) is not None:
        version = picked
    else:
        msg = (
            f"no version {version} of dataset {name!r} under {folder}; "
            f"available: {', '.join(versions)}"
        )
        raise DatasetNotFoundError(msg)
    root = folder / version
    if not (root / DATASET_JSON).is_file():
        msg = f"no studkit dataset in {root}: it has no {DATASET_JSON}"
        raise DatasetNotFoundError(msg)
    return root


# --------------------------------------------------------------------------- shards


@dataclass
class _Shard:
    """One shard of the split: rows `start:start + rows` of the split's arrays once loaded."""

    path: Path
    start: int
    rows: int
    loaded: bool = False
    ids: list[str] | None = None


def _numpy_values(column: pa.ChunkedArray, depth: int, path: Path, name: str) -> npt.NDArray[Any]:
    """The flat values under `depth` levels of fixed-size lists, zero-copy where Arrow allows."""
    arr = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
    if arr.null_count:
        msg = f"{path}: column {name!r} has {arr.null_count} null rows; the shard is damaged"
        raise DatasetFormatError(msg)
    for _ in range(depth):
        arr = arr.flatten()
    if arr.null_count:
        msg = f"{path}: column {name!r} has null values; the shard is damaged"
        raise DatasetFormatError(msg)
    return np.asarray(arr.to_numpy(zero_copy_only=False))


class StudDataset:
    """One split of a studkit dataset in one view: `len(ds)`, `ds[i] -> (x, y)`, batches.

    x is float32 with shape :attr:`x_shape`. y is float32 (a scalar, or `[linear, angular]` for
    `target="both"`), or an int64 class index for class-labelled datasets.
    """

    def __init__(
        self,
        root: Path,
        meta: dict[str, Any],
        *,
        split: str,
        spec: ViewSpec,
        target: Target,
    ) -> None:
        self.path = root
        self.info = meta
        self.split = split
        self.spec = spec
        self.target = target
        self.instance_length = int(meta["instance"]["length"])
        self.n_sensors = _n_sensors(meta, root)
        block = meta["splits"][split]
        layout = Layout(root)
        rows = [int(s["rows"]) for s in block["shards"]]
        if sum(rows) != int(block["rows"]):
            msg = (
                f"{layout.dataset_json}: split {split!r} has {block['rows']} rows but its shards "
                f"list {sum(rows)}"
            )
            raise DatasetFormatError(msg)
        self._offsets = np.concatenate([[0], np.cumsum(rows, dtype=np.int64)]).astype(np.int64)
        self._starts = self._offsets[:-1].tolist()
        self._shards = [
            _Shard(layout.shard(s["path"]), start, r)
            for s, start, r in zip(block["shards"], self._starts, rows, strict=True)
        ]
        self._ranges: F32 | None = None
        self._labels: npt.NDArray[Any] | None = None
        self._all_loaded = not rows

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the loaded shards (DataLoader workers reopen them lazily)."""
        state = self.__dict__.copy()
        state["_shards"] = [_Shard(s.path, s.start, s.rows) for s in self._shards]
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
        """(x, y) for the given instance indices (any order, across shards, negatives allowed)."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        n = len(self)
        if idx.size and (idx.min() < -n or idx.max() >= n):
            msg = f"indices out of range for a split of {n} instances"
            raise IndexError(msg)
        idx = np.where(idx < 0, idx + n, idx)
        ranges, labels = self._arrays_for(idx)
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

        The last batch is smaller unless `drop_last`. Shards open as the batches reach them.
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
        ranges, labels = self._arrays_for(order[:batch_size])
        for a in starts.tolist():
            rows = order[a : a + batch_size]
            if not self._all_loaded:
                ranges, labels = self._arrays_for(rows)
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
        """`instance_id` of every instance, aligned with the indices."""
        out: list[str] = []
        for shard in self._shards:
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
    ) -> Any:
        """This split as a torch Dataset of (x, y) tensors (torch imported lazily).

        With no arguments: a map-style `torch.utils.data.Dataset` (shuffle with the DataLoader's
        sampler). With any argument: a sharded `IterableDataset` (:mod:`studkit.parallel`) where
        each DataLoader worker of each rank reads its own shards, so every instance is read once
        per epoch; `shuffle` (default True) shuffles shards and rows seeded by `seed` (default 0)
        and the epoch, and mixes within `buffer` instances (default 4096); `rank` / `world_size`
        default to torch.distributed's. Call its `set_epoch(epoch)` before each epoch.
        """
        try:
            importlib.import_module("torch.utils.data")
        except ImportError as err:
            msg = f"StudDataset.torch() needs PyTorch, which is not installed: {TORCH_HINT}"
            raise MissingDependencyError(msg) from err
        asked = (shuffle, seed, rank, world_size, buffer)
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
        )

    # -- internals

    def _read(self, shard: _Shard, columns: list[str]) -> pa.Table:
        """Some columns of a shard (small ones: the ranges go through :meth:`_open`)."""
        pf = self._parquet(shard)
        try:
            return pf.read(columns=columns)
        except (pa.ArrowException, OSError, KeyError) as err:
            msg = f"{shard.path}: cannot read columns {columns} ({err}); the shard is damaged"
            raise DatasetFormatError(msg) from err

    def _parquet(self, shard: _Shard) -> pq.ParquetFile:
        """The shard's Parquet file, its row count checked against dataset.json."""
        if not shard.path.is_file():
            msg = f"{shard.path}: shard listed in dataset.json is missing"
            raise DatasetFormatError(msg)
        try:
            pf = pq.ParquetFile(shard.path, memory_map=True)
        except (pa.ArrowException, OSError) as err:
            msg = f"{shard.path}: not a readable Parquet file ({err}); the shard is damaged"
            raise DatasetFormatError(msg) from err
        if pf.metadata.num_rows != shard.rows:
            msg = (
                f"{shard.path}: {pf.metadata.num_rows} rows, but dataset.json says {shard.rows}; "
                "the dataset is damaged or was edited, convert it again"
            )
            raise DatasetFormatError(msg)
        return pf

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

    def _arrays_for(self, idx: I64) -> tuple[F32, npt.NDArray[Any]]:
        """The split's arrays, with every shard holding one of `idx` loaded."""
        if not self._all_loaded:
            which = np.searchsorted(self._offsets, idx, side="right") - 1
            for s in np.unique(which).tolist():
                self._open(s)
            self._all_loaded = all(sh.loaded for sh in self._shards)
        return self._split_arrays()

    def _open(self, index: int) -> None:
        """Load a shard's ranges and newest labels into the split's arrays, a row group at a time.

        Only the newest `spec.samples` rows of each instance are kept: the view never reads
        older ones, so this is a quarter of the shard for 1d / 2d and three quarters for 3d,
        and consecutive instances are contiguous. Each row group is decoded and copied into
        place, so the peak is the arrays plus one row group (4096 rows), not twice the shard.
        """
        shard = self._shards[index]
        if shard.loaded:
            return
        t, n = self.instance_length, self.n_sensors
        pf = self._parquet(shard)
        names = pf.schema_arrow.names
        columns = ["ranges", *self.target.columns]
        for col in columns:
            if col not in names:
                msg = f"{shard.path}: no column {col!r}; the shard does not match dataset.json"
                raise DatasetFormatError(msg)
        got = pf.schema_arrow.field("ranges").type
        if not _is_ranges_type(got, t, n):
            want = pa.list_(pa.list_(pa.float32(), n), t)
            msg = f"{shard.path}: column 'ranges' is {got}, dataset.json describes {want}"
            raise DatasetFormatError(msg)
        k = self.spec.samples
        split_ranges, split_labels = self._split_arrays()
        ranges = split_ranges[shard.start : shard.start + shard.rows]
        labels = split_labels[shard.start : shard.start + shard.rows].reshape(shard.rows, -1)
        pos = 0
        for group in range(pf.num_row_groups):
            try:
                table = pf.read_row_group(group, columns=columns)
            except (pa.ArrowException, OSError) as err:
                msg = f"{shard.path}: cannot read row group {group} ({err}); the shard is damaged"
                raise DatasetFormatError(msg) from err
            m = table.num_rows
            if pos + m > shard.rows:
                break
            values = _numpy_values(table.column("ranges"), 2, shard.path, "ranges")
            ranges[pos : pos + m] = values.reshape(m, t, n)[:, t - k :]
            for j, col in enumerate(self.target.columns):
                vals = _numpy_values(table.column(col), 1, shard.path, col)
                if vals.size != m * t:
                    msg = f"{shard.path}: column {col!r} does not hold {t} values per row"
                    raise DatasetFormatError(msg)
                labels[pos : pos + m, j] = vals.reshape(m, t)[:, -1]
            pos += m
        if pos != shard.rows:
            msg = f"{shard.path}: row groups hold {pos} rows, the footer says {shard.rows}"
            raise DatasetFormatError(msg)
        shard.loaded = True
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


def _n_sensors(meta: dict[str, Any], root: Path) -> int:
    shape = meta.get("fields", {}).get("ranges", {}).get("shape")
    sensors = meta.get("profile", {}).get("sensors", [])
    if isinstance(shape, list) and len(shape) == 2:
        n = int(shape[1])
        if sensors and len(sensors) != n:
            msg = (
                f"{root / DATASET_JSON}: fields.ranges has {n} sensors but the profile "
                f"lists {len(sensors)}"
            )
            raise DatasetFormatError(msg)
        return n
    if sensors:
        return len(sensors)
    msg = (
        f"{root / DATASET_JSON}: cannot tell the sensor count (no fields.ranges shape, no sensors)"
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


def _choose_target(target: Target | str | None, meta: dict[str, Any], where: Path) -> Target:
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
    meta: dict[str, Any], n: int, where: Path
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    stats = meta.get("statistics", {}).get("ranges", {})
    mean, std = stats.get("mean"), stats.get("std")
    ok = all(
        isinstance(v, list) and len(v) == n and all(isinstance(e, int | float) for e in v)
        for v in (mean, std)
    )
    if not ok:
        msg = (
            f"{where / DATASET_JSON}: no per-sensor train statistics.ranges mean/std for "
            f"{n} sensors (is the train split empty?); use normalize='paper' or None"
        )
        raise DatasetFormatError(msg)
    return tuple(float(v) for v in mean), tuple(float(v) for v in std)


def load(
    source: str | os.PathLike[str],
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
    Hub id `hf://NS/NAME` (`revision`: a tag like `v1.0.0`; or `hf://NS/NAME@v1.0.0`).
    `length`: L (default 12; the 3d view reads 3L). `size`: (height, width) of each 2d / 3d
    channel, `"auto"` = (66, 200) for 2d and 3d and no resize for 1d, None = the raw (L, n).
    `normalize`: None, `"paper"` ((x - 2.5) / 5) or `"standard"` (the train split's per-sensor
    mean and std from dataset.json). `target`: None = angular velocity, or the class index for
    class-labelled data; else `"angular"`, `"linear"`, `"both"` ([linear, angular]) or `"class"`.
    """
    root = resolve_dataset(source, revision=revision)
    meta = read_metadata(root)
    splits = meta["splits"]
    if split not in splits:
        msg = f"unknown split {split!r} of {root}; its splits are {', '.join(splits)}"
        raise UsageError(msg)
    mean = std = None
    if normalize is not None and normalize == Normalize.STANDARD:
        mean, std = _statistics(meta, _n_sensors(meta, root), root)
    spec = ViewSpec.create(view, length=length, size=size, normalize=normalize, mean=mean, std=std)
    spec.check_instance_length(int(meta["instance"]["length"]))
    chosen = _choose_target(target, meta, root)
    return StudDataset(root, meta, split=split, spec=spec, target=chosen)
