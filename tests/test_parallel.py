"""Parallel reading: the shard planner alone, then the torch IterableDataset with real workers."""

from __future__ import annotations

import itertools
import pickle
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_loader import Truth, write_dataset

from studkit.errors import UsageError
from studkit.loader import load
from studkit.parallel import rank_length, shard_plan, window_shuffle

SIZES = [[], [0], [1], [7], [5, 0, 3], [100, 1, 37, 64], [10] * 9, [3, 200], [4096, 4096, 17]]


def _all_readers(
    sizes: list[int], world_size: int, num_workers: int, **kw: Any
) -> list[list[tuple[int, int]]]:
    """(shard, row) pairs of every reader, in reading order."""
    out = []
    for rank, worker in itertools.product(range(world_size), range(num_workers)):
        plan = shard_plan(
            sizes, rank=rank, world_size=world_size, worker=worker, num_workers=num_workers, **kw
        )
        out.append([(s, int(r)) for s, rows in plan for r in rows])
    return out


def _rank_rows(
    sizes: list[int], world_size: int, num_workers: int, **kw: Any
) -> list[list[tuple[int, int]]]:
    """(shard, row) pairs of every rank, its workers' plans concatenated."""
    readers = _all_readers(sizes, world_size, num_workers, **kw)
    per_rank = [readers[r * num_workers : (r + 1) * num_workers] for r in range(world_size)]
    return [list(itertools.chain.from_iterable(workers)) for workers in per_rank]


@pytest.mark.parametrize("sizes", SIZES)
@pytest.mark.parametrize(("world_size", "num_workers"), [(1, 1), (1, 2), (2, 1), (2, 3), (4, 4)])
@pytest.mark.parametrize("shuffle", [False, True])
def test_plan_covers_every_row_once(
    sizes: list[int], world_size: int, num_workers: int, shuffle: bool
) -> None:
    readers = _all_readers(sizes, world_size, num_workers, epoch=3, seed=11, shuffle=shuffle)
    got = sorted(p for reader in readers for p in reader)
    assert got == [(s, r) for s, n in enumerate(sizes) for r in range(n)]
    again = _all_readers(sizes, world_size, num_workers, epoch=3, seed=11, shuffle=shuffle)
    assert again == readers  # deterministic: every rank computes the same plan
    counts = [len(r) for r in readers]
    assert max(counts) - min(counts) <= 1  # readers balanced to one instance
    if sum(sizes) >= world_size * num_workers:
        assert min(counts) > 0  # every reader busy, even with fewer shards than readers
    ranks = _rank_rows(sizes, world_size, num_workers, epoch=3, seed=11, shuffle=shuffle)
    one = _rank_rows(sizes, world_size, 1, epoch=3, seed=11, shuffle=shuffle)
    for r in range(world_size):
        # a rank's instances, hence len(), do not depend on its worker count
        assert sorted(ranks[r]) == sorted(one[r])
        assert len(ranks[r]) == rank_length(sizes, rank=r, world_size=world_size)
    if not shuffle:
        for reader in readers:
            assert all(a < b for a, b in itertools.pairwise(reader))  # shard order, row order


def test_plan_balance_and_blocks() -> None:
    # one shard of 1000 rows over 2 ranks x 2 workers: four contiguous blocks of 250
    plans = [
        shard_plan([1000], rank=r, world_size=2, worker=w, num_workers=2, shuffle=False)
        for r in range(2)
        for w in range(2)
    ]
    assert [len(p) for p in plans] == [1, 1, 1, 1]
    blocks = sorted((int(p[0][1][0]), p[0][1].size) for p in plans)
    assert blocks == [(0, 250), (250, 250), (500, 250), (750, 250)]
    # many shards: each reader reads runs of whole shards; only the shards at the cuts between
    # readers (and, shuffled, the one at the sequence's random start) are shared
    sizes = [300, 200, 100, 100, 100, 50, 70, 80, 10]
    for seed, (world_size, num_workers) in itertools.product(range(5), [(3, 1), (2, 2)]):
        readers = world_size * num_workers
        plans = [
            shard_plan(
                sizes, rank=r, world_size=world_size, worker=w, num_workers=num_workers, seed=seed
            )
            for r in range(world_size)
            for w in range(num_workers)
        ]
        owners = Counter(s for p in plans for s, _ in p)
        assert sorted(owners) == list(range(len(sizes)))
        assert sum(1 for n in owners.values() if n > 1) <= readers
        assert sum(owners.values()) - len(sizes) <= readers
        loads = [sum(rows.size for _, rows in p) for p in plans]
        assert max(loads) - min(loads) <= 1
        for p in plans:
            for s, rows in p:
                runs = np.sort(rows)
                gaps = int((np.diff(runs) != 1).sum())
                assert gaps == 0 or (gaps == 1 and runs[0] == 0 and runs[-1] == sizes[s] - 1)


