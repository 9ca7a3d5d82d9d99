"""Parallel reading: every instance of a split read exactly once per epoch across readers.

A reader is one (rank, DataLoader worker) pair; there are `world_size * num_workers` of them.
:func:`shard_plan` is the pure-numpy planner: it cuts the split into units (whole shards, or
contiguous blocks of rows when there are fewer shards than readers), shuffles the unit order
with `(seed, epoch)` so that every rank computes the same plan, gives each unit to the least
loaded reader in that order, and permutes the rows inside each unit. :func:`window_shuffle`
then mixes neighbouring units within a buffer of instances.

`StudDataset.torch(shuffle=..., rank=..., world_size=...)` wraps this as a
`torch.utils.data.IterableDataset` (:func:`iterable_class`, torch imported only on use): rank and
world size default to `torch.distributed`'s when it is initialised, else 0 and 1; the worker id
and count come from `torch.utils.data.get_worker_info()`. Call `set_epoch(epoch)` before each
epoch to reshuffle (with `persistent_workers=True` the workers keep the epoch they started with).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Sequence
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from studkit.errors import UsageError

if TYPE_CHECKING:
    from studkit.loader import StudDataset

__all__ = ["Unit", "distributed_rank", "iterable_class", "shard_plan", "window_shuffle"]

I64 = npt.NDArray[np.int64]
Unit = tuple[int, I64]
"""(shard index, row indices within that shard)."""

DEFAULT_BUFFER = 4096
"""Instances mixed by the window shuffle (one shard row group)."""
_CHUNK = 256
"""Instances gathered per `take` while iterating."""


def _check(name: str, value: int, low: int, high: int | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        msg = f"{name} must be an integer >= {low}, got {value!r}"
        raise UsageError(msg)
    if high is not None and value >= high:
        msg = f"{name} must be below {high}, got {value!r}"
        raise UsageError(msg)


def _units(sizes: Sequence[int], readers: int) -> list[Unit]:
    """Whole shards, or (fewer shards than readers) contiguous blocks of total // readers rows,
    so that there are at least as many units as readers whenever there are as many rows."""
    if len(sizes) >= readers:
        return [(s, np.arange(n, dtype=np.int64)) for s, n in enumerate(sizes) if n]
    block = max(1, sum(sizes) // readers)
    units: list[Unit] = []
    for s, n in enumerate(sizes):
        if n:
            for part in np.array_split(np.arange(n, dtype=np.int64), -(-n // block)):
                units.append((s, part))
    return units


def shard_plan(
    n_items_per_shard: Sequence[int],
    *,
    rank: int = 0,
    world_size: int = 1,
    worker: int = 0,
    num_workers: int = 1,
    epoch: int = 0,
    seed: int = 0,
    shuffle: bool = True,
) -> list[Unit]:
    """The (shard index, row indices) units reader `(rank, worker)` reads in epoch `epoch`.

    Over all `world_size * num_workers` readers the units hold every row of every shard exactly
    once. The plan depends only on the arguments, so every rank computes the same one. Without
    `shuffle` units and rows come in shard order; with it the unit order is a permutation seeded
    by `(seed, epoch)` and the rows of each unit are permuted too. Units are handed out in that
    order to the reader with the fewest rows so far (ties to the lowest reader), so readers
    differ by at most one unit's rows.
    """
    _check("world_size", world_size, 1)
    _check("rank", rank, 0, world_size)
    _check("num_workers", num_workers, 1)
    _check("worker", worker, 0, num_workers)
    _check("epoch", epoch, 0)
    _check("seed", seed, 0)
    for n in n_items_per_shard:
        _check("shard size", n, 0)
    readers = world_size * num_workers
    me = rank * num_workers + worker
    units = _units([int(n) for n in n_items_per_shard], readers)
    rng = np.random.default_rng([seed, epoch])
    order = rng.permutation(len(units)) if shuffle else np.arange(len(units))
    load = np.zeros(readers, dtype=np.int64)
    mine: list[Unit] = []
    for u in order.tolist():
        shard, rows = units[u]
        if shuffle:
            rows = rows[rng.permutation(rows.size)]
        reader = int(np.argmin(load))
        load[reader] += rows.size
        if reader == me:
            mine.append((shard, rows))
    return mine


def window_shuffle(indices: npt.ArrayLike, buffer: int, rng: np.random.Generator) -> I64:
    """`indices` with each run of `buffer` consecutive entries permuted (a buffered shuffle)."""
    _check("buffer", buffer, 1)
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    out = idx.copy()
    for a in range(0, idx.size, buffer):
        block = out[a : a + buffer]
        out[a : a + buffer] = block[rng.permutation(block.size)]
    return out


def distributed_rank() -> tuple[int, int]:
    """(rank, world_size) of `torch.distributed` when it is initialised, else (0, 1)."""
    try:
        dist: Any = importlib.import_module("torch.distributed")
    except ImportError:
        return 0, 1
    if dist.is_available() and dist.is_initialized():
        return int(dist.get_rank()), int(dist.get_world_size())
    return 0, 1


@cache
def iterable_class() -> type:
    """`TorchStudIterable`, built on first use so that torch is imported only when asked for."""
    torch: Any = importlib.import_module("torch")
    data: Any = importlib.import_module("torch.utils.data")

    class TorchStudIterable(data.IterableDataset):  # type: ignore[misc]
        """An IterableDataset over a StudDataset: this rank's and worker's share of the split."""

        def __init__(
            self,
            source: StudDataset,
            *,
            shuffle: bool = True,
            seed: int = 0,
            rank: int | None = None,
            world_size: int | None = None,
            buffer: int | None = None,
        ) -> None:
            if (rank is None) != (world_size is None):
                msg = "give both rank and world_size, or neither (torch.distributed's then)"
                raise UsageError(msg)
            if rank is None or world_size is None:
                rank, world_size = distributed_rank()
            _check("world_size", world_size, 1)
            _check("rank", rank, 0, world_size)
            _check("seed", seed, 0)
            if buffer is not None:
                _check("buffer", buffer, 1)
            self.source = source
            self.shuffle = shuffle
            self.seed = seed
            self.rank = rank
            self.world_size = world_size
            self.buffer = DEFAULT_BUFFER if buffer is None else buffer
            self.epoch = 0
            self._sizes = np.diff(source._offsets).tolist()

        def set_epoch(self, epoch: int) -> None:
            """Reshuffle: the plan of the next iteration is that of `epoch`."""
            _check("epoch", epoch, 0)
            self.epoch = int(epoch)

        def indices(self, worker: int = 0, num_workers: int = 1) -> I64:
            """Split indices reader (this rank, `worker`) reads this epoch, in reading order."""
            plan = shard_plan(
                self._sizes,
                rank=self.rank,
                world_size=self.world_size,
                worker=worker,
                num_workers=num_workers,
                epoch=self.epoch,
                seed=self.seed,
                shuffle=self.shuffle,
            )
            offsets = self.source._offsets
            parts = [offsets[s] + rows for s, rows in plan]
            idx = np.concatenate(parts) if parts else np.zeros(0, np.int64)
            if self.shuffle:
                me = self.rank * num_workers + worker
                rng = np.random.default_rng([self.seed, self.epoch, me, 1])
                idx = window_shuffle(idx, self.buffer, rng)
            return idx

        def __len__(self) -> int:
            """Instances this rank reads this epoch (all its workers together)."""
            return int(self.indices().size)

        def __iter__(self) -> Iterator[tuple[Any, Any]]:
            info = data.get_worker_info()
            worker, num_workers = (0, 1) if info is None else (info.id, info.num_workers)
            idx = self.indices(worker, num_workers)
            # Units are whole shards when there are at least as many as readers: this reader
            # reads all of each, so a remote shard is fetched whole (and verified) at once;
            # blocks of a shard shared with other readers read only their row groups.
            whole = len(self._sizes) >= self.world_size * num_workers
            for a in range(0, idx.size, _CHUNK):
                xs, ys = self.source._take(idx[a : a + _CHUNK], whole=whole)
                tx, ty = torch.from_numpy(xs), torch.from_numpy(np.ascontiguousarray(ys))
                for j in range(len(xs)):
                    yield tx[j], ty[j]

    TorchStudIterable.__module__ = __name__
    TorchStudIterable.__qualname__ = "TorchStudIterable"
    return TorchStudIterable


def __getattr__(name: str) -> Any:
    """`studkit.parallel.TorchStudIterable`, made on first lookup (pickle in workers finds it)."""
    if name == "TorchStudIterable":
        return iterable_class()
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)
