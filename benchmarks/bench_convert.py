"""Benchmark: `studkit convert` against a bare rosbags deserialize loop, on a one-hour recording.

A one-hour p3dx recording (36,000 sonar scans and 36,000 commands at 10 Hz, a robot wandering a
corridor) is written as a ROS1 `.bag` and as a ROS2 mcap folder by patching stamps and points into
copies of one message serialized with rosbags' typestore. Then, per format:

(a) rosbags' AnyReader loop that only deserializes every message of both topics;
(b) `studkit.convert.convert` end to end on the same bag into a fresh folder, in a child process,
    so its peak memory (ru_maxrss) is its own.

Run: `.venv/bin/python benchmarks/bench_convert.py [--scans 36000] [--repeat 1] [--keep DIR]`.
Targets: (b) / (a) <= 1.0 and (b)'s peak memory under 500 MB.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from studkit.profiles import load_profile

SONAR = "/RosAria/sonar"
CMD = "/RosAria/cmd_vel"
PC = "sensor_msgs/msg/PointCloud"
TWIST = "geometry_msgs/msg/Twist"
T0_NS = 1_700_000_000_000_000_000
PERIOD_NS = 100_000_000
N_SENSORS = 16


# ---------------------------------------------------------------- the recording


def corridor_points(n: int, seed: int = 0) -> tuple[npt.NDArray[np.float32], npt.NDArray[Any]]:
    """(n, 16, 2) sonar points of a robot wandering a 2.4 m corridor, and (n, 2) commands."""
    rng = np.random.default_rng(seed)
    sensors = load_profile("p3dx").sensors
    mx = np.array([s.x for s in sensors])
    my = np.array([s.y for s in sensors])
    heading = np.radians([s.heading_deg for s in sensors])
    t = np.arange(n) * 0.1
    angular = 0.35 * np.sin(t / 7.0) + 0.1 * np.sin(t / 1.3) + rng.normal(0, 0.02, n)
    linear = 0.35 + 0.1 * np.sin(t / 11.0) + rng.normal(0, 0.01, n)
    yaw = 0.4 * np.sin(t / 7.0 + 0.5)  # heading relative to the corridor axis
    offset = 0.6 * np.sin(t / 13.0)  # lateral position in the corridor
    half = 1.2
    ang = heading[None, :] + yaw[:, None]
    sy = mx[None, :] * np.sin(yaw[:, None]) + my[None, :] * np.cos(yaw[:, None])
    sy = sy + offset[:, None]
    dy = np.sin(ang)
    with np.errstate(divide="ignore", invalid="ignore"):
        wall = np.where(dy > 0, (half - sy) / dy, np.where(dy < 0, (-half - sy) / dy, np.inf))
    # Doors and people in front now and then; sonar noise; no echo within 5 m reads 5 m.
    obstacle = np.where(rng.random((n, 1)) < 0.15, rng.uniform(0.4, 3.0, (n, 1)), np.inf)
    front = np.abs(np.cos(heading))[None, :] > 0.9
    r = np.minimum(wall, np.where(front, obstacle, np.inf))
    r = np.clip(r + rng.normal(0, 0.01, r.shape), 0.05, 5.0)
    x = mx[None, :] + r * np.cos(heading)[None, :]
    y = my[None, :] + r * np.sin(heading)[None, :]
    pts = np.stack([x, y], axis=-1).astype(np.float32)
    cmds = np.stack([linear, angular], axis=-1)
    return pts, cmds


def _messages(
    store: Any, ros1: bool, n: int, pts: npt.NDArray[np.float32], cmds: npt.NDArray[Any]
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]]:
    """All sonar and command messages' bytes, as (n, size) arrays patched from one template."""
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    p32 = store.types["geometry_msgs/msg/Point32"]
    header = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
    hdr = (
        header(seq=0, stamp=stamp, frame_id="base_link")
        if ros1
        else header(stamp=stamp, frame_id="base_link")
    )
    cloud = store.types[PC](header=hdr, points=[p32(x=0.0, y=0.0, z=0.0)] * N_SENSORS, channels=[])
    tpl = np.frombuffer(bytes(serialize(cloud, PC)), dtype=np.uint8)
    # Stamp right after the ROS1 seq / the CDR encapsulation header; points end 4 bytes before
    # the end (the empty channels sequence), in both encodings.
    p0 = len(tpl) - 4 - 12 * N_SENSORS
    sonar = np.tile(tpl, (n, 1))
    ns = T0_NS + np.arange(n, dtype=np.int64) * PERIOD_NS
    sec = (ns // 10**9).astype("<u4")
    nsec = (ns % 10**9).astype("<u4")
    sonar[:, 4:8] = sec.view(np.uint8).reshape(n, 4)
    sonar[:, 8:12] = nsec.view(np.uint8).reshape(n, 4)
    if ros1:
        sonar[:, 0:4] = np.arange(n, dtype="<u4").view(np.uint8).reshape(n, 4)
    xyz = np.zeros((n, N_SENSORS, 3), dtype="<f4")
    xyz[..., :2] = pts
    sonar[:, p0 : p0 + 12 * N_SENSORS] = xyz.reshape(n, -1).view(np.uint8)
    vec = store.types["geometry_msgs/msg/Vector3"]
    twist = store.types[TWIST](linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0))
    ttpl = np.frombuffer(bytes(serialize(twist, TWIST)), dtype=np.uint8)
    body = 0 if ros1 else 4
    cmd = np.tile(ttpl, (n, 1))
    vals = np.zeros((n, 6), dtype="<f8")
    vals[:, 0] = cmds[:, 0]
    vals[:, 5] = cmds[:, 1]
    cmd[:, body : body + 48] = vals.view(np.uint8)
    return sonar, cmd


