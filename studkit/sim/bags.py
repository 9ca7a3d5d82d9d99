"""A run as a ROS bag with the real robot's topics and types, through the shared bag writer.

Each tick becomes a `sensor_msgs/PointCloud` on the profile's sonar topic, stamped
`T0_NS + t` and logged 2 ms later (transport), and a command on the profile's command topic
logged 1 to 8 ms *before* the scan's stamp, as a joystick's command precedes the scan it is
synchronised with: `convert` then sees a small, non-zero sync bias. The start time is a
constant and the latencies come from the run's seed, so the same run gives the same bag.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studkit.atomic import staged
from studkit.errors import UsageError
from studkit.profiles import normalise_msgtype
from studkit.sim.run import SimRun
from studkit.sources.bagwriter import BagFormat, CmdMsg, ScanMsg, write_bag

__all__ = ["CMD_LATENCY_NS", "T0_NS", "TRANSPORT_NS", "write_sim_bag"]

T0_NS = 1_562_112_000_000_000_000
"""2019-07-03 00:00 UTC, the day the paper's first recordings were made."""
TRANSPORT_NS = 2_000_000
CMD_LATENCY_NS = (1_000_000, 8_000_000)
_LATENCY_STREAM = 0x5B46


def bag_messages(run: SimRun) -> tuple[list[ScanMsg], list[CmdMsg]]:
    """The scan and command messages of a run."""
    stamps = T0_NS + np.round(run.t * 1e9).astype(np.int64)
    rng = np.random.default_rng([run.options.seed, _LATENCY_STREAM])
    lo, hi = CMD_LATENCY_NS
    latency = rng.integers(lo, hi, size=len(run), endpoint=True)
    pts = run.points.astype(np.float32).tolist()
    scans = [
        ScanMsg(int(s) + TRANSPORT_NS, int(s), [(p[0], p[1]) for p in row])
        for s, row in zip(stamps.tolist(), pts, strict=True)
    ]
    cmds = [
        CmdMsg(int(s) - int(d), float(v), float(w), stamp_ns=int(s) - int(d))
        for s, d, v, w in zip(
            stamps.tolist(),
            latency.tolist(),
            run.linear.tolist(),
            run.angular.tolist(),
            strict=True,
        )
    ]
    return scans, cmds


def write_sim_bag(run: SimRun, path: Path, fmt: BagFormat) -> Path:
    """Write the run as a bag (`.bag` file for ROS1, a folder for ROS2), atomically."""
    profile = run.profile
    if profile.sonar_type != "sensor_msgs/msg/PointCloud":
        msg = (
            f"profile {profile.name!r} reads {profile.sonar_type}; simulated bags carry "
            "sensor_msgs/PointCloud (write a simlog instead)"
        )
        raise UsageError(msg)
    stamped = profile.cmd_type == normalise_msgtype("geometry_msgs/TwistStamped")
    scans, cmds = bag_messages(run)
    with staged(path) as tmp:
        write_bag(
            tmp,
            fmt,
            scans,
            cmds,
            sonar_topic=profile.sonar_topic,
            cmd_topic=profile.cmd_topic,
            stamped_cmd=stamped,
        )
    return path
