"""Benchmark Algorithm 1 (`studkit bench select-length`) on a paper-sized train split.

Builds the train split of a 45,078-instance dataset (80 %: 36,062 instances of 48 x 16 ranges,
one recording, so the grouped 5 folds are purged at every block boundary) from a synthetic
smoothed random walk whose angular velocity depends on the last second of ranges, or reads the
train split of `--dataset DIR`. Then measures:

- one 5-fold cross-validation (L = 12, hidden 64) with the folds batched into one model, and
  the same folds trained one by one (the speedup);
- Algorithm 1's whole inner loop (hidden grown while R²_M improves) for a few lengths, and
  projects the full 1..48 search by interpolating the per-length time linearly over L.

Target: projected full search under 30 minutes on the machine it runs on.

    python benchmarks/bench_select.py [--instances 45078] [--lengths 1,12,24,48] [--dataset DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from studkit.bench.folds import grouped_folds
from studkit.bench.select import (
    SelectConfig,
    SelectData,
    algorithm1,
    cross_validate,
    load_select_data,
)

PAPER_INSTANCES = 45_078
TRAIN_SHARE = 0.8
LENGTH = 48
SENSORS = 16
TARGET_S = 30 * 60


def synthetic(instances: int, seed: int = 0) -> SelectData:
    """The train split of a synthetic dataset of `instances` stride-1 windows of 48 samples."""
    rng = np.random.default_rng(seed)
    n = int(instances * TRAIN_SHARE)
    steps = rng.standard_normal((n + LENGTH - 1, SENSORS)).astype(np.float32) * 0.15
    walk = np.clip(2.5 + np.cumsum(steps, axis=0) % 9.0 - 4.5, 0.15, 5.0).astype(np.float32)
    windows = np.lib.stride_tricks.sliding_window_view(walk, LENGTH, axis=0)  # (n, 16, 48)
    ranges = np.ascontiguousarray(windows.transpose(0, 2, 1))
    x = ((ranges - 2.5) / 5.0).astype(np.float32)
    left, right = x[:, -10:, :4].mean(axis=(1, 2)), x[:, -10:, 4:8].mean(axis=(1, 2))
    y = (np.tanh(3 * (left - right)) * 0.4 + 0.02 * rng.standard_normal(n)).astype(np.float32)
    ends = np.arange(LENGTH - 1, n + LENGTH - 1)
    return SelectData(x, y, grouped_folds(["sim"] * n, ends, LENGTH, 5))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=PAPER_INSTANCES)
    parser.add_argument("--dataset", type=Path, default=None)
    parser.add_argument("--lengths", default="1,12,24,48")
    parser.add_argument("--epochs", type=int, default=50)
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()

    t0 = time.perf_counter()
    data = synthetic(args.instances) if args.dataset is None else load_select_data(args.dataset, 5)
    prepare = time.perf_counter() - t0
    config = SelectConfig(epochs=args.epochs, threads=args.threads, progress=False)

    t0 = time.perf_counter()
    batched = cross_validate(data, 12, 64, config)
    t_batched = time.perf_counter() - t0
    t0 = time.perf_counter()
    serial = cross_validate(data, 12, 64, SelectConfig(**{**config.__dict__, "batched": False}))
    t_serial = time.perf_counter() - t0

    lengths = [int(v) for v in args.lengths.split(",")]
    per_length: dict[int, float] = {}
    found = {}
    for length in lengths:
        t0 = time.perf_counter()
        results, _ = algorithm1([length], lambda n, h: cross_validate(data, n, h, config), config)
        per_length[length] = time.perf_counter() - t0
        r = results[0]
        found[length] = {
            "hidden": r.hidden,
            "r2_m": round(r.score.r2_m, 4),
            "sizes_tried": len(r.tried),
            "mean_epochs": round(r.score.epochs, 1),
            "seconds": round(per_length[length], 1),
        }
    xs = sorted(per_length)
    projected = float(np.sum(np.interp(np.arange(1, LENGTH + 1), xs, [per_length[x] for x in xs])))
    report = {
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "nproc": os.cpu_count(),
            "torch_threads": args.threads,
        },
        "train_instances": len(data.y),
        "kept_in_folds": int((data.folds >= 0).sum()),
        "prepare_s": round(prepare, 1),
        "cv_L12_h64": {
            "batched_s": round(t_batched, 2),
            "fold_by_fold_s": round(t_serial, 2),
            "speedup": round(t_serial / t_batched, 2),
            "batched_r2_m": round(batched.r2_m, 4),
            "fold_by_fold_r2_m": round(serial.r2_m, 4),
        },
        "algorithm1_per_length": found,
        "projected_full_search_s": round(projected, 0),
        "target_s": TARGET_S,
        "meets_target": projected < TARGET_S,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
