"""`studkit.load`: one split of a dataset as (x, y) pairs in the 1-D / 2-D / 3-D views.

The last step of recordings -> samples -> instances -> shards -> views. Only raw ranges are kept
in memory: one contiguous float32 array for the split of the newest samples the view reads,
`(N, 36, n)` for 3d and `(N, 12, n)` for 1d / 2d (83 MB and 28 MB for the paper's 36k train
instances), plus each instance's newest label, filled a shard at a time on first access
(:mod:`studkit.shardset`). Every x is built from them on demand, a batch at a time, by the
vectorised gathers of :mod:`studkit.views`, so a shuffled batch is one gather whatever shards it
spans; the 3-D view of the whole paper dataset (7 GB) is never held unless
:meth:`StudDataset.arrays` asks.

:func:`load` finds the dataset (:mod:`studkit.resolve`) and checks what it needs of dataset.json
(:mod:`studkit.splitmeta`, :mod:`studkit.targets`) before any shard is read. A local dataset is
read memory-mapped, a shard at a time. A dataset behind a URL (`s3://...`, `hf://datasets/...`)
is read in place (:mod:`studkit.format.shardfile`): a read that needs all of a shard fetches it
in one request and checks its sha256 against checksums.sha256 first; `take` / `ds[i]` fetch only
the footer and the row groups holding the instances asked for (docs/remote.md). `ds.torch()` and
`ds.to_ray()` are :mod:`studkit.torchdata` and :mod:`studkit.raydata`.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from studkit.errors import UsageError
from studkit.format.metadata import read_metadata
from studkit.resolve import Source, resolve_dataset, resolve_source
from studkit.shardset import ShardSet
from studkit.splitmeta import (
    remote_checksums,
    sensor_count,
    split_shards,
    train_statistics,
)
from studkit.store import Location, shown
from studkit.targets import Target, choose_target
from studkit.torchdata import torch_class, torch_dataset
from studkit.views import Normalize, SizeArg, View, ViewSpec

__all__ = ["StudDataset", "Target", "load", "resolve_dataset"]

F32 = npt.NDArray[np.float32]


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
            checksums = remote_checksums(root, meta, split)
        self.path = root
        self.info = meta
        self.split = split
        self.spec = spec
        self.target = target
        self.instance_length = int(meta["instance"]["length"])
        self.n_sensors = sensor_count(meta, shown(root))
        self._shardset = ShardSet(
            split_shards(root, meta, split, checksums),
            length=self.instance_length,
            n_sensors=self.n_sensors,
            samples=spec.samples,
            labels=target.columns,
            label_shape=self.y_shape,
            label_dtype=np.int64 if target is Target.CLASS else np.float32,
        )

    @property
    def url(self) -> str:
        """The dataset folder's path or URL."""
        return shown(self.path)

    @property
    def remote(self) -> bool:
        """Read through an fsspec filesystem (not memory-mapped from a local folder)."""
        return isinstance(self.path, Location)

    # -- basic protocol

    def __len__(self) -> int:
        return len(self._shardset)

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
        ranges, labels = self._shardset.arrays_for(idx, whole=whole)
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
        shards = self._shardset
        ranges, labels = shards.arrays_for(order[:batch_size], whole=True)
        for a in starts.tolist():
            rows = order[a : a + batch_size]
            if not shards.all_loaded:
                ranges, labels = shards.arrays_for(rows, whole=True)
            yield self.spec.transform_tail(ranges[rows]), labels[rows]

    def arrays(self) -> tuple[F32, npt.NDArray[Any]]:
        """Every (x, y) of the split at once, in order.

        This materialises the whole split: the 3-D view of the paper's 45,078 instances at
        (66, 200) is 7 GB. Prefer :meth:`batches` for anything but small views.
        """
        n = len(self)
        xs = np.empty((n, *self.x_shape), dtype=np.float32)
        ys = np.empty((n, *self.y_shape), dtype=self._shardset.label_dtype)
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
        return self._shardset.instance_ids()

    def torch(
        self,
        *,
        shuffle: bool | None = None,
        seed: int | None = None,
        rank: int | None = None,
        world_size: int | None = None,
        buffer: int | None = None,
        even: str | None = None,
        batch_size: int | None = None,
    ) -> Any:
        """This split as a torch Dataset of (x, y) tensors (torch imported lazily).

        With no arguments: a map-style `torch.utils.data.Dataset` (shuffle with the DataLoader's
        sampler). With any argument: a sharded `IterableDataset` (:mod:`studkit.parallel`) where
        each DataLoader worker of each rank reads its own shards, so every instance is read once
        per epoch; `shuffle` (default True) shuffles shards and rows seeded by `seed` (default 0)
        and the epoch, and mixes within `buffer` instances (default 4096); `rank` / `world_size`
        default to torch.distributed's; `even="drop"` / `"pad"` gives every rank the same count
        (for DistributedDataParallel); `batch_size` makes it yield whole (x, y) batches (use
        `DataLoader(..., batch_size=None)`): one gather per batch instead of a collate of
        single items. Call its `set_epoch(epoch)` before each epoch.
        """
        return torch_dataset(
            self,
            shuffle=shuffle,
            seed=seed,
            rank=rank,
            world_size=world_size,
            buffer=buffer,
            even=even,
            batch_size=batch_size,
        )

    def to_ray(self) -> Any:
        """This split in this view as a `ray.data.Dataset` of `x` / `y` rows, in index order
        (:mod:`studkit.raydata`; Ray is the `ray` extra)."""
        from studkit.raydata import to_ray

        return to_ray(self)

    # -- internals

    def _range(self, a: int, b: int) -> tuple[F32, npt.NDArray[Any]]:
        """(x, y) of the instances a..b-1, in order, by slicing."""
        ranges, labels = self._shardset.arrays_through(a, b)
        return self.spec.transform_tail(ranges[a:b], copy=True), labels[a:b].copy()


def __getattr__(name: str) -> Any:
    """`studkit.loader.TorchStudDataset` (:mod:`studkit.torchdata`), made on first lookup."""
    if name == "TorchStudDataset":
        return torch_class()
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)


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
    where = shown(root)
    meta = read_metadata(root)
    splits = meta["splits"]
    if split not in splits:
        msg = f"unknown split {split!r} of {where}; its splits are {', '.join(splits)}"
        raise UsageError(msg)
    mean = std = None
    if normalize is not None and normalize == Normalize.STANDARD:
        mean, std = train_statistics(meta, sensor_count(meta, where), where)
    spec = ViewSpec.create(view, length=length, size=size, normalize=normalize, mean=mean, std=std)
    spec.check_instance_length(int(meta["instance"]["length"]))
    chosen = choose_target(target, meta, where)
    checksums = remote_checksums(root, meta, split) if isinstance(root, Location) else None
    return StudDataset(root, meta, split=split, spec=spec, target=chosen, checksums=checksums)
