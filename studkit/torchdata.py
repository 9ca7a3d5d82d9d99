"""`StudDataset.torch()`: one split in one view as a torch Dataset of (x, y) tensors.

With no arguments a map-style `TorchStudDataset` whose `__getitems__` gathers a DataLoader's
whole batch with one `take`; with any argument the sharded IterableDataset of
:mod:`studkit.parallel`. torch is imported only here and only when asked for: the class is built
on first use, and the module `__getattr__` makes `studkit.torchdata.TorchStudDataset` (and the
older name `studkit.loader.TorchStudDataset`) resolvable, so pickle finds it in DataLoader
workers.
"""

from __future__ import annotations

import importlib
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

from studkit.errors import MissingDependencyError

if TYPE_CHECKING:
    from studkit.loader import StudDataset

__all__ = ["TORCH_HINT", "torch_class", "torch_dataset"]

TORCH_HINT = "pip install torch==2.13.0 (or install studkit's 'bench' extra)"


@cache
def torch_class() -> type:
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


def torch_dataset(
    source: StudDataset,
    *,
    shuffle: bool | None = None,
    seed: int | None = None,
    rank: int | None = None,
    world_size: int | None = None,
    buffer: int | None = None,
    even: str | None = None,
    batch_size: int | None = None,
) -> Any:
    """:meth:`StudDataset.torch <studkit.loader.StudDataset.torch>`: map-style with no
    arguments, else :mod:`studkit.parallel`'s IterableDataset (`shuffle` default True, `seed` 0).
    """
    try:
        importlib.import_module("torch.utils.data")
    except ImportError as err:
        msg = f"StudDataset.torch() needs PyTorch, which is not installed: {TORCH_HINT}"
        raise MissingDependencyError(msg) from err
    asked = (shuffle, seed, rank, world_size, buffer, even, batch_size)
    if all(v is None for v in asked):
        return torch_class()(source)
    from studkit.parallel import iterable_class

    return iterable_class()(
        source,
        shuffle=True if shuffle is None else shuffle,
        seed=0 if seed is None else seed,
        rank=rank,
        world_size=world_size,
        buffer=buffer,
        even=even,
        batch_size=batch_size,
    )


def __getattr__(name: str) -> Any:
    """`studkit.torchdata.TorchStudDataset`, made on first lookup (so pickle in workers finds
    it)."""
    if name == "TorchStudDataset":
        return torch_class()
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)