@pytest.mark.parametrize("sizes", SIZES)
@pytest.mark.parametrize(("world_size", "num_workers"), [(2, 1), (2, 3), (3, 2), (4, 4)])
@pytest.mark.parametrize("shuffle", [False, True])
def test_plan_even(sizes: list[int], world_size: int, num_workers: int, shuffle: bool) -> None:
    total = sum(sizes)
    every = [(s, r) for s, n in enumerate(sizes) for r in range(n)]  # split order
    kw: dict[str, Any] = {"epoch": 2, "seed": 7, "shuffle": shuffle}
    for even in ("drop", "pad"):
        ranks = _rank_rows(sizes, world_size, num_workers, even=even, **kw)
        want = total // world_size if even == "drop" else -(-total // world_size)
        assert [len(r) for r in ranks] == [want] * world_size  # equal steps on every rank
        for r in range(world_size):
            assert rank_length(sizes, rank=r, world_size=world_size, even=even) == want
            one = _rank_rows(sizes, world_size, 1, even=even, **kw)
            assert sorted(ranks[r]) == sorted(one[r])  # independent of the worker count
        seen = Counter(p for rank in ranks for p in rank)
        if even == "drop":
            assert max(seen.values(), default=1) == 1  # at most once
            assert len(every) - len(seen) == total % world_size  # fewer than world_size dropped
            if not shuffle:  # the split's last instances, as DistributedSampler drops them
                assert sorted(seen) == every[: world_size * want]
        else:
            assert sorted(seen) == every  # at least once
            if not shuffle:  # wrapping round to the split's first instances
                assert seen == Counter(every[p % total] for p in range(world_size * want))
            elif total >= world_size:
                assert max(seen.values()) <= 2


def test_even_drops_other_instances_each_epoch() -> None:
    dropped = set()
    for epoch in range(8):
        ranks = _rank_rows([537], 2, 2, even="drop", epoch=epoch, seed=1)
        (missing,) = set(range(537)) - {r for rank in ranks for _, r in rank}
        dropped.add(missing)
    assert len(dropped) >= 6  # the plan's random start moves the dropped instance


def test_plan_shuffles_by_seed_and_epoch() -> None:
    sizes = [50] * 12
    kw: dict[str, Any] = {"rank": 1, "world_size": 2, "worker": 0, "num_workers": 2}

    def order(**more: Any) -> list[int]:
        return [int(sh * 1000 + r) for sh, rows in shard_plan(sizes, **kw, **more) for r in rows]

    assert order(epoch=0, seed=5) == order(epoch=0, seed=5)
    epochs = {tuple(order(epoch=e, seed=5)) for e in range(6)}
    assert len(epochs) == 6  # every epoch a different order
    assert order(epoch=0, seed=5) != order(epoch=0, seed=6)
    first = shard_plan(sizes, **kw, epoch=0, seed=5)
    assert any(not np.array_equal(rows, np.sort(rows)) for _, rows in first)  # rows permuted too
    # unshuffled plans ignore seed and epoch
    assert order(epoch=0, seed=5, shuffle=False) == order(epoch=4, seed=9, shuffle=False)


