"""Per-sensor and label statistics of a split, over the distinct samples its instances cover."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

QUANTILES = {"q01": 0.01, "q50": 0.5, "q99": 0.99}


def summarise(values: npt.NDArray[Any]) -> dict[str, Any]:
    """count, mean, std, min, max, q01, q50, q99 along axis 0 (a list per column for 2-D input)."""
    v = values.astype(np.float64)
    count = int(v.shape[0])

    def fmt(x: npt.NDArray[np.float64] | np.float64) -> Any:
        return np.asarray(x).tolist()

    if count == 0:
        empty: Any = [None] * v.shape[1] if v.ndim == 2 else None
        return {"count": 0, **dict.fromkeys(("mean", "std", "min", "max", *QUANTILES), empty)}
    out: dict[str, Any] = {
        "count": count,
        "mean": fmt(v.mean(axis=0)),
        "std": fmt(v.std(axis=0)),
        "min": fmt(v.min(axis=0)),
        "max": fmt(v.max(axis=0)),
    }
    for key, q in QUANTILES.items():
        out[key] = fmt(np.quantile(v, q, axis=0))
    return out


def covered(ends: npt.NDArray[np.int64], length: int, n_samples: int) -> npt.NDArray[np.bool_]:
    """Mask of the samples that at least one window ending at `ends` covers."""
    mark = np.zeros(n_samples + 1, dtype=np.int64)
    np.add.at(mark, ends - (length - 1), 1)
    np.add.at(mark, ends + 1, -1)
    return np.cumsum(mark[:-1]) > 0


def split_statistics(
    parts: Sequence[
        tuple[npt.NDArray[np.float32], dict[str, npt.NDArray[Any]], npt.NDArray[np.bool_]]
    ],
    *,
    classes: Sequence[str] = (),
    n_sensors: int,
) -> dict[str, Any]:
    """Statistics from (ranges, labels, covered-mask) per recording."""
    ranges = [r[m] for r, _, m in parts]
    out: dict[str, Any] = {
        "split": "train",
        "ranges": summarise(
            np.concatenate(ranges) if ranges else np.zeros((0, n_sensors), np.float32)
        ),
    }
    label_keys = sorted({k for _, labels, _ in parts for k in labels})
    for key in label_keys:
        vals = np.concatenate([labels[key][m] for _, labels, m in parts])
        if key == "action":
            counts = np.bincount(vals.astype(np.int64), minlength=len(classes))
            out["action"] = {
                "count": int(vals.size),
                "classes": dict(zip(classes, counts.tolist(), strict=False)),
            }
        else:
            out[key] = summarise(vals)
    return out
