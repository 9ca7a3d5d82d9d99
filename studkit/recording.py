"""One recording in, its samples and instances out: the unit of parallel work.

`convert_recording` has no shared state, so recordings convert in any order, in any process.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from studkit.instances import (
    DEFAULT_LENGTH,
    Instances,
    default_max_gap,
    make_instances,
    segment_ids,
)
from studkit.profiles import Profile
from studkit.samples import SyncMethod, SyncResult, synchronise
from studkit.sources.base import SourceInfo, Stream, TimeSource
from studkit.sources.discover import RecordingInput
from studkit.sources.registry import read_recording

HISTOGRAM_BINS = 20


@dataclass(frozen=True)
class SampleOptions:
    """How scans become samples and samples become instances."""

    time_source: TimeSource = TimeSource.HEADER
    sync: SyncMethod = SyncMethod.NEAREST
    tolerance: float = 0.1
    max_gap: float | None = None
    length: int = DEFAULT_LENGTH
    stride: int = 1
    domain: str | None = None
    """Override the sources' domain (`real` or `sim`), e.g. for bags written by a simulator."""

    def gap_for(self, profile: Profile) -> float:
        return self.max_gap if self.max_gap is not None else default_max_gap(profile.rate_hz)


@dataclass(frozen=True)
class RecordingResult:
    """Everything one recording contributes to a dataset."""

    info: SourceInfo
    sync: SyncResult
    segments: np.ndarray[Any, np.dtype[np.int32]]
    instances: Instances
    commands_read: int
    commands_rejected: int
    header_fallbacks: int
    notes: tuple[str, ...] = ()

    @property
    def recording(self) -> str:
        return self.info.recording

    def report(self, tolerance: float) -> dict[str, Any]:
        """This recording's entry in report.json."""
        s = self.sync
        return {
            "recording": self.recording,
            "file": self.info.file,
            "kind": self.info.kind,
            "status": "converted",
            "scans_read": s.scans_read,
            "accepted": s.accepted,
            "rejected": dict(sorted(s.rejected.items())),
            "clamped": {"low": s.clamped_low, "high": s.clamped_high},
            "commands_read": self.commands_read,
            "commands_rejected": self.commands_rejected,
            "header_stamp_fallbacks": self.header_fallbacks,
            "segments": int(np.unique(self.segments).size),
            "instances": len(self.instances),
            "sync_bias": bias_summary(s.samples.sync_bias, tolerance),
            **({"notes": list(self.notes)} if self.notes else {}),
        }


def bias_summary(bias: np.ndarray[Any, np.dtype[np.float32]], tolerance: float) -> dict[str, Any]:
    """min, median, p95 of |bias|, max, and a histogram of sync bias over +-tolerance."""
    edges = np.linspace(-tolerance, tolerance, HISTOGRAM_BINS + 1)
    if bias.size == 0:
        return {
            "count": 0,
            "min": None,
            "median": None,
            "p95_abs": None,
            "max": None,
            "max_abs": None,
            "histogram": {"edges": edges.round(9).tolist(), "counts": [0] * HISTOGRAM_BINS},
        }
    b = bias.astype(np.float64)
    counts, _ = np.histogram(np.clip(b, -tolerance, tolerance), bins=edges)
    return {
        "count": int(b.size),
        "min": float(b.min()),
        "median": float(np.median(b)),
        "p95_abs": float(np.percentile(np.abs(b), 95)),
        "max": float(b.max()),
        "max_abs": float(np.abs(b).max()),
        "histogram": {"edges": edges.round(9).tolist(), "counts": counts.tolist()},
    }


def read_stream(
    rec: RecordingInput, profile: Profile, options: SampleOptions, *, progress: bool = False
) -> Stream:
    """Read one recording with the reader its kind needs."""
    return read_recording(rec, profile, time_source=options.time_source, progress=progress)


def convert_recording(
    rec: RecordingInput, profile: Profile, options: SampleOptions, *, progress: bool = False
) -> RecordingResult:
    """Read, synchronise, segment and cut one recording into instances."""
    return from_stream(read_stream(rec, profile, options, progress=progress), profile, options)


def from_stream(stream: Stream, profile: Profile, options: SampleOptions) -> RecordingResult:
    """Synchronise, segment and cut an already read stream into instances."""
    if options.domain is not None:
        stream = replace(stream, domain=options.domain)
    sync = synchronise(stream, profile, method=options.sync, tolerance=options.tolerance)
    segs = segment_ids(sync.samples, options.gap_for(profile))
    inst = make_instances(sync.samples, segs, length=options.length, stride=options.stride)
    return RecordingResult(
        info=stream.info,
        sync=sync,
        segments=segs,
        instances=inst,
        commands_read=stream.n_commands + stream.commands_rejected,
        commands_rejected=stream.commands_rejected,
        header_fallbacks=stream.header_fallbacks,
        notes=stream.notes,
    )