def test_window_shuffle() -> None:
    idx = np.arange(1000, dtype=np.int64)
    out = window_shuffle(idx, 64, np.random.default_rng(0))
    assert sorted(out.tolist()) == idx.tolist() and not np.array_equal(out, idx)
    for a in range(0, 1000, 64):  # each window keeps its own entries
        assert sorted(out[a : a + 64].tolist()) == idx[a : a + 64].tolist()
    same = window_shuffle(idx, 64, np.random.default_rng(0))
    assert np.array_equal(out, same)
    assert np.array_equal(window_shuffle(idx, 1, np.random.default_rng(0)), idx)


@pytest.mark.parametrize(
    "kw",
    [
        {"rank": 2, "world_size": 2},
        {"rank": -1, "world_size": 2},
        {"world_size": 0},
        {"worker": 2, "num_workers": 2},
        {"num_workers": 0},
        {"epoch": -1},
        {"rank": True, "world_size": 2},
        {"even": "yes"},
    ],
)
def test_plan_refuses_bad_arguments(kw: dict[str, Any]) -> None:
    with pytest.raises(UsageError):
        shard_plan([10, 10], **kw)
    with pytest.raises(UsageError, match="shard size"):
        shard_plan([10, -1])


# --------------------------------------------------------------------------- with torch


@pytest.fixture(scope="module")
def sharded(tmp_path_factory: pytest.TempPathFactory) -> Truth:
    """537 train instances in six shards of up to 100 rows (row groups of 64)."""
    root = tmp_path_factory.mktemp("parallel") / "ds"
    return write_dataset(root, rows={"train": 537, "validation": 20, "test": 20}, shard_rows=100)


