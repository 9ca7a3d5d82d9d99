"""Samples -> segments -> DST instances (SPEC.md section 3).

A segment is a run of accepted samples with no step above `max_gap` and no rejected scan between
neighbours. An instance is `length` consecutive samples of one segment, taken every `stride`
samples; it is named by `end`, the index of its newest sample among the recording's samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from studkit.samples import Samples

I32 = npt.NDArray[np.int32]
I64 = npt.NDArray[np.int64]

DEFAULT_LENGTH = 48


def default_max_gap(rate_hz: float) -> float:
    """1.5 sample periods: one late scan is tolerated, a dropped one breaks the segment."""
    return 1.5 / rate_hz


def segment_ids(samples: Samples, max_gap: float) -> I32:
    """Segment number (0, 1, ...) of each sample."""
    n = len(samples)
    if n == 0:
        return np.zeros(0, dtype=np.int32)
    breaks = np.zeros(n, dtype=np.int32)
    breaks[1:] = (np.diff(samples.t) > max_gap) | (np.diff(samples.scan_index) > 1)
    return np.cumsum(breaks, dtype=np.int32)


@dataclass(frozen=True)
class Instances:
    """DST instances of one recording: each one's newest-sample index and segment."""

    recording: str
    end: I64
    segment: I32
    length: int
    stride: int

    def __len__(self) -> int:
        return int(self.end.shape[0])

    @property
    def ids(self) -> list[str]:
        return [f"{self.recording}/{e}" for e in self.end.tolist()]

    def window(self) -> I64:
        """(k, length) indices of each instance's samples, oldest first."""
        return self.end[:, None] - (self.length - 1) + np.arange(self.length)


def make_instances(samples: Samples, segments: I32, *, length: int, stride: int) -> Instances:
    """All windows of `length` samples every `stride` within each segment."""
    ends: list[I64] = []
    segs: list[I32] = []
    if len(samples):
        starts = np.flatnonzero(np.r_[True, segments[1:] != segments[:-1]])
        stops = np.r_[starts[1:], len(samples)]
        for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
            if b - a >= length:
                e = np.arange(a + length - 1, b, stride, dtype=np.int64)
                ends.append(e)
                segs.append(np.full(e.shape, segments[a], dtype=np.int32))
    end = np.concatenate(ends) if ends else np.zeros(0, dtype=np.int64)
    seg = np.concatenate(segs) if segs else np.zeros(0, dtype=np.int32)
    return Instances(samples.recording, end, seg, length, stride)
