"""Benchmark `StudDataset.to_ray()` against the loader's own `batches()` on the same split.

Builds the paper-sized dataset of bench_load.py (45,078 instances), starts a local Ray with 2
CPUs, and times one in-order pass over the train split in batches of 256, per view: (a)
`ds.batches(256)` in this process (the baseline), (b) `ds.to_ray().iter_batches(256)` (Ray Data
reads the shards, applies the view in its tasks and streams the batches back). Both are first
passes of a fresh open (shards decoded); the first 20 batches are checked equal to the
baseline's first.

    python benchmarks/bench_to_ray.py [--instances 45078] [--repeat 3]
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from bench_load import build
from machine import cpu_model

from studkit.loader import load

BATCH = 256
VIEWS = ("1d", "3d")


def loader_batches(root: Path, view: str) -> Iterator[Any]:
    ds = load(root, view=view, split="train")
    return (x for x, _ in ds.batches(BATCH))


def ray_batches(root: Path, view: str) -> Iterator[Any]:
    rows = load(root, view=view, split="train").to_ray()
    return (b["x"] for b in rows.iter_batches(batch_size=BATCH, batch_format="numpy"))


def timed_pass(batches: Iterator[Any]) -> tuple[float, int]:
    """Seconds to drain `batches` (nothing kept: a 3-D pass is 5.7 GB) and instances seen."""
    t0, count = time.perf_counter(), 0
    for x in batches:
        count += len(x)
    return time.perf_counter() - t0, count


def same_batches(root: Path, view: str, limit: int = 20) -> None:
    """The first `limit` batches of both are equal (the check, untimed)."""
    pairs = zip(loader_batches(root, view), ray_batches(root, view), strict=False)
    for k, (want, got) in enumerate(pairs):
        np.testing.assert_array_equal(got, want)
        if k + 1 == limit:
            break


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--instances", type=int, default=45_078)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    ray.data.DataContext.get_current().enable_progress_bars = False
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "ds"
        meta = build(root, args.instances)
        n = int(meta["splits"]["train"]["rows"])
        print(f"machine: {cpu_model()}, {os.cpu_count()} cores; Ray {ray.__version__}, 2 CPUs")
        print(f"train split: {n} instances; median of {args.repeat} first passes\n")
        print(f"{'view':6s} {'batches() inst/s':>18s} {'to_ray() inst/s':>18s} {'ratio':>7s}")
        for view in VIEWS:
            same_batches(root, view)
            times: dict[str, list[float]] = {"loader": [], "ray": []}
            for _ in range(args.repeat):
                for name, make in (("loader", loader_batches), ("ray", ray_batches)):
                    seconds, count = timed_pass(make(root, view))
                    assert count == n, (name, count, n)
                    times[name].append(seconds)
            a = n / statistics.median(times["loader"])
            b = n / statistics.median(times["ray"])
            print(f"{view:6s} {a:>18,.0f} {b:>18,.0f} {b / a:>7.2f}")
    ray.shutdown()


if __name__ == "__main__":
    main()
