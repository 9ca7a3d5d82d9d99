"""Parallel reading: every instance of a split read once per epoch across readers.

A reader is one (rank, DataLoader worker) pair. :func:`shard_plan` is the pure-numpy planner:
it lays the split out as one sequence, the shards in an order permuted with `(seed, epoch)` and
the sequence starting at a random row, then cuts it into `world_size` contiguous spans of equal
length (within one instance) and each rank's span into `num_workers` contiguous spans. Every
rank computes the same plan without communicating, a rank's instances do not depend on how many
workers it has (so `len()` is exact), and a reader reads runs of whole shards plus at most a
block of a shard at each end of its span. `even="drop"` / `"pad"` makes every rank's count the
same (DistributedDataParallel needs equal step counts). The rows of each reader's units are
permuted, and :func:`window_shuffle` then mixes them within a buffer of instances.

`StudDataset.torch(shuffle=..., rank=..., world_size=..., even=...)` wraps this as a
`torch.utils.data.IterableDataset` (:func:`iterable_class`, torch imported only on use): rank and
world size default to `torch.distributed`'s when it is initialised, else 0 and 1; the worker id
and count come from `torch.utils.data.get_worker_info()`. Call `set_epoch(epoch)` before each
epoch to reshuffle; the epoch lives in shared memory, so persistent workers see it too.
"""

from __future__ import annotations

import importlib
import multiprocessing
from collections.abc import Iterator, Sequence
from functools import cache
from multiprocessing.context import get_spawning_popen
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from studkit.errors import UsageError

if TYPE_CHECKING:
    from studkit.loader import StudDataset

__all__ = [
    "EVEN_MODES",
    "Unit",
    "distributed_rank",
    "iterable_class",
    "rank_length",
    "rank_span",
    "shard_plan",
    "window_shuffle",
]

I64 = npt.NDArray[np.int64]
Unit = tuple[int, I64]
"""(shard index, row indices within that shard)."""

DEFAULT_BUFFER = 4096
"""Instances mixed by the window shuffle (one shard row group)."""
_CHUNK = 256
"""Instances gathered per read while iterating."""
EVEN_MODES = ("drop", "pad")
"""`even=` values: truncate every rank to the shortest one's count, or pad to the longest's."""


