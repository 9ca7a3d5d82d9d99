"""Benchmark `studkit.load`: batches of the train split of a paper-sized dataset, per view.

Builds a 45,078-instance dataset (the paper's count) with studkit's own writer from a synthetic
recording of 45,078 + 47 samples, then, in a fresh child process (so its peak memory is the
loader's alone), iterates the train split in batches of 256 as 1-D, 2-D and 3-D views and
compares each with a plain numpy copy of the same output bytes: `arr.copy()` of an array of the
batch's shape (a fresh array per batch, as the loader returns) and `np.copyto` into a reused one.

Targets: at least 0.3 of the copy's throughput, peak memory (VmHWM / ru_maxrss) under 1 GB.

    python benchmarks/bench_load.py [--instances 45078] [--batch-size 256] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from machine import cpu_model

from studkit.convert import ConvertOptions, write_dataset
from studkit.instances import make_instances, segment_ids
from studkit.loader import StudDataset, load
from studkit.profiles import load_profile
from studkit.recording import RecordingResult
from studkit.samples import Samples, SyncResult
from studkit.sources.base import SourceInfo
from studkit.splits import SplitMethod, SplitSettings

PAPER_INSTANCES = 45_078
LENGTH = 48
MAX_RSS_TARGET = 1 << 30
RATIO_TARGET = 0.3
POOL_BYTES = 256 << 20


def build(root: Path, instances: int) -> dict[str, Any]:
    """A real studkit dataset of `instances` stride-1 instances from one synthetic recording."""
    profile = load_profile("p3dx")
    n = instances + LENGTH - 1
    rng = np.random.default_rng(0)
    lo, hi = profile.lower_bounds, profile.upper_bounds
    ranges = (lo + (hi - lo) * rng.random((n, profile.n_sensors))).astype(np.float32)
    t = (1.6e9 + 0.1 * np.arange(n)).astype(np.float64)
    samples = Samples(
        recording="bench",
        t=t,
        ranges=ranges,
        linear=rng.uniform(0.0, 0.5, n).astype(np.float32),
        angular=rng.uniform(-0.5, 0.5, n).astype(np.float32),
        sync_bias=rng.uniform(-0.05, 0.05, n).astype(np.float32),
        scan_index=np.arange(n, dtype=np.int64),
        domain="sim",
    )
    segments = segment_ids(samples, 0.15)
    info = SourceInfo(
        recording="bench",
        file="bench.bag",
        kind="ros1",
        sha256="0" * 64,
        bytes=0,
        messages={"scans": n, "commands": n},
        time_span=(float(t[0]), float(t[-1])),
    )
    result = RecordingResult(
        info=info,
        sync=SyncResult(samples=samples, scans_read=n),
        segments=segments,
        instances=make_instances(samples, segments, length=LENGTH, stride=1),
        commands_read=n,
        commands_rejected=0,
        header_fallbacks=0,
    )
    # The paper's protocol (a seeded shuffle) keeps all instances; the train split gets 80 %.
    options = ConvertOptions(profile=profile, split=SplitSettings(method=SplitMethod.RANDOM))
    root.mkdir(parents=True)
    return write_dataset(root, options, [result], [])


def best_of(repeats: int, fn: Callable[[], int]) -> tuple[float, int]:
    """Fastest wall time of `repeats` runs of fn, and what fn returned."""
    best, out = float("inf"), 0
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def copy_baseline(shapes: list[tuple[int, ...]], repeats: int) -> dict[str, float]:
    """Seconds to produce the same output bytes by plain numpy copies.

    `copy`: `arr.copy()` (a fresh array per batch, as the loader returns); `copyto`: `np.copyto`
    into a reused array. Both read a different source array each batch, cycling through a pool of
    at least 256 MB, since the loader also reads new memory every batch; `hot` is `arr.copy()` of
    one source over and over (cache-resident when small, an upper bound rather than a baseline).
    """
    rng = np.random.default_rng(1)
    out: dict[str, float] = {}
    biggest = max(shapes, key=lambda s: int(np.prod(s)))
    pool_size = max(2, -(-POOL_BYTES // (4 * int(np.prod(biggest)))))
    pool = {s: [rng.random(s, dtype=np.float32) for _ in range(pool_size)] for s in set(shapes)}
    dst = {s: np.empty(s, np.float32) for s in set(shapes)}

    def fresh() -> int:
        for i, s in enumerate(shapes):
            pool[s][i % pool_size].copy()
        return len(shapes)

    def reuse() -> int:
        for i, s in enumerate(shapes):
            np.copyto(dst[s], pool[s][i % pool_size])
        return len(shapes)

    def hot() -> int:
        for s in shapes:
            pool[s][0].copy()
        return len(shapes)

    out["copy"] = best_of(repeats, fresh)[0]
    out["copyto"] = best_of(repeats, reuse)[0]
    out["hot"] = best_of(repeats, hot)[0]
    return out


VIEWS = (("1d", False), ("1d", True), ("2d", False), ("3d", False), ("3d", True))


def rss_bytes() -> int:
    """Peak resident set size of this process so far.

    VmHWM from /proc on Linux: ru_maxrss of a child carries its parent's peak at fork time over
    the exec, which would count the dataset build. ru_maxrss (KiB on Linux) elsewhere.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def measure(root: Path, batch_size: int, repeats: int) -> dict[str, Any]:
    """Child process: iterate each view, then the copy baselines; report times and peak RSS."""
    start_rss = rss_bytes()
    timings: list[tuple[str, tuple[int, ...], list[tuple[int, ...]], float, float, int]] = []
    for view, shuffle in VIEWS:
        ds = load(root, view=view, split="train")
        start = time.perf_counter()
        ds[len(ds) - 1]  # opens the shards: the last index reaches the last one, 0 the first
        ds[0]
        open_s = time.perf_counter() - start
        shapes: list[tuple[int, ...]] = []

        def run(ds: StudDataset = ds, shuffle: bool = shuffle, shapes: list[Any] = shapes) -> int:
            shapes.clear()
            count = 0
            for x, _ in ds.batches(batch_size, shuffle=shuffle, seed=0):
                shapes.append(x.shape)
                count += x.shape[0]
            return count

        seconds, count = best_of(repeats, run)
        name = view + (" shuffled" if shuffle else "")
        timings.append((name, ds.x_shape, list(shapes), open_s, seconds, count))
        del ds, run  # one dataset's shards in memory at a time
    peak_loader = rss_bytes()
    rows: list[dict[str, Any]] = []
    for name, x_shape, shapes, open_s, seconds, count in timings:
        base = copy_baseline(shapes, repeats)
        rows.append(
            {
                "view": name,
                "x_shape": list(x_shape),
                "instances": count,
                "batches": len(shapes),
                "open_s": open_s,
                "seconds": seconds,
                "per_s": count / seconds,
                "copy_per_s": count / base["copy"],
                "copyto_per_s": count / base["copyto"],
                "hot_copy_per_s": count / base["hot"],
                "out_mb_per_batch": 4 * batch_size * int(np.prod(x_shape)) / 1e6,
            }
        )
    return {"rows": rows, "rss_after_imports": start_rss, "peak_rss_loader": peak_loader}


