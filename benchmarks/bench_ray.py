"""Benchmark: `convert` with the local process pool against Ray, on the same recordings.

Simulates `--recordings` ROS1 bags of `--minutes` each (`studkit.sim`, p3dx on the corridor map,
seeds 1..N), then converts the folder four ways, side by side:

    local --jobs 1    local --jobs 2    ray, 1 CPU    ray, 2 CPUs

(a) cold: `studkit convert DIR --executor E --jobs J` as a child process, what a user runs:
    interpreter start-up and, for Ray, starting a private local Ray are included;
(b) warm: in this process, Ray already running with that many CPUs (one warm-up conversion
    first, so its workers have imported studkit), timing the per-recording phase (discover +
    `convert_all`, what the executor parallelises) and the write phase (`write_dataset`: split,
    Parquet, statistics, card, checksums; always one process) separately.

Every figure is the median of `--repeat` runs, with seconds per recording-hour and the speed-up
over local --jobs 1. Every dataset is checked byte-identical to the first (SOURCE_DATE_EPOCH set).

Run: `.venv/bin/python benchmarks/bench_ray.py [--recordings 4] [--minutes 15] [--repeat 3]
[--keep DIR] [--json FILE]`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from machine import cpu_model

from studkit.convert import ConvertOptions, convert_all, write_dataset
from studkit.profiles import load_profile
from studkit.sources.discover import discover

CONFIGS: tuple[tuple[str, str, int], ...] = (
    ("local --jobs 1", "local", 1),
    ("local --jobs 2", "local", 2),
    ("ray, 1 CPU", "ray", 1),
    ("ray, 2 CPUs", "ray", 2),
)
STUDKIT = Path(sys.executable).with_name("studkit")


def make_recordings(folder: Path, count: int, minutes: float) -> float:
    """ROS1 bags rec-01.bag ... (kept when already there); recording-hours in total."""
    from studkit.sim.bags import write_sim_bag
    from studkit.sim.maps import load_map
    from studkit.sim.run import simulate
    from studkit.sources.bagwriter import BagFormat

    folder.mkdir(parents=True, exist_ok=True)
    profile = load_profile("p3dx")
    corridor = load_map("corridor")
    fmt = BagFormat.ROS1
    for seed in range(1, count + 1):
        path = folder / f"rec-{seed:02d}.bag"
        if not path.exists():
            write_sim_bag(simulate(corridor, profile, minutes=minutes, seed=seed), path, fmt)
    return count * minutes / 60


def digest(root: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def cold(bags: Path, out: Path, executor: str, jobs: int) -> float:
    """Wall seconds of one `studkit convert` child process."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [str(STUDKIT), "convert", str(bags), "-o", str(out), "--executor", executor]
    t0 = time.perf_counter()
    subprocess.run([*cmd, "--jobs", str(jobs)], check=True, capture_output=True)
    return time.perf_counter() - t0


def warm(bags: Path, out: Path, options: ConvertOptions) -> tuple[float, float]:
    """(per-recording phase, write phase) wall seconds of one in-process conversion."""
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    t0 = time.perf_counter()
    results, skipped = convert_all(discover([bags]), options)
    t1 = time.perf_counter()
    write_dataset(out, options, results, skipped)
    return t1 - t0, time.perf_counter() - t1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recordings", type=int, default=4)
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", type=Path, default=None, help="Keep the bags here (reused).")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    os.environ["SOURCE_DATE_EPOCH"] = "1700000000"
    import ray

    work = Path(tempfile.mkdtemp(prefix="bench-ray-"))
    bags = args.keep or work / "bags"
    hours = make_recordings(bags, args.recordings, args.minutes)
    profile = load_profile("p3dx")
    print(
        f"{args.recordings} recordings x {args.minutes:g} min = {hours:.2f} recording-hours; "
        f"{os.cpu_count()} cores ({cpu_model()}), ray {ray.__version__}, "
        f"median of {args.repeat}"
    )
    rows: list[dict[str, Any]] = []
    reference: str | None = None
    try:
        for label, executor, jobs in CONFIGS:
            out = work / "out"
            colds = [cold(bags, out, executor, jobs) for _ in range(args.repeat)]
            same = digest(out)
            options = ConvertOptions(profile, jobs=jobs, executor=executor)
            if executor == "ray":
                ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
            try:
                warm(bags, out, options)  # warm-up: Ray workers import studkit
                phases = [warm(bags, out, options) for _ in range(args.repeat)]
            finally:
                if executor == "ray":
                    ray.shutdown()
            reference = reference or same
            rows.append(
                {
                    "config": label,
                    "cold_s": statistics.median(colds),
                    "cold_runs": colds,
                    "convert_s": statistics.median(p[0] for p in phases),
                    "write_s": statistics.median(p[1] for p in phases),
                    "identical": same == reference and digest(out) == reference,
                }
            )
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
        else:
            shutil.rmtree(work / "out", ignore_errors=True)
    base_cold, base_conv = rows[0]["cold_s"], rows[0]["convert_s"]
    print(
        f"{'':16}{'cold wall':>10}{'s/rec-h':>9}{'speed-up':>9}  |"
        f"{'convert':>9}{'s/rec-h':>9}{'speed-up':>9}{'write':>8}  identical"
    )
    for r in rows:
        r["cold_s_per_hour"] = r["cold_s"] / hours
        r["convert_s_per_hour"] = r["convert_s"] / hours
        r["cold_speedup"] = base_cold / r["cold_s"]
        r["convert_speedup"] = base_conv / r["convert_s"]
        print(
            f"{r['config']:16}{r['cold_s']:>9.2f}s{r['cold_s_per_hour']:>9.2f}"
            f"{r['cold_speedup']:>8.2f}x  |{r['convert_s']:>8.2f}s{r['convert_s_per_hour']:>9.2f}"
            f"{r['convert_speedup']:>8.2f}x{r['write_s']:>7.2f}s  {r['identical']}"
        )
    serial = rows[0]["write_s"] / (rows[0]["write_s"] + rows[0]["convert_s"])
    print(
        f"serial fraction (write / (convert + write), local --jobs 1, warm): {serial:.0%}; "
        f"Amdahl's limit on one dataset: {1 / serial:.1f}x"
    )
    if args.json:
        meta = {"recordings": args.recordings, "minutes": args.minutes, "hours": hours}
        args.json.write_text(json.dumps({**meta, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
