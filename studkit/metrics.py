"""Evaluation metrics of the STUD benchmark (numpy only).

Regression: RMSE, MAE, R² (paper Eq. 2) and the paper's modified R², R²_M (Eq. 3),
`1 - (1 - R²)(N - 1) / (N - L·n - 1)` with L the sequence length and n the sensor count.
Classification: accuracy and macro-F1.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from studkit.errors import UsageError

__all__ = [
    "accuracy",
    "classification_report",
    "macro_f1",
    "mae",
    "r2",
    "r2_modified",
    "r2m_from_r2",
    "regression_report",
    "rmse",
]

F64 = npt.NDArray[np.float64]


def _pair(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> tuple[F64, F64]:
    t = np.asarray(y_true, dtype=np.float64).reshape(-1)
    p = np.asarray(y_pred, dtype=np.float64).reshape(-1)
    if t.shape != p.shape:
        msg = f"y_true has {t.size} values, y_pred {p.size}"
        raise UsageError(msg)
    if t.size == 0:
        msg = "metrics need at least one value"
        raise UsageError(msg)
    return t, p


def rmse(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> float:
    """Root mean squared error."""
    t, p = _pair(y_true, y_pred)
    return float(np.sqrt(np.mean((t - p) ** 2)))


def mae(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> float:
    """Mean absolute error."""
    t, p = _pair(y_true, y_pred)
    return float(np.mean(np.abs(t - p)))


def r2(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> float:
    """R² = 1 - SSE / SST over all N values (Eq. 2); NaN when y_true is constant."""
    t, p = _pair(y_true, y_pred)
    sst = float(np.sum((t - t.mean()) ** 2))
    sse = float(np.sum((t - p) ** 2))
    return 1.0 - sse / sst if sst > 0 else math.nan


def r2m_from_r2(value: float, n: int, length: int, n_sensors: int) -> float:
    """R²_M of Eq. 3 from R², N values, sequence length L and n sensors; NaN if N <= L·n + 1."""
    dof = n - length * n_sensors - 1
    if dof <= 0 or not math.isfinite(value):
        return math.nan
    return 1.0 - (1.0 - value) * (n - 1) / dof


def r2_modified(y_true: npt.ArrayLike, y_pred: npt.ArrayLike, length: int, n_sensors: int) -> float:
    """R²_M (Eq. 3) of predictions from inputs of L samples of n sensors."""
    t, p = _pair(y_true, y_pred)
    return r2m_from_r2(r2(t, p), t.size, length, n_sensors)


def regression_report(
    y_true: npt.ArrayLike, y_pred: npt.ArrayLike, length: int, n_sensors: int
) -> dict[str, float]:
    """rmse, mae, r2 and r2_m (the latter for inputs of L samples of n sensors)."""
    t, p = _pair(y_true, y_pred)
    value = r2(t, p)
    return {
        "n": float(t.size),
        "rmse": rmse(t, p),
        "mae": mae(t, p),
        "r2": value,
        "r2_m": r2m_from_r2(value, t.size, length, n_sensors),
    }


def _labels(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> tuple[Any, Any]:
    t = np.asarray(y_true).reshape(-1)
    p = np.asarray(y_pred).reshape(-1)
    if t.shape != p.shape or t.size == 0:
        msg = f"need equal, non-empty label arrays, got {t.size} and {p.size}"
        raise UsageError(msg)
    return t, p


def accuracy(y_true: npt.ArrayLike, y_pred: npt.ArrayLike) -> float:
    """Fraction of predictions equal to the true class."""
    t, p = _labels(y_true, y_pred)
    return float(np.mean(t == p))


def macro_f1(y_true: npt.ArrayLike, y_pred: npt.ArrayLike, n_classes: int | None = None) -> float:
    """Unweighted mean of per-class F1 over classes 0..n_classes-1 (default: those seen).

    A class with no true and no predicted instance has F1 0 when `n_classes` names it (as
    scikit-learn's `zero_division=0` does for labels passed explicitly).
    """
    t, p = _labels(y_true, y_pred)
    classes = (
        np.arange(n_classes) if n_classes is not None else np.union1d(np.unique(t), np.unique(p))
    )
    scores = []
    for c in classes.tolist():
        tp = float(np.sum((t == c) & (p == c)))
        fp = float(np.sum((t != c) & (p == c)))
        fn = float(np.sum((t == c) & (p != c)))
        denom = 2 * tp + fp + fn
        scores.append(2 * tp / denom if denom > 0 else 0.0)
    return float(np.mean(scores))


def classification_report(
    y_true: npt.ArrayLike, y_pred: npt.ArrayLike, n_classes: int | None = None
) -> dict[str, float]:
    """accuracy and macro_f1."""
    return {
        "accuracy": accuracy(y_true, y_pred),
        "macro_f1": macro_f1(y_true, y_pred, n_classes),
    }