def report(meta: dict[str, Any], result: dict[str, Any], build_s: float, batch_size: int) -> bool:
    """Print the table; True when every target is met."""
    print(f"CPU: {cpu_model()}, {os.cpu_count()} logical CPUs; numpy {np.__version__}")
    total = meta["counts"]["instances"]
    train = meta["splits"]["train"]["rows"]
    shards = len(meta["splits"]["train"]["shards"])
    print(f"dataset: {total} instances, train {train} in {shards} shards; built in {build_s:.1f} s")
    print(f"batch size {batch_size}, best of the repeats; ratio = loader / copy throughput")
    print("copy(): arr.copy() of distinct sources (>= 256 MB pool); copyto: into a reused array;")
    print("hot: arr.copy() of one source again and again (cache-resident for small batches)\n")
    head = (
        f"{'view':<12} {'x per item':<10} {'MB/batch':>8} {'open s':>6} {'inst/s':>9} "
        f"{'copy()/s':>9} {'ratio':>5} {'copyto/s':>9} {'ratio':>5} {'hot/s':>9} {'ratio':>5}"
    )
    print(head)
    print("-" * len(head))
    ok = True
    for r in result["rows"]:
        ratios = [r["per_s"] / r[k] for k in ("copy_per_s", "copyto_per_s", "hot_copy_per_s")]
        if not r["view"].endswith("shuffled"):  # the targets are for in-order passes
            ok = ok and ratios[0] >= RATIO_TARGET
        shape = "x".join(str(v) for v in r["x_shape"])
        print(
            f"{r['view']:<12} {shape:<10} {r['out_mb_per_batch']:>8.2f} {r['open_s']:>6.2f} "
            f"{r['per_s']:>9.0f} {r['copy_per_s']:>9.0f} {ratios[0]:>5.2f} "
            f"{r['copyto_per_s']:>9.0f} {ratios[1]:>5.2f} {r['hot_copy_per_s']:>9.0f} "
            f"{ratios[2]:>5.2f}"
        )
    peak = int(result["peak_rss_loader"])
    ok = ok and peak < MAX_RSS_TARGET
    print(
        f"\npeak RSS of the loading process: {peak / 2**20:.0f} MiB (target < 1024 MiB; "
        f"{result['rss_after_imports'] / 2**20:.0f} MiB of it is Python + numpy + pyarrow)"
    )
    verdict = "met" if ok else "NOT met"
    print(f"targets (in-order ratio to copy() >= {RATIO_TARGET}, peak < 1 GiB): {verdict}")
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--instances", type=int, default=PAPER_INSTANCES)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--keep", type=Path, help="build the dataset here and keep it")
    parser.add_argument("--measure", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure is not None:
        print(json.dumps(measure(args.measure, args.batch_size, args.repeats)))
        return 0
    with tempfile.TemporaryDirectory(prefix="studkit-bench-load-") as tmp:
        root = (args.keep or Path(tmp)) / "bench"
        start = time.perf_counter()
        meta = build(root, args.instances)
        build_s = time.perf_counter() - start
        child = subprocess.run(
            [
                sys.executable,
                __file__,
                "--measure",
                str(root),
                "--batch-size",
                str(args.batch_size),
                "--repeats",
                str(args.repeats),
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        result = json.loads(child.stdout)
    return 0 if report(meta, result, build_s, args.batch_size) else 1


if __name__ == "__main__":
    sys.exit(main())
