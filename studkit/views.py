"""1-D / 2-D / 3-D views of DST instances (SPEC.md section 6), vectorised over a batch.

A view maps a batch of instance ranges `(B, T, n)` (index 0 the oldest sample, T - 1 the newest)
to the network input `x`:

- `1d`: the newest L samples flattened time-major, `(B, L * n)`;
- `2d`: the newest L samples as one image, `(B, 1, L, n)`, rows = time, columns = sensor;
- `3d`: the newest 3L samples as three images, `(B, 3, L, n)`, channel 0 the oldest L.

Images are resized as the paper does: every row repeated `ceil(H / L)` times and every column
`ceil(W / n)` times (element-wise, not tiling), then cropped centred with the start at
`floor(excess / 2)`. The resize is a pure gather with precomputed index arrays, so it never
materialises the repeated image.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal, TypeVar

import numpy as np
import numpy.typing as npt

from studkit.errors import UsageError

__all__ = [
    "DEFAULT_LENGTH",
    "DEFAULT_SIZE",
    "Normalize",
    "SizeArg",
    "View",
    "ViewSpec",
    "resize_indices",
]

F32 = npt.NDArray[np.float32]
I64 = npt.NDArray[np.int64]

DEFAULT_LENGTH = 12
"""L: samples per image (the paper's 12 = 1.2 s at 10 Hz)."""
DEFAULT_SIZE = (66, 200)
"""(height, width) the paper resizes each 2-D / 3-D channel to."""
PAPER_CENTRE = 2.5
PAPER_SCALE = 5.0

SizeArg = tuple[int, int] | None | Literal["auto"]
"""`"auto"`: (66, 200) for 2d and 3d, no resize for 1d; None: the raw shape."""


class View(enum.StrEnum):
    """Which arrangement of the newest samples a network sees."""

    ONE_D = "1d"
    TWO_D = "2d"
    THREE_D = "3d"

    @property
    def channels(self) -> int:
        """Consecutive blocks of L samples the view uses (3 for 3d, else 1)."""
        return 3 if self is View.THREE_D else 1


class Normalize(enum.StrEnum):
    """`paper`: (x - 2.5) / 5; `standard`: per sensor (x - mean) / std of the train split."""

    PAPER = "paper"
    STANDARD = "standard"


E = TypeVar("E", bound=enum.StrEnum)


def _parse_enum(cls: type[E], value: E | str, what: str) -> E:
    try:
        return cls(value)
    except ValueError:
        choices = ", ".join(repr(m.value) for m in cls)
        msg = f"unknown {what} {value!r}; choose one of {choices}"
        raise UsageError(msg) from None


@lru_cache(maxsize=64)
def _axis_index(target: int, source: int) -> I64:
    rep = max(1, math.ceil(target / source))
    start = (source * rep - target) // 2
    idx = (start + np.arange(target, dtype=np.int64)) // rep
    idx.flags.writeable = False
    return idx


def resize_indices(length: int, n_sensors: int, size: tuple[int, int]) -> tuple[I64, I64]:
    """Row and column source indices of the paper's repeat-then-centre-crop resize.

    Output row r comes from input row `rows[r]` and output column c from `cols[c]`: with
    `rep = max(1, ceil(target / source))` and `start = floor((source * rep - target) / 2)`,
    `index = (start + arange(target)) // rep`. For L = 12, n = 16, (66, 200) that is rows 3:69 of
    the 72 repeated rows and columns 4:204 of the 208 repeated columns.
    """
    height, width = size
    return _axis_index(height, length), _axis_index(width, n_sensors)


@lru_cache(maxsize=64)
def _gather_indices(length: int, n: int, size: tuple[int, int], channels: int) -> tuple[I64, I64]:
    """Rows into the (channels * L) stacked tail (channel c reads rows c * L + rows), columns."""
    rows, cols = resize_indices(length, n, size)
    stacked = (np.arange(channels, dtype=np.int64)[:, None] * length + rows).reshape(-1)
    stacked.flags.writeable = False
    return stacked, cols


def _parse_size(size: SizeArg, view: View) -> tuple[int, int] | None:
    if isinstance(size, str):
        if size != "auto":
            msg = f"size must be (height, width), None or 'auto', got {size!r}"
            raise UsageError(msg)
        return None if view is View.ONE_D else DEFAULT_SIZE
    if size is None:
        return None
    if view is View.ONE_D:
        msg = f"size={size!r} does not apply to the 1d view (a flat vector); use 2d or 3d"
        raise UsageError(msg)
    try:
        height, width = (int(v) for v in size)
    except (TypeError, ValueError):
        msg = f"size must be two positive integers (height, width), got {size!r}"
        raise UsageError(msg) from None
    if height < 1 or width < 1 or (height, width) != tuple(size):
        msg = f"size must be two positive integers (height, width), got {size!r}"
        raise UsageError(msg)
    return height, width


@dataclass(frozen=True)
class ViewSpec:
    """A view, its L, its resize target and its normalisation: maps a `(B, T, n)` batch to x.

    `mean` and `std` (one per sensor) are needed for `Normalize.STANDARD` only; a sensor whose std
    is 0 (constant over the train split) is only centred, as scikit-learn's StandardScaler does.
    """

    view: View
    length: int = DEFAULT_LENGTH
    size: tuple[int, int] | None = None
    """(height, width) of each 2d / 3d channel, None for the raw (L, n); :meth:`create` applies
    the paper's (66, 200) by default."""
    normalize: Normalize | None = None
    mean: tuple[float, ...] | None = None
    std: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.length < 1:
            msg = f"view length must be at least 1, got {self.length}"
            raise UsageError(msg)
        if self.view is View.ONE_D and self.size is not None:
            msg = "the 1d view takes no size (it is a flat vector)"
            raise UsageError(msg)
        if self.size is not None and (len(self.size) != 2 or min(self.size) < 1):
            msg = f"size must be two positive integers (height, width), got {self.size!r}"
            raise UsageError(msg)
        if self.normalize is Normalize.STANDARD:
            if self.mean is None or self.std is None or len(self.mean) != len(self.std):
                msg = "standard normalisation needs a per-sensor mean and std of equal length"
                raise UsageError(msg)
            if not all(math.isfinite(v) for v in (*self.mean, *self.std)):
                msg = "standard normalisation needs finite per-sensor mean and std"
                raise UsageError(msg)

    @classmethod
    def create(
        cls,
        view: View | str,
        *,
        length: int | None = None,
        size: SizeArg = "auto",
        normalize: Normalize | str | None = None,
        mean: tuple[float, ...] | None = None,
        std: tuple[float, ...] | None = None,
    ) -> ViewSpec:
        """A spec from user-facing values (strings accepted), with clear errors."""
        v = _parse_enum(View, view, "view")
        norm = None if normalize is None else _parse_enum(Normalize, normalize, "normalize")
        if length is None:
            length = DEFAULT_LENGTH
        if isinstance(length, bool) or not isinstance(length, int | np.integer):
            msg = f"length must be an integer, got {length!r}"
            raise UsageError(msg)
        return cls(
            view=v,
            length=int(length),
            size=_parse_size(size, v),
            normalize=norm,
            mean=mean,
            std=std,
        )

    @property
    def samples(self) -> int:
        """How many of the newest samples of each instance the view reads (L, or 3L for 3d)."""
        return self.view.channels * self.length

    def check_instance_length(self, instance_length: int) -> None:
        """Refuse a view that needs more samples than an instance holds."""
        if self.samples > instance_length:
            times = "3 x " if self.view is View.THREE_D else ""
            msg = (
                f"the {self.view.value} view with length {self.length} needs {times}"
                f"{self.length} = {self.samples} samples per instance, but the instances hold "
                f"only {instance_length}; pass a smaller length"
            )
            raise UsageError(msg)

    def item_shape(self, n_sensors: int) -> tuple[int, ...]:
        """Shape of one x (without the batch axis)."""
        if self.view is View.ONE_D:
            return (self.length * n_sensors,)
        height, width = self.size if self.size is not None else (self.length, n_sensors)
        return (self.view.channels, height, width)

    def _normalised(self, tail: F32) -> F32:
        if self.normalize is Normalize.PAPER:
            return (tail - np.float32(PAPER_CENTRE)) / np.float32(PAPER_SCALE)
        if self.normalize is Normalize.STANDARD:
            n = tail.shape[-1]
            if self.mean is None or self.std is None or len(self.mean) != n:
                msg = (
                    f"standard normalisation has statistics for {len(self.mean or ())} sensors, "
                    f"the batch has {n}"
                )
                raise UsageError(msg)
            mean = np.asarray(self.mean, dtype=np.float32)
            std = np.asarray(self.std, dtype=np.float32)
            std = np.where(std > 0, std, np.float32(1.0)).astype(np.float32)
            return (tail - mean) / std
        return tail

    def apply(self, ranges: npt.ArrayLike) -> F32:
        """x for a batch of instance ranges `(B, T, n)`: a new float32 array `(B, *item_shape)`.

        Only the newest `samples` rows of each instance are read; T may be anything at least that.
        """
        batch = np.asarray(ranges)
        if batch.ndim != 3:
            msg = f"a view needs a batch of ranges (B, T, n), got shape {batch.shape}"
            raise UsageError(msg)
        t = batch.shape[1]
        self.check_instance_length(t)
        return self.transform_tail(batch[:, t - self.samples :, :], copy=True)

    def transform_tail(self, tail: npt.NDArray[Any], *, copy: bool = False) -> F32:
        """x from exactly the newest `samples` rows of each instance, `(B, samples, n)`.

        The fast path for callers that already cut the tail (the loader). With `copy=False` the
        result may be `tail` itself, reshaped, when the view needs no work (no resize, no
        normalisation); pass `copy=True` when `tail` is a view of data that must not be shared.
        """
        b, _, n = tail.shape
        normed = self._normalised(tail.astype(np.float32, copy=False))
        if self.view is View.ONE_D or self.size is None:
            out = normed.reshape(b, *self.item_shape(n))
            return out.copy() if copy and np.may_share_memory(out, tail) else out
        rows, cols = _gather_indices(self.length, n, self.size, self.view.channels)
        # Two gathers, both with precomputed indices: columns on the small (B, kL, n) tail, then
        # whole output rows (contiguous runs of W floats). Measured ~2x faster than a single
        # element-wise gather of the flat index, and the intermediate is only (B, kL, W).
        wide: F32 = np.take(normed, cols, axis=2, mode="clip")
        image: F32 = np.take(wide, rows, axis=1, mode="clip")
        return image.reshape(b, *self.item_shape(n))

    def describe(self) -> dict[str, Any]:
        """The spec as plain values (for reprs and logs)."""
        return {
            "view": self.view.value,
            "length": self.length,
            "size": self.size,
            "normalize": None if self.normalize is None else self.normalize.value,
        }
