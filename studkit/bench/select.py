"""Algorithm 1: choose the sequence length L by k-fold CV of a growing one-hidden-layer MLP.

For each L the hidden size grows in steps (64, 128, ...) while the fold-averaged validation
R²_M improves; L* is the length with the best such score. The folds are drawn inside the train
split only (:mod:`studkit.bench.folds`, grouped and purged so overlapping windows never straddle
a fold boundary), and all folds of one (L, hidden) train together as one batched model.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from studkit import metrics
from studkit.bench._torch import seed_everything
from studkit.bench.batched import fold_mlp
from studkit.bench.folds import fold_indices, grouped_folds, parse_instance_ids
from studkit.bench.train import require_regression
from studkit.errors import UsageError
from studkit.format.metadata import read_metadata
from studkit.loader import load, resolve_dataset

__all__ = [
    "CVScore",
    "LengthResult",
    "SelectConfig",
    "SelectData",
    "algorithm1",
    "cross_validate",
    "load_select_data",
    "parse_lengths",
]

F32 = npt.NDArray[np.float32]
I64 = npt.NDArray[np.int64]


@dataclass(frozen=True)
class SelectConfig:
    """Options of the search."""

    folds: int = 5
    hidden_step: int = 64
    max_hidden: int = 832
    epochs: int = 50
    patience: int = 3
    batch_size: int = 256
    lr: float = 1e-3
    dropout: float = 0.5
    seed: int = 0
    threads: int | None = None
    batched: bool = True
    """Train all folds as one batched model (False: fold by fold, same results, slower)."""
    progress: bool = True


@dataclass(frozen=True)
class SelectData:
    """The train split for the search: (N, T, n) paper-normalised ranges, labels, folds."""

    x: F32
    y: F32
    folds: I64
    """Fold of each instance, -1 where dropped for overlap."""

    @property
    def instance_length(self) -> int:
        return int(self.x.shape[1])

    @property
    def n_sensors(self) -> int:
        return int(self.x.shape[2])


@dataclass(frozen=True)
class CVScore:
    """Fold-averaged validation scores, each fold at its best epoch by R²_M."""

    r2_m: float
    r2: float
    rmse: float
    epochs: float


@dataclass
class LengthResult:
    """Algorithm 1's outcome for one L: best score, its hidden size, every size tried."""

    length: int
    hidden: int
    score: CVScore
    tried: list[tuple[int, CVScore]] = field(default_factory=list)
    seconds: float = 0.0


def parse_lengths(text: str, limit: int | None = None) -> list[int]:
    """`1-48`, `1,4,12` or `1-12,24` as a sorted list of distinct lengths."""
    out: set[int] = set()
    try:
        for part in text.split(","):
            a, sep, b = part.strip().partition("-")
            lo, hi = int(a), int(b) if sep else int(a)
            out.update(range(lo, hi + 1))
    except ValueError:
        msg = f"lengths must look like 1-48 or 1,4,12, got {text!r}"
        raise UsageError(msg) from None
    if not out or min(out) < 1:
        msg = f"lengths must be positive, got {text!r}"
        raise UsageError(msg)
    if limit is not None and max(out) > limit:
        msg = (
            f"length {max(out)} is longer than the instances ({limit} samples); "
            f"pass --lengths 1-{limit}"
        )
        raise UsageError(msg)
    return sorted(out)


def load_select_data(
    dataset: str | os.PathLike[str], folds: int, seed: int = 0, limit: int | None = None
) -> SelectData:
    """The train split (only) of a dataset as SelectData; `limit` keeps its first instances."""
    root = resolve_dataset(dataset)
    meta = read_metadata(root)
    require_regression(meta, root)
    length = int(meta["instance"]["length"])
    ds = load(root, view="1d", split="train", length=length, normalize="paper", target="angular")
    n = len(ds) if limit is None else min(limit, len(ds))
    if n < folds:
        msg = f"the train split of {root} has {n} instances, too few for {folds} folds"
        raise UsageError(msg)
    x, y = ds.take(np.arange(n))
    recordings, ends = parse_instance_ids(ds.instance_ids[:n])
    assignment = grouped_folds(recordings, ends, length, folds, seed=seed)
    return SelectData(
        x.reshape(n, length, ds.n_sensors), np.asarray(y, np.float32).reshape(-1), assignment
    )


def _fold_sets(data: SelectData, k: int) -> tuple[list[I64], list[I64]]:
    pairs = [fold_indices(data.folds, f) for f in range(k)]
    for f, (tr, va) in enumerate(pairs):
        if tr.size == 0 or va.size == 0:
            msg = f"fold {f} has no training or validation instances; use fewer folds"
            raise UsageError(msg)
    return [p[0] for p in pairs], [p[1] for p in pairs]


