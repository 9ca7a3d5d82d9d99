"""Arrow columns of a record batch as numpy arrays, for the vectorised row and ledger checks."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

U64 = npt.NDArray[np.uint64]


def _values(col: Any, *shape: int) -> npt.NDArray[Any]:
    """A (nested) fixed-size-list column as one numpy array of `shape`."""
    for _ in shape[1:]:
        col = col.flatten()
    return np.asarray(col.to_numpy(zero_copy_only=False)).reshape(shape)


def _bits(values: npt.NDArray[Any]) -> U64:
    """The bit pattern of each value widened to uint64, so NaN compares equal to itself."""
    return values.view(f"u{values.dtype.itemsize}").astype(np.uint64)


def _first(mask: npt.NDArray[np.bool_], axis: int = 1) -> npt.NDArray[np.intp]:
    """Position of the first True along `axis` (0 where none)."""
    return np.asarray(np.argmax(mask, axis=axis), dtype=np.intp)