def _check(name: str, value: int, low: int, high: int | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        msg = f"{name} must be an integer >= {low}, got {value!r}"
        raise UsageError(msg)
    if high is not None and value >= high:
        msg = f"{name} must be below {high}, got {value!r}"
        raise UsageError(msg)


def _check_even(even: str | None) -> None:
    if even is not None and even not in EVEN_MODES:
        msg = f"even must be None, 'drop' or 'pad', got {even!r}"
        raise UsageError(msg)


def rank_span(total: int, rank: int, world_size: int, even: str | None = None) -> tuple[int, int]:
    """Positions `[start, stop)` of the epoch's sequence of `total` instances that `rank` reads.

    Without `even` the spans tile the sequence and differ in length by at most one. `"drop"`:
    spans of `total // world_size`, the last `total % world_size` positions read by no rank.
    `"pad"`: spans of `ceil(total / world_size)`; positions past the end wrap to the sequence's
    start, so its first `world_size * span - total` instances are read twice.
    """
    _check("world_size", world_size, 1)
    _check("rank", rank, 0, world_size)
    _check_even(even)
    if even == "drop":
        m = total // world_size
        return rank * m, (rank + 1) * m
    if even == "pad":
        m = -(-total // world_size)
        return rank * m, (rank + 1) * m
    return rank * total // world_size, (rank + 1) * total // world_size


def rank_length(
    n_items_per_shard: Sequence[int], *, rank: int = 0, world_size: int = 1, even: str | None = None
) -> int:
    """Instances `rank` reads per epoch, all its workers together (whatever their number)."""
    a, b = rank_span(sum(int(n) for n in n_items_per_shard), rank, world_size, even)
    return b - a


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
    even: str | None = None,
) -> list[Unit]:
    """The (shard index, row indices) units reader `(rank, worker)` reads in epoch `epoch`.

    The epoch's sequence is every row of every shard, the shards in a permutation seeded by
    `(seed, epoch)` and the sequence rotated to start at a row drawn from the same generator
    (without `shuffle`: shard and row order). Rank `rank` reads the positions
    :func:`rank_span` gives it, cut into `num_workers` contiguous spans differing by at most
    one; a reader's rows of one shard form one unit, its rows permuted when shuffling. Without
    `even` the readers together hold every row exactly once; with it see :func:`rank_span`.
    The plan depends only on the arguments, so every rank computes the same one, and a rank's
    rows (not their order) do not depend on `num_workers`.
    """
    _check("num_workers", num_workers, 1)
    _check("worker", worker, 0, num_workers)
    _check("epoch", epoch, 0)
    _check("seed", seed, 0)
    for n in n_items_per_shard:
        _check("shard size", n, 0)
    sizes = np.asarray([int(n) for n in n_items_per_shard], dtype=np.int64)
    total = int(sizes.sum())
    a, b = rank_span(total, rank, world_size, even)
    rng = np.random.default_rng([seed, epoch])
    order = rng.permutation(sizes.size) if shuffle else np.arange(sizes.size)
    start = int(rng.integers(total)) if shuffle and total else 0
    lo = a + worker * (b - a) // num_workers
    hi = a + (worker + 1) * (b - a) // num_workers
    if lo == hi:
        return []
    # [lo, hi) in the rotated sequence is at most `total` long: one or two stretches unrotated
    q = (start + lo) % total
    stretches = [(q, min(q + hi - lo, total))]
    if q + hi - lo > total:
        stretches.append((0, q + hi - lo - total))
    bounds = np.concatenate([[0], np.cumsum(sizes[order])])
    pieces: dict[int, list[I64]] = {}
    for x, y in stretches:
        j = int(np.searchsorted(bounds, x, side="right")) - 1
        while j < order.size and bounds[j] < y:
            r0, r1 = max(x, int(bounds[j])), min(y, int(bounds[j + 1]))
            if r1 > r0:
                rows = np.arange(r0 - bounds[j], r1 - bounds[j], dtype=np.int64)
                pieces.setdefault(int(order[j]), []).append(rows)
            j += 1
    row_rng = np.random.default_rng([seed, epoch, world_size, rank, num_workers, worker])
    plan: list[Unit] = []
    for shard, parts in pieces.items():
        rows = np.concatenate(parts)
        if shuffle:
            rows = rows[row_rng.permutation(rows.size)]
        plan.append((shard, rows))
    return plan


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


class _SharedEpoch:
    """The epoch as an int64 in shared memory: the DataLoader's workers, forked or spawned (and
    kept with `persistent_workers=True`), read the value the main process set last.

    A lock-free `RawValue`, so that it does not belong to one start method's context; the main
    process writes it between epochs and workers read it when an iterator is made. Pickled
    outside a process start (a plain `pickle.dumps`) it is a copy of the value, not shared.
    """

    def __init__(self, value: int = 0) -> None:
        self._value: Any = multiprocessing.RawValue("q", value)

    @property
    def value(self) -> int:
        return int(self._value.value)

    @value.setter
    def value(self, epoch: int) -> None:
        self._value.value = epoch

    def __getstate__(self) -> dict[str, Any]:
        return {
            "shared": self._value if get_spawning_popen() is not None else None,
            "value": self.value,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        shared = state["shared"]
        self._value = (
            shared if shared is not None else multiprocessing.RawValue("q", state["value"])
        )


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
            even: str | None = None,
            batch_size: int | None = None,
        ) -> None:
            if (rank is None) != (world_size is None):
                msg = "give both rank and world_size, or neither (torch.distributed's then)"
                raise UsageError(msg)
            if rank is None or world_size is None:
                rank, world_size = distributed_rank()
            _check("world_size", world_size, 1)
            _check("rank", rank, 0, world_size)
            _check("seed", seed, 0)
            _check_even(even)
            if buffer is not None:
                _check("buffer", buffer, 1)
            if batch_size is not None:
                _check("batch_size", batch_size, 1)
            self.source = source
            self.shuffle = shuffle
            self.seed = seed
            self.rank = rank
            self.world_size = world_size
            self.buffer = DEFAULT_BUFFER if buffer is None else buffer
            self.even = even
            self.batch_size = batch_size
            """None: yield (x, y) items; else (x, y) batches of this many (fewer at the end of
            each reader's share)."""
            self._epoch = _SharedEpoch()
            self._sizes = np.diff(source._shardset.offsets).tolist()

        @property
        def epoch(self) -> int:
            """The epoch whose plan the next iterator reads (shared with the workers)."""
            return self._epoch.value

        def set_epoch(self, epoch: int) -> None:
            """Reshuffle: the plan of iterators made from now on is that of `epoch` (in every
            worker, persistent ones included)."""
            _check("epoch", epoch, 0)
            self._epoch.value = int(epoch)

        def plan(self, worker: int = 0, num_workers: int = 1) -> list[Unit]:
            """:func:`shard_plan` of reader (this rank, `worker`) this epoch."""
            return shard_plan(
                self._sizes,
                rank=self.rank,
                world_size=self.world_size,
                worker=worker,
                num_workers=num_workers,
                epoch=self.epoch,
                seed=self.seed,
                shuffle=self.shuffle,
                even=self.even,
            )

        def indices(self, worker: int = 0, num_workers: int = 1) -> I64:
            """Split indices reader (this rank, `worker`) reads this epoch, in reading order."""
            return self._indices(self.plan(worker, num_workers), worker, num_workers)

        def _indices(self, plan: list[Unit], worker: int, num_workers: int) -> I64:
            offsets = self.source._shardset.offsets
            parts = [offsets[s] + rows for s, rows in plan]
            idx = np.concatenate(parts) if parts else np.zeros(0, np.int64)
            if self.shuffle:
                me = self.rank * num_workers + worker
                rng = np.random.default_rng([self.seed, self.epoch, me, 1])
                idx = window_shuffle(idx, self.buffer, rng)
            return idx

        def __len__(self) -> int:
            """Instances this rank reads this epoch, all its workers together: exact whatever
            the DataLoader's `num_workers`, since the plan cuts ranks before workers. With
            `batch_size`: batches, ceil(instances / batch_size) — exact with at most one
            worker; each further worker can add one short batch at the end of its share."""
            n = rank_length(self._sizes, rank=self.rank, world_size=self.world_size, even=self.even)
            return n if self.batch_size is None else -(-n // self.batch_size)

        def __iter__(self) -> Iterator[tuple[Any, Any]]:
            """This reader's instances; the epoch is read now, when the iterator is made."""
            info = data.get_worker_info()
            worker, num_workers = (0, 1) if info is None else (info.id, info.num_workers)
            plan = self.plan(worker, num_workers)
            return self._read(plan, self._indices(plan, worker, num_workers))

        def _read(self, plan: list[Unit], idx: I64) -> Iterator[tuple[Any, Any]]:
            # A shard this reader reads all of is loaded whole (a remote one fetched in one
            # request and verified); a block of a shard shared with other readers loads only
            # the row groups holding the block's rows.
            src = self.source
            shards = src._shardset
            units = dict(plan)
            offsets = shards.offsets
            ready: set[int] = set()
            step = self.batch_size or _CHUNK
            for a in range(0, idx.size, step):
                chunk = idx[a : a + step]
                which = np.searchsorted(offsets, chunk, side="right") - 1
                for s in np.unique(which).tolist():
                    if s not in ready:
                        rows = units[s]
                        shards.open(s, None if rows.size == self._sizes[s] else rows)
                        ready.add(s)
                ranges, labels = shards.arrays()
                xs = src.spec.transform_tail(ranges[chunk])
                ys = np.ascontiguousarray(labels[chunk])
                tx, ty = torch.from_numpy(xs), torch.from_numpy(ys)
                if self.batch_size is not None:
                    yield tx, ty
                    continue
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