def write_recording(path: Path, fmt: str, n: int) -> Path:
    """Write the one-hour recording as `fmt` ('ros1' or 'ros2-mcap') at path."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    ros1 = fmt == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    pts, cmds = corridor_points(n)
    sonar, cmd = _messages(store, ros1, n, pts, cmds)
    rng = np.random.default_rng(1)
    scan_log = T0_NS + np.arange(n, dtype=np.int64) * PERIOD_NS + rng.integers(2, 9, n) * 10**6
    cmd_log = (
        T0_NS
        + np.arange(n, dtype=np.int64) * PERIOD_NS
        + (30e6 * np.sin(np.arange(n) / 50.0)).astype(np.int64)
        + rng.integers(-2, 2, n) * 10**6
    )
    order = np.argsort(np.r_[scan_log, cmd_log], kind="stable")
    writer: Any = (
        Writer1(path) if ros1 else Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP)
    )
    with writer:
        conns = [
            writer.add_connection(SONAR, PC, typestore=store),
            writer.add_connection(CMD, TWIST, typestore=store),
        ]
        logs = (scan_log, cmd_log)
        arrays = (sonar, cmd)
        for k in order.tolist():
            which, i = (0, k) if k < n else (1, k - n)
            writer.write(conns[which], int(logs[which][i]), arrays[which][i].tobytes())
    return path


# ---------------------------------------------------------------- the two timed runs


def bare_loop(path: Path) -> tuple[float, int]:
    """(seconds, messages) of AnyReader deserializing every message of both topics."""
    from rosbags.highlevel import AnyReader

    start = time.perf_counter()
    count = 0
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic in (SONAR, CMD)]
        for conn, _, raw in reader.messages(connections=conns):
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return time.perf_counter() - start, count


def child(bag: Path, out: Path) -> None:
    """Run convert once (in this process) and print seconds, peak RSS and counts as JSON."""
    from studkit.convert import ConvertOptions, convert
    from studkit.profiles import load_profile

    start = time.perf_counter()
    res = convert([bag], out, ConvertOptions(profile=load_profile("p3dx")))
    seconds = time.perf_counter() - start
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    c = res.meta["counts"]
    print(
        json.dumps(
            {
                "seconds": seconds,
                "peak_mb": peak_kb / 1024,
                "scans_read": c["scans_read"],
                "accepted": c["accepted"],
                "instances": c["instances"],
            }
        )
    )


def studkit_convert(bag: Path, out: Path) -> dict[str, Any]:
    """Convert in a child process; its timing and peak memory, plus the child's wall time."""
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, __file__, "--child", str(bag), str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - start
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    result["process_wall"] = wall
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--scans", type=int, default=36_000, help="scans (and commands)")
    parser.add_argument("--repeat", type=int, default=1, help="best of N timings")
    parser.add_argument("--formats", default="ros1,ros2-mcap")
    parser.add_argument("--keep", type=Path, default=None, help="write the bags here and keep them")
    parser.add_argument(
        "--child", nargs=2, type=Path, metavar=("BAG", "OUT"), help=argparse.SUPPRESS
    )
    args = parser.parse_args(argv)
    if args.child:
        child(*args.child)
        return 0

    work = args.keep or Path(tempfile.mkdtemp(prefix="bench-convert-"))
    work.mkdir(parents=True, exist_ok=True)
    ok = True
    try:
        for fmt in args.formats.split(","):
            bag = work / ("hour.bag" if fmt == "ros1" else "hour-mcap")
            start = time.perf_counter()
            if not bag.exists():
                write_recording(bag, fmt, args.scans)
            wrote = time.perf_counter() - start
            size = (
                bag.stat().st_size
                if bag.is_file()
                else sum(p.stat().st_size for p in bag.iterdir())
            )
            # (a) and (b) alternate, so a change of machine load hits both alike.
            loops: list[tuple[float, int]] = []
            runs: list[dict[str, Any]] = []
            for _ in range(args.repeat):
                loops.append(bare_loop(bag))
                runs.append(studkit_convert(bag, work / f"out-{fmt}"))
            a_all = sorted(t for t, _ in loops)
            b_all = sorted(r["seconds"] for r in runs)
            a, b = a_all[0], b_all[0]
            peak = max(r["peak_mb"] for r in runs)
            ratio = b / a
            ok &= ratio <= 1.0 and peak < 500
            r0 = runs[0]
            print(
                f"{fmt}: {args.scans} scans + {args.scans} commands, {size / 1e6:.1f} MB "
                f"(written in {wrote:.1f} s)"
            )
            print(
                f"  (a) rosbags deserialize loop: best {a:5.2f} s, median "
                f"{a_all[len(a_all) // 2]:5.2f} s  ({loops[0][1]} messages)"
            )
            print(
                f"  (b) studkit convert:          best {b:5.2f} s, median "
                f"{b_all[len(b_all) // 2]:5.2f} s  (child wall {r0['process_wall']:.2f} s "
                f"with interpreter start; {r0['instances']} instances)"
            )
            print(
                f"  ratio (b)/(a), best of {args.repeat}: {ratio:.3f}   "
                f"peak memory of (b): {peak:.0f} MB"
            )
        children_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        print(f"largest child peak (RUSAGE_CHILDREN): {children_mb:.0f} MB")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    print("targets met" if ok else "targets NOT met (ratio <= 1.0, peak < 500 MB)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