def _drain(loader: Any, torch: Any) -> tuple[list[int], Any, Any]:
    """One epoch of `loader`: instance numbers (decoded from x), x, y."""
    xs, ys = [], []
    for xb, yb in loader:  # copied out of the workers' shared memory at once
        xs.append(xb.numpy().copy())
        ys.append(yb.numpy().copy())
        del xb, yb
    # drop the weak references to the workers' (now freed) shared memory at once, not at exit
    torch.multiprocessing.reductions.shared_cache.free_dead_references()
    if not xs:
        return [], np.zeros(0, np.float32), np.zeros(0, np.float32)
    x, y = np.concatenate(xs), np.concatenate(ys)
    g = (x[:, 0] // 10000).astype(np.int64).tolist()  # ranges encode the instance number
    return g, x, y


def _read(tds: Any, torch: Any, num_workers: int, **kw: Any) -> tuple[list[int], Any, Any]:
    loader = torch.utils.data.DataLoader(tds, batch_size=32, num_workers=num_workers, **kw)
    out = _drain(loader, torch)
    del loader
    return out


def test_workers_and_ranks_read_every_instance_once(sharded: Truth) -> None:
    torch = pytest.importorskip("torch")
    ds = load(sharded.root, view="1d")
    ids = ds.instance_ids
    want_x, want_y = ds.arrays()
    g_to_index = {int(g): i for i, g in enumerate(sharded.g["train"])}
    seen: list[int] = []
    orders = []
    for rank in range(2):
        tds = ds.torch(shuffle=True, seed=3, rank=rank, world_size=2, buffer=50)
        assert isinstance(tds, torch.utils.data.IterableDataset)
        g, x, y = _read(tds, torch, num_workers=2)
        assert len(g) == len(tds)
        index = [g_to_index[v] for v in g]
        seen.extend(index)
        orders.append(index)
        np.testing.assert_array_equal(x, want_x[index])  # same x as the map-style dataset
        np.testing.assert_array_equal(y, want_y[index])
        assert [ids[i] for i in index] == [sharded.instance_id(v) for v in g]
    assert sorted(seen) == list(range(len(ds)))  # every instance exactly once
    assert all(o != sorted(o) for o in orders)  # shuffled
    mapped = ds.torch()
    i = orders[0][0]
    np.testing.assert_array_equal(mapped[i][0].numpy(), want_x[i])


@pytest.mark.parametrize("even", ["drop", "pad"])
def test_even_ranks_with_workers(sharded: Truth, even: str) -> None:
    """DDP: 2 ranks x 2 workers yield the same count; 537 instances, so one is dropped or one
    read twice."""
    torch = pytest.importorskip("torch")
    ds = load(sharded.root, view="1d")
    want_x, want_y = ds.arrays()
    g_to_index = {int(g): i for i, g in enumerate(sharded.g["train"])}
    counts, seen = [], Counter[int]()
    for rank in range(2):
        tds = ds.torch(seed=5, rank=rank, world_size=2, even=even)
        tds.set_epoch(2)
        g, x, y = _read(tds, torch, num_workers=2)
        index = [g_to_index[v] for v in g]
        np.testing.assert_array_equal(x, want_x[index])
        np.testing.assert_array_equal(y, want_y[index])
        assert len(set(index)) == len(index)  # a rank never reads an instance twice
        counts.append(len(index))
        assert len(tds) == len(index)
        seen.update(index)
    if even == "drop":
        assert counts == [268, 268]
        assert max(seen.values()) == 1 and len(seen) == 536  # at most once; one dropped
    else:
        assert counts == [269, 269]
        assert set(seen) == set(range(537)) and sum(seen.values()) == 538  # one read twice


@pytest.mark.parametrize("num_workers", [0, 1, 2])
def test_len_is_what_a_rank_yields(
    tmp_path_factory: pytest.TempPathFactory, sharded: Truth, num_workers: int
) -> None:
    torch = pytest.importorskip("torch")
    one = tmp_path_factory.getbasetemp() / "one-shard"
    if not one.exists():  # fewer shards than readers: blocks
        write_dataset(one, rows={"train": 203}, shard_rows=1000)
    for root, world_size in [(sharded.root, 2), (one, 3)]:
        ds = load(root, view="1d")
        total = 0
        for rank in range(world_size):
            tds = ds.torch(seed=2, rank=rank, world_size=world_size)
            g, _, _ = _read(tds, torch, num_workers=num_workers)
            assert len(g) == len(tds)
            total += len(g)
        assert total == len(ds)


@pytest.mark.parametrize("context", [None, "spawn"])
def test_persistent_workers_see_set_epoch(sharded: Truth, context: str | None) -> None:
    torch = pytest.importorskip("torch")
    ds = load(sharded.root, view="1d")
    tds = ds.torch(seed=8, rank=1, world_size=2, buffer=64)
    loader = torch.utils.data.DataLoader(
        tds,
        batch_size=32,
        num_workers=2,
        persistent_workers=True,
        multiprocessing_context=context,
    )
    first, _, _ = _drain(loader, torch)
    tds.set_epoch(1)
    second, _, y = _drain(loader, torch)
    del loader
    assert second != first and len(second) == len(first) == len(tds)  # a new plan
    fresh = ds.torch(seed=8, rank=1, world_size=2, buffer=64)
    assert _read(fresh, torch, num_workers=2)[0] == first
    fresh.set_epoch(1)
    assert _read(fresh, torch, num_workers=2)[0] == second  # what a new loader reads
    np.testing.assert_array_equal(
        y, np.asarray([sharded.angular(v, 47) for v in second], np.float32)
    )


def test_set_epoch_reshuffles(sharded: Truth) -> None:
    torch = pytest.importorskip("torch")
    ds = load(sharded.root, view="1d")
    tds = ds.torch(seed=1, rank=0, world_size=1)
    first, _, _ = _read(tds, torch, num_workers=0)
    again, _, _ = _read(tds, torch, num_workers=0)
    assert first == again and sorted(first) == sharded.g["train"].tolist()
    tds.set_epoch(1)
    second, _, y = _read(tds, torch, num_workers=2)
    assert second != first and sorted(second) == sharded.g["train"].tolist()
    assert len(tds) == len(ds)
    want = [sharded.angular(v, 47) for v in second]
    np.testing.assert_array_equal(y, np.asarray(want, np.float32))


def test_in_order_and_pickled(sharded: Truth) -> None:
    torch = pytest.importorskip("torch")
    ds = load(sharded.root, view="1d")
    tds = ds.torch(shuffle=False, rank=0, world_size=1)
    g, _, _ = _read(tds, torch, num_workers=0)
    assert g == sharded.g["train"].tolist()
    again = pickle.loads(pickle.dumps(tds))  # what spawned DataLoader workers receive
    assert type(again).__name__ == "TorchStudIterable"
    assert _read(again, torch, num_workers=0)[0] == g
    shuffled = ds.torch(seed=2, rank=0, world_size=1)
    shuffled.set_epoch(3)
    copy = pickle.loads(pickle.dumps(shuffled))  # a plain pickle copies the epoch
    assert copy.epoch == 3
    copy.set_epoch(4)
    assert shuffled.epoch == 3
    assert type(ds.torch()).__name__ == "TorchStudDataset"  # map-style stays the default
    with pytest.raises(UsageError, match="both rank and world_size"):
        ds.torch(rank=0)
    with pytest.raises(UsageError, match="even"):
        ds.torch(even="yes")


def test_one_shard_across_ranks(tmp_path: Path) -> None:
    """Fewer shards than readers: blocks of one shard, still each instance once, each reader
    decoding only the row groups (of 64 rows) holding its block."""
    torch = pytest.importorskip("torch")
    truth = write_dataset(tmp_path / "ds", rows={"train": 1000}, shard_rows=1000)
    ds = load(truth.root, view="1d")
    seen: list[int] = []
    for rank in range(2):
        g, _, _ = _read(ds.torch(seed=4, rank=rank, world_size=2), torch, num_workers=2)
        assert g
        seen.extend(g)
    assert sorted(seen) == truth.g["train"].tolist()
    first = int(truth.g["train"][0])
    for rank in range(4):
        fresh = load(truth.root, view="1d")
        g, x, _ = _read(fresh.torch(seed=4, rank=rank, world_size=4), torch, num_workers=0)
        assert len(g) == 250
        want = np.stack([truth.ranges(v)[-12:].reshape(-1) for v in g])
        np.testing.assert_array_equal(x, want)
        groups = fresh._shardset.shards[0].groups
        assert groups is not None and not fresh._shardset.shards[0].loaded
        touched = np.unique((np.asarray(g) - first) // 64)
        assert np.flatnonzero(groups).tolist() == touched.tolist()  # only its own row groups


@pytest.mark.parametrize("num_workers", [0, 2])
def test_batches_are_the_items_grouped(sharded: Truth, num_workers: int) -> None:
    """batch_size=B yields (x, y) batches of B (fewer only at the end of a reader's share)
    holding exactly the instances the item mode yields for the same seed and epoch (in the same
    order with one reader); over two ranks every instance once."""
    torch = pytest.importorskip("torch")
    ds = load(sharded.root, view="1d")
    seen: list[int] = []
    for rank in range(2):
        kw: dict[str, Any] = {"seed": 5, "rank": rank, "world_size": 2, "buffer": 40}
        item_g, item_x, item_y = _read(ds.torch(**kw), torch, num_workers)
        tds = ds.torch(batch_size=32, **kw)
        loader = torch.utils.data.DataLoader(tds, batch_size=None, num_workers=num_workers)
        xs, ys = [], []
        for xb, yb in loader:
            assert xb.shape[1:] == (12 * 16,) and yb.dim() == 1
            xs.append(xb.numpy().copy())
            ys.append(yb.numpy().copy())
            del xb, yb  # let go of the workers' shared memory at once, not at exit
        del loader
        torch.multiprocessing.reductions.shared_cache.free_dead_references()
        sizes = [len(x) for x in xs]
        readers = max(1, num_workers)
        assert sum(k != 32 for k in sizes) <= readers  # one short batch per reader at most
        assert len(tds) <= len(sizes) <= len(tds) + readers - 1
        x = np.concatenate(xs)
        g = (x[:, 0] // 10000).astype(np.int64).tolist()  # ranges encode the instance number
        if num_workers == 0:
            assert g == item_g
            np.testing.assert_array_equal(x, item_x)
            np.testing.assert_array_equal(np.concatenate(ys), item_y)
        else:  # the workers' batches interleave differently from their items
            assert sorted(g) == sorted(item_g)
        seen.extend(g)
    assert sorted(seen) == sorted(sharded.g["train"].tolist())
    with pytest.raises(UsageError, match="batch_size"):
        ds.torch(batch_size=0)
