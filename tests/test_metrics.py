"""studkit.metrics against values worked out by hand and against the paper's Table I."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studkit import metrics
from studkit.errors import UsageError


def test_regression_metrics_by_hand() -> None:
    y, p = [1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 3.0, 5.0]
    # errors 0, 0, 0, 1: SSE = 1, SST = 2.25 + 0.25 + 0.25 + 2.25 = 5
    assert metrics.rmse(y, p) == pytest.approx(0.5)
    assert metrics.mae(y, p) == pytest.approx(0.25)
    assert metrics.r2(y, p) == pytest.approx(0.8)
    # N = 4, L = 1, n = 1: 1 - 0.2 * 3 / 2
    assert metrics.r2_modified(y, p, 1, 1) == pytest.approx(0.7)
    report = metrics.regression_report(y, p, 1, 1)
    assert report == pytest.approx({"n": 4, "rmse": 0.5, "mae": 0.25, "r2": 0.8, "r2_m": 0.7})


def test_r2_of_the_mean_and_of_zero() -> None:
    y = np.array([-1.0, 1.0, -1.0, 1.0])
    assert metrics.r2(y, np.zeros(4)) == pytest.approx(0.0)
    assert metrics.r2(y, y) == pytest.approx(1.0)
    assert math.isnan(metrics.r2([2.0, 2.0], [1.0, 2.0]))


@pytest.mark.parametrize(
    ("r2", "length", "expected"),
    [(0.8455, 12, 0.8448), (0.8542, 12, 0.8535), (0.8785, 36, 0.8770)],
)
def test_r2m_reproduces_table_one(r2: float, length: int, expected: float) -> None:
    # The paper's N = 45,078 instances and n = 16 sonars; its R² are rounded to 4 places.
    assert metrics.r2m_from_r2(r2, 45_078, length, 16) == pytest.approx(expected, abs=1e-4)
    assert round(metrics.r2m_from_r2(0.8455, 45_078, 12, 16), 4) == 0.8448


def test_r2m_undefined_without_degrees_of_freedom() -> None:
    assert math.isnan(metrics.r2m_from_r2(0.9, 193, 12, 16))
    assert math.isnan(metrics.r2m_from_r2(math.nan, 1000, 1, 1))


def test_classification_metrics_by_hand() -> None:
    t, p = [0, 0, 1, 1, 2], [0, 1, 1, 1, 0]
    assert metrics.accuracy(t, p) == pytest.approx(0.6)
    # F1: class 0 = 2/(2+1+1) = 0.5, class 1 = 4/(4+1) = 0.8, class 2 = 0
    assert metrics.macro_f1(t, p) == pytest.approx((0.5 + 0.8 + 0.0) / 3)
    assert metrics.macro_f1(t, p, n_classes=4) == pytest.approx(1.3 / 4)
    assert metrics.classification_report(t, t) == {"accuracy": 1.0, "macro_f1": 1.0}


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(UsageError, match="y_true has 2"):
        metrics.rmse([1, 2], [1, 2, 3])
    with pytest.raises(UsageError):
        metrics.mae([], [])
    with pytest.raises(UsageError):
        metrics.accuracy([1], [1, 2])
