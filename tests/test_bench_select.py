"""Algorithm 1's control flow and the grouped folds (no torch needed)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from studkit.bench import _torch
from studkit.bench.folds import fold_indices, grouped_folds, parse_instance_ids
from studkit.bench.select import CVScore, SelectConfig, algorithm1, parse_lengths
from studkit.errors import MissingDependencyError, UsageError


def _score(value: float) -> CVScore:
    return CVScore(r2_m=value, r2=value, rmse=1 - value, epochs=1)


def test_algorithm1_grows_hidden_until_no_improvement() -> None:
    table = {
        1: [0.10, 0.20, 0.15, 0.90],  # stops at 192 (0.15 <= 0.20): 256 never tried
        2: [0.50, 0.50],  # an equal score stops the growth too (R*_L >= R breaks)
        3: [0.30, 0.40, 0.60, 0.70],  # grows to the largest size
    }
    calls: list[tuple[int, int]] = []

    def scorer(length: int, hidden: int) -> CVScore:
        calls.append((length, hidden))
        return _score(table[length][hidden // 64 - 1])

    config = SelectConfig(max_hidden=256, progress=False)
    results, best = algorithm1([1, 2, 3], scorer, config)
    assert [(r.length, r.hidden, r.score.r2_m) for r in results] == [
        (1, 128, 0.20),
        (2, 64, 0.50),
        (3, 256, 0.70),
    ]
    assert calls == [(1, 64), (1, 128), (1, 192), (2, 64), (2, 128)] + [
        (3, h) for h in (64, 128, 192, 256)
    ]
    assert best == 3


def test_algorithm1_keeps_a_first_size_below_minus_100_flagged() -> None:
    results, best = algorithm1(
        [1, 2],
        lambda length, h: _score(-500.0 if length == 1 else 0.1),
        SelectConfig(progress=False),
    )
    assert results[0].hidden == 64
    assert len(results[0].tried) == 1
    assert best == 2


def test_parse_lengths() -> None:
    assert parse_lengths("1-4,12") == [1, 2, 3, 4, 12]
    assert parse_lengths("12") == [12]
    with pytest.raises(UsageError, match="longer than the instances"):
        parse_lengths("1-60", limit=48)
    with pytest.raises(UsageError, match="lengths must"):
        parse_lengths("a-b")
    with pytest.raises(UsageError, match="positive"):
        parse_lengths("0-3")


def test_grouped_folds_never_share_a_sample_across_folds() -> None:
    window = 10
    recs = ["a"] * 300 + ["b"] * 200
    ends = np.r_[np.arange(9, 309), np.arange(9, 209)]
    perm = np.random.default_rng(1).permutation(500)  # input order must not matter
    recs_p, ends_p = [recs[i] for i in perm], ends[perm]
    folds = grouped_folds(recs_p, ends_p, window, 5, seed=3)
    kept = folds >= 0
    assert set(np.unique(folds[kept]).tolist()) == set(range(5))
    assert kept.mean() > 0.7
    for rec in ("a", "b"):
        mine = np.array([r == rec for r in recs_p]) & kept
        e, f = ends_p[mine], folds[mine]
        gap = np.abs(e[:, None] - e[None, :])
        assert not np.any((gap < window) & (f[:, None] != f[None, :]))
    train, val = fold_indices(folds, 2)
    assert np.intersect1d(train, val).size == 0
    assert train.size + val.size == kept.sum()


def test_grouped_folds_refuse_too_few() -> None:
    with pytest.raises(UsageError, match="folds"):
        grouped_folds(["a", "a"], [1, 2], 1, 5)


def test_parse_instance_ids() -> None:
    recs, ends = parse_instance_ids(["day1/a/47", "b/100"])
    assert recs == ["day1/a", "b"]
    assert ends.tolist() == [47, 100]


def test_missing_torch_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    _torch.require_torch.cache_clear()
    monkeypatch.setitem(sys.modules, "torch", None)
    try:
        with pytest.raises(MissingDependencyError, match=r"studkit\[bench\]"):
            _torch.require_torch()
    finally:
        _torch.require_torch.cache_clear()
