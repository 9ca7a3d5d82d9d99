"""What every source yields: one recording's scans and commands as arrays, plus its provenance.

A source knows its file format; nothing after it does. Distances are already computed (paper Eq. 1)
and every scan read is present, tagged with a status, so later stages can account for it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I8 = npt.NDArray[np.int8]


class ScanStatus(enum.IntEnum):
    """Why a scan was (or was not) usable, as decided while decoding it."""

    OK = 0
    POINT_COUNT = 1
    NON_FINITE = 2
    MALFORMED = 3


class Reason(enum.StrEnum):
    """Rejection reasons as they appear in report.json and dataset.json."""

    POINT_COUNT = "point_count"
    NON_FINITE = "non_finite"
    MALFORMED = "malformed"
    DUPLICATE_TIMESTAMP = "duplicate_timestamp"
    NO_COMMAND = "no_command"


STATUS_REASON: dict[ScanStatus, Reason] = {
    ScanStatus.POINT_COUNT: Reason.POINT_COUNT,
    ScanStatus.NON_FINITE: Reason.NON_FINITE,
    ScanStatus.MALFORMED: Reason.MALFORMED,
}


class TimeSource(enum.StrEnum):
    HEADER = "header"
    LOG = "log"


@dataclass(frozen=True)
class SourceInfo:
    """Provenance of one recording, as dataset.json's `sources` lists it."""

    recording: str
    file: str
    kind: str
    sha256: str
    bytes: int
    messages: dict[str, int]
    time_span: tuple[float, float]
    topics: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "recording": self.recording,
            "file": self.file,
            "kind": self.kind,
            "sha256": self.sha256,
            "bytes": self.bytes,
            "messages": dict(sorted(self.messages.items())),
            "topics": dict(sorted(self.topics.items())),
            "time_span": [self.time_span[0], self.time_span[1]],
        }


@dataclass(frozen=True)
class Stream:
    """One recording's scans and commands in the order they were logged.

    `scan_time` is the time chosen by the time source; `ranges` holds centre distances (NaN where
    `scan_status` is not OK); `header_fallbacks` counts scans that fell back to log time.
    Class-labelled sources give `action` (a class index per command; linear and angular are then
    NaN); simulator logs give `scene`, one tag per scan. `notes` say what the source made up
    (e.g. synthesised timestamps) and go into the report.
    """

    info: SourceInfo
    scan_time: F64
    scan_status: I8
    ranges: F32
    cmd_time: F64
    linear: F32
    angular: F32
    domain: str = "real"
    header_fallbacks: int = 0
    commands_rejected: int = 0
    action: I8 | None = None
    scene: npt.NDArray[np.str_] | None = None
    notes: tuple[str, ...] = ()

    @property
    def n_scans(self) -> int:
        return int(self.scan_time.shape[0])

    @property
    def n_commands(self) -> int:
        return int(self.cmd_time.shape[0])


def distances(xy: npt.NDArray[np.floating[Any]]) -> tuple[F32, I8]:
    """Centre distances `sqrt(x^2 + y^2)` of (m, n, 2) points, and OK/NON_FINITE per scan."""
    x = xy[..., 0].astype(np.float64)
    y = xy[..., 1].astype(np.float64)
    d = np.sqrt(x * x + y * y).astype(np.float32)
    finite = np.isfinite(d).all(axis=1)
    status = np.where(finite, ScanStatus.OK, ScanStatus.NON_FINITE).astype(np.int8)
    return d, status
