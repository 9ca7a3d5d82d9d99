"""Grouped k-fold assignment of overlapping DST windows (numpy only).

Instances of one recording overlap when their ends are less than a window apart, so a random
k-fold would put near-copies of a validation instance into training. Instances are sorted by
(recording, end), cut into contiguous blocks, the blocks dealt to folds (seeded, balanced), and
every instance whose window shares a sample with an *earlier* instance of another fold is
dropped (fold -1). One-sided purging is enough: of two kept instances in different folds, the
later one had the earlier one to test against, so no kept pair overlaps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from studkit.errors import UsageError

__all__ = ["fold_indices", "grouped_folds", "parse_instance_ids"]

I64 = npt.NDArray[np.int64]


def parse_instance_ids(ids: Sequence[str]) -> tuple[list[str], I64]:
    """(recording, end) of each `{recording}/{end}` instance id."""
    recordings, ends = [], []
    for text in ids:
        rec, _, end = text.rpartition("/")
        recordings.append(rec)
        ends.append(int(end))
    return recordings, np.asarray(ends, dtype=np.int64)


def grouped_folds(
    recordings: Sequence[str],
    ends: npt.ArrayLike,
    window: int,
    folds: int,
    *,
    seed: int = 0,
    blocks_per_fold: int = 2,
) -> I64:
    """Fold (0..folds-1) of every instance, or -1 where it was dropped for overlap.

    `window`: samples per instance (instances of a recording overlap when their ends differ by
    less). Returned in the input order.
    """
    end = np.asarray(ends, dtype=np.int64).reshape(-1)
    n = end.size
    if len(recordings) != n:
        msg = f"{len(recordings)} recordings for {n} ends"
        raise UsageError(msg)
    if folds < 2 or n < folds:
        msg = f"k-fold needs 2 <= folds <= instances, got {folds} folds for {n} instances"
        raise UsageError(msg)
    _, rec_code = np.unique(np.asarray(recordings, dtype=object).astype(str), return_inverse=True)
    order = np.lexsort((end, rec_code))
    n_blocks = min(folds * blocks_per_fold, n)
    block = (np.arange(n, dtype=np.int64) * n_blocks) // n
    deal = np.random.default_rng(seed).permutation(np.arange(n_blocks) % folds)
    fold_sorted = deal[block].astype(np.int64)
    rec_sorted, end_sorted = rec_code[order], end[order]
    keep = np.ones(n, dtype=bool)
    starts = np.flatnonzero(np.r_[True, rec_sorted[1:] != rec_sorted[:-1]])
    stops = np.r_[starts[1:], n]
    for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
        e, f = end_sorted[a:b], fold_sorted[a:b]
        for g in range(folds):
            # latest end of fold g strictly before each position (-inf where none)
            mark = np.where(f == g, e, np.iinfo(np.int64).min // 2)
            prev = np.maximum.accumulate(np.r_[np.iinfo(np.int64).min // 2, mark[:-1]])
            clash = (f != g) & (e - prev < window)
            keep[a:b] &= ~clash
    result = np.empty(n, dtype=np.int64)
    result[order] = np.where(keep, fold_sorted, -1)
    return result


def fold_indices(assignment: npt.ArrayLike, fold: int) -> tuple[I64, I64]:
    """(train, validation) instance indices for one fold of an assignment."""
    a = np.asarray(assignment, dtype=np.int64)
    return np.flatnonzero((a >= 0) & (a != fold)), np.flatnonzero(a == fold)
