"""Scans + commands -> synchronised samples (SPEC.md section 2), every scan accounted for.

A scan becomes a sample when it decoded cleanly, its time is not a duplicate, and a command lies
within tolerance; otherwise it is counted under one rejection reason. Distances outside a sensor's
bounds are clamped into them and counted.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from studkit.errors import RecordingError
from studkit.profiles import Profile
from studkit.sources.base import F32, F64, STATUS_REASON, Reason, ScanStatus, Stream

I64 = npt.NDArray[np.int64]


CLAMP_SLACK_M = 1e-5
"""Readings within this of a bound are rounding (float32 of a max-range echo), not clamping."""


class SyncMethod(enum.StrEnum):
    NEAREST = "nearest"
    HOLD = "hold"


@dataclass(frozen=True)
class Samples:
    """Accepted samples of one recording, in time order."""

    recording: str
    t: F64
    ranges: F32
    linear: F32
    angular: F32
    sync_bias: F32
    scan_index: I64
    """Index of each sample's scan among all scans read (a gap in it marks a rejected scan)."""
    domain: str = "real"
    action: npt.NDArray[np.int8] | None = None
    scene: npt.NDArray[np.str_] | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class SyncResult:
    """Samples plus the accounting of every scan that did not become one."""

    samples: Samples
    scans_read: int
    rejected: dict[str, int] = field(default_factory=dict)
    clamped_low: int = 0
    clamped_high: int = 0

    @property
    def accepted(self) -> int:
        return len(self.samples)


def _check_monotonic(t: F64, what: str, path: str) -> None:
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        msg = (
            f"time goes backwards: {what} {k} at t={t[k]:.6f} s is before {what} {k - 1} at "
            f"t={t[k - 1]:.6f} s; try --time-source log if the header stamps are unreliable"
        )
        raise RecordingError(path, msg)


def match_commands(scan_t: F64, cmd_t: F64, method: SyncMethod) -> I64:
    """Index of the command each scan takes (-1 where none): nearest (ties earlier) or hold."""
    if cmd_t.size == 0:
        return np.full(scan_t.shape, -1, dtype=np.int64)
    if method is SyncMethod.HOLD:
        return np.searchsorted(cmd_t, scan_t, side="right").astype(np.int64) - 1
    j = np.searchsorted(cmd_t, scan_t, side="left").astype(np.int64)
    prev = np.clip(j - 1, 0, cmd_t.size - 1)
    nxt = np.clip(j, 0, cmd_t.size - 1)
    d_prev = np.where(j > 0, scan_t - cmd_t[prev], np.inf)
    d_next = np.where(j < cmd_t.size, cmd_t[nxt] - scan_t, np.inf)
    return np.where(d_prev <= d_next, prev, nxt)


def synchronise(
    stream: Stream,
    profile: Profile,
    *,
    method: SyncMethod = SyncMethod.NEAREST,
    tolerance: float = 0.1,
) -> SyncResult:
    """Pair each scan with a command and return accepted samples with the rejection counts."""
    path = stream.info.file
    _check_monotonic(stream.scan_time, "scan", path)
    _check_monotonic(stream.cmd_time, "command", path)
    status = stream.scan_status.astype(np.int8).copy()
    rejected: dict[str, int] = {r.value: 0 for r in Reason}
    for st, reason in STATUS_REASON.items():
        rejected[reason.value] = int((status == st).sum())

    dup = np.zeros(stream.n_scans, dtype=bool)
    dup[1:] = stream.scan_time[1:] == stream.scan_time[:-1]
    dup &= status == ScanStatus.OK
    rejected[Reason.DUPLICATE_TIMESTAMP.value] = int(dup.sum())
    usable = (status == ScanStatus.OK) & ~dup

    idx = match_commands(stream.scan_time, stream.cmd_time, method)
    has = idx >= 0
    bias64 = np.full(stream.n_scans, np.inf)
    bias64[has] = stream.scan_time[has] - stream.cmd_time[idx[has]]
    # Decide on the stored float32 value, so every written |sync_bias| is below the tolerance.
    bias = bias64.astype(np.float32)
    in_tol = np.abs(bias.astype(np.float64)) < tolerance
    rejected[Reason.NO_COMMAND.value] = int((usable & ~in_tol).sum())
    keep = usable & in_tol

    lo, hi = profile.lower_bounds, profile.upper_bounds
    ranges = stream.ranges[keep]
    # Every value is clipped into the bounds; only those beyond float rounding are counted.
    low, high = ranges < lo - CLAMP_SLACK_M, ranges > hi + CLAMP_SLACK_M
    ranges = np.clip(ranges, lo, hi).astype(np.float32)
    cmd = idx[keep]
    samples = Samples(
        recording=stream.info.recording,
        t=stream.scan_time[keep],
        ranges=ranges,
        linear=stream.linear[cmd],
        angular=stream.angular[cmd],
        sync_bias=bias[keep],
        scan_index=np.flatnonzero(keep).astype(np.int64),
        domain=stream.domain,
        action=None if stream.action is None else stream.action[cmd],
        scene=None if stream.scene is None else stream.scene[keep],
    )
    return SyncResult(
        samples=samples,
        scans_read=stream.n_scans,
        rejected=rejected,
        clamped_low=int(low.sum()),
        clamped_high=int(high.sum()),
    )
