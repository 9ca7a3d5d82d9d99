"""`make demo`: the whole spine on an embedded default, on a bare machine.

Writes a small recording with rosbags' writer (a robot weaving down a straight 2 m corridor, its
16 sonars measuring the walls), converts it, validates the dataset and loads it as 3-D arrays.
A later simulator replaces this recording; the steps after it stay the same.
"""

from __future__ import annotations

import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import numpy.typing as npt

from studkit.convert import ConvertOptions, convert
from studkit.loader import load
from studkit.profiles import Profile, load_profile
from studkit.sources.bagwriter import BagFormat, CmdMsg, ScanMsg, write_bag
from studkit.splits import SplitSettings
from studkit.validate import validate_dataset

T0_NS = 1_562_112_000_000_000_000  # 2019-07-03, the day the paper's first files were recorded


def corridor_ranges(
    profile: Profile, y: npt.NDArray[np.float64], theta: npt.NDArray[np.float64], half_width: float
) -> npt.NDArray[np.float64]:
    """Transducer ranges to walls at +-half_width of a robot at lateral offset y, heading theta."""
    sx = np.array([s.x for s in profile.sensors])
    sy = np.array([s.y for s in profile.sensors])
    sh = np.radians([s.heading_deg for s in profile.sensors])
    rmax = np.array([s.range_max for s in profile.sensors])
    rmin = np.array([s.range_min for s in profile.sensors])
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    mount_y = y[:, None] + s * sx + c * sy
    dir_y = np.sin(theta[:, None] + sh)
    with np.errstate(divide="ignore", invalid="ignore"):
        wall = np.where(dir_y > 0, half_width, -half_width)
        r = np.where(np.abs(dir_y) > 1e-9, (wall - mount_y) / dir_y, np.inf)
    return np.clip(np.where(r > 0, r, np.inf), rmin, rmax)


def demo_recording(path: Path, profile: Profile, *, seconds: float = 300.0, seed: int = 7) -> Path:
    """A recording of a human-like driver weaving down a corridor, with sensor noise."""
    rng = np.random.default_rng(seed)
    n = int(seconds * profile.rate_hz)
    dt = 1.0 / profile.rate_hz
    t = np.arange(n) * dt
    angular = 0.35 * np.sin(2 * math.pi * t / 12.0) + 0.05 * rng.standard_normal(n)
    theta = np.cumsum(angular) * dt
    theta -= theta.mean()
    y = np.cumsum(0.4 * np.sin(theta)) * dt
    y = 0.6 * y / max(1e-9, np.abs(y).max())
    r = corridor_ranges(profile, y, theta, half_width=1.0)
    r = r + 0.01 * rng.standard_normal(r.shape)
    heads = np.radians([s.heading_deg for s in profile.sensors])
    px = np.array([s.x for s in profile.sensors]) + r * np.cos(heads)
    py = np.array([s.y for s in profile.sensors]) + r * np.sin(heads)
    scans = []
    cmds = []
    for k in range(n):
        stamp = T0_NS + round(t[k] * 1e9) + int(rng.integers(0, 5_000_000))
        scans.append(ScanMsg(stamp + 2_000_000, stamp, list(zip(px[k], py[k], strict=True))))
        cmd_t = T0_NS + round(t[k] * 1e9) - int(rng.integers(0, 40_000_000))
        cmds.append(CmdMsg(cmd_t, 0.4, float(angular[k])))
    return write_bag(path, BagFormat.ROS1, scans, cmds)


def main(out: Path = Path("demo-output")) -> int:
    """Record, convert, validate, load, and print what each step produced."""
    profile = load_profile("p3dx")
    shutil.rmtree(out, ignore_errors=True)
    (out / "recordings").mkdir(parents=True)
    t0 = time.perf_counter()
    bag = demo_recording(out / "recordings" / "corridor.bag", profile)
    print(f"1. recorded   {bag} ({bag.stat().st_size:,} bytes, 300 s at 10 Hz)")
    result = convert(
        [out / "recordings"],
        out / "datasets" / "stud-demo" / "1.0.0",
        ConvertOptions(profile=profile, name="stud-demo", split=SplitSettings(block_size=200)),
    )
    c = result.meta["counts"]
    print(
        f"2. converted  {result.path}: {c['instances']} instances {c['instances_per_split']}, "
        f"{c['dropped_for_leakage']} dropped at split borders"
    )
    report = validate_dataset(result.path)
    print(f"3. validated  {'OK' if report.ok else 'INVALID'} ({report.summary_line()})")
    for f in report.findings:
        print(f"     {f}")
    ds = load(result.path, view="3d", split="train")
    x, y = next(iter(ds.batches(batch_size=256)))
    print(
        f"4. loaded     3-D view: {len(ds)} train instances, batch x {x.shape} {x.dtype}, "
        f"y {y.shape}; x range [{x.min():.2f}, {x.max():.2f}] m"
    )
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