def cross_validate(data: SelectData, length: int, hidden: int, config: SelectConfig) -> CVScore:
    """k-fold CV of an MLP(hidden) on the newest `length` samples; scores averaged over folds."""
    if length > data.instance_length:
        msg = f"length {length} is longer than the instances ({data.instance_length} samples)"
        raise UsageError(msg)
    torch = seed_everything(config.seed * 7919 + length * 1009 + hidden, config.threads)
    x = torch.from_numpy(
        np.ascontiguousarray(data.x[:, data.instance_length - length :].reshape(len(data.x), -1))
    )
    y = torch.from_numpy(data.y)
    train_sets, val_sets = _fold_sets(data, config.folds)
    groups = [list(range(config.folds))] if config.batched else [[f] for f in range(config.folds)]
    best: dict[int, tuple[float, float, float, int]] = {}
    for group in groups:
        best.update(_train_group(x, y, group, train_sets, val_sets, length, hidden, config, data))
    scores = [best[f] for f in range(config.folds)]
    return CVScore(*(float(np.mean([s[i] for s in scores])) for i in range(4)))


def _train_group(
    x: Any,
    y: Any,
    group: list[int],
    train_sets: list[I64],
    val_sets: list[I64],
    length: int,
    hidden: int,
    config: SelectConfig,
    data: SelectData,
) -> dict[int, tuple[float, float, float, int]]:
    """Train the folds of `group` as one FoldMLP; per fold (r2_m, r2, rmse, epoch) at best."""
    torch = seed_everything(config.seed * 7919 + length * 1009 + hidden + group[0])
    model = fold_mlp(len(group), x.shape[1], hidden, config.dropout)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr, foreach=True)
    rng = np.random.default_rng(config.seed * 31 + length * 7 + hidden + group[0])
    sizes = [train_sets[f].size for f in group]
    bs = config.batch_size
    steps = max(1, math.ceil(max(sizes) / bs))
    best = dict.fromkeys(group, (-math.inf, math.nan, math.nan, 0))
    stale = dict.fromkeys(group, 0)
    for epoch in range(1, config.epochs + 1):
        model.train()
        active = [j for j, f in enumerate(group) if stale[f] < config.patience]
        sel = None if len(active) == len(group) else torch.tensor(active)
        orders = [np.resize(rng.permutation(train_sets[group[j]]), steps * bs) for j in active]
        index = torch.from_numpy(np.stack(orders))
        for s in range(steps):
            rows = index[:, s * bs : (s + 1) * bs]
            optimiser.zero_grad()
            loss = ((model(x[rows], sel) - y[rows]) ** 2).mean(dim=1).sum()
            loss.backward()
            optimiser.step()
        model.eval()
        with torch.no_grad():
            for j in active:
                f = group[j]
                val = torch.from_numpy(val_sets[f])
                pred = model.forward_fold(j, x[val]).numpy()
                truth = data.y[val_sets[f]]
                value = metrics.r2(truth, pred)
                r2m = metrics.r2m_from_r2(value, truth.size, length, data.n_sensors)
                score = r2m if math.isfinite(r2m) else -math.inf
                if score > best[f][0] or best[f][3] == 0:
                    best[f] = (score, value, metrics.rmse(truth, pred), epoch)
                    stale[f] = 0
                else:
                    stale[f] += 1
        if all(v >= config.patience for v in stale.values()):
            break
    return best


Scorer = Callable[[int, int], CVScore]


def algorithm1(
    lengths: Sequence[int], scorer: Scorer, config: SelectConfig
) -> tuple[list[LengthResult], int]:
    """Algorithm 1 over `lengths` with `scorer(L, hidden)`; the per-length results and L*.

    For each L, hidden = step, 2·step, ... up to max_hidden while the score improves (the first
    size is always kept, as R*_L starts at -100); L* maximises the best score (first on ties).
    """
    results: list[LengthResult] = []
    sizes = list(range(config.hidden_step, config.max_hidden + 1, config.hidden_step))
    if not sizes:
        msg = f"max hidden {config.max_hidden} is below the step {config.hidden_step}"
        raise UsageError(msg)
    bar = tqdm(lengths, desc="lengths", disable=not config.progress)
    for length in bar:
        start = time.perf_counter()
        best_score: CVScore | None = None
        best_hidden = sizes[0]
        tried: list[tuple[int, CVScore]] = []
        for hidden in sizes:
            score = scorer(length, hidden)
            tried.append((hidden, score))
            current = -100.0 if best_score is None else best_score.r2_m
            if not score.r2_m > current:
                break
            best_score, best_hidden = score, hidden
        if best_score is None:  # even the first size scored NaN / -inf: keep it, flagged
            best_score = tried[0][1]
        results.append(
            LengthResult(length, best_hidden, best_score, tried, time.perf_counter() - start)
        )
        bar.set_postfix(L=length, r2m=f"{best_score.r2_m:.4f}", hidden=best_hidden)
    best = max(results, key=lambda r: (_finite(r.score.r2_m), -r.length))
    return results, best.length


def _finite(value: float) -> float:
    return value if math.isfinite(value) else -math.inf
