"""Legacy STUD CSV files (the paper's published data) -> a Stream (SPEC.md section 7).

No header; each row is one instance of L samples, oldest first, each sample `n + 2` columns: the
profile's n ranges (16 for p3dx), linear velocity, angular velocity (columns 16 and 17, as the
files' authors describe them). L is read from the column count. Consecutive rows that continue
each other (row r+1's first L - 1 samples equal row r's last L - 1) are stride-1 windows of one
segment; a row that does not starts a new segment. The samples are rebuilt from the rows: a
segment's first row gives L samples, every further row its newest one.

The files have no timestamps: sample k of a file is given `t = tick_k / rate_hz` with ticks
counting from 0 and jumping by `BREAK_PERIODS` at every segment break, so the segment logic of
`studkit.instances` breaks there. Each sample's command is its own row's velocities at the same
time (sync bias 0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from studkit.errors import RecordingError
from studkit.profiles import Profile
from studkit.sources.base import F64, ScanStatus, SourceInfo, Stream
from studkit.sources.hashing import sha256_source
from studkit.sources.table import read_table

I64 = npt.NDArray[np.int64]
Bools = npt.NDArray[np.bool_]

KIND = "stud-csv"
BREAK_PERIODS = 10
"""Sample periods from the last sample of a segment to the first of the next (1 s at 10 Hz);
any `--max-gap` below that breaks the segment there."""


def sample_width(profile: Profile) -> int:
    """Columns per sample: the profile's ranges, linear, angular (18 for p3dx)."""
    return profile.n_sensors + 2


def continues(rows: F64, width: int) -> Bools:
    """(R - 1,) whether row r + 1 continues row r (its first L - 1 samples are r's last L - 1)."""
    return np.asarray((rows[1:, :-width] == rows[:-1, width:]).all(axis=1), dtype=np.bool_)


def rebuild_samples(rows: F64, width: int) -> tuple[F64, I64]:
    """(samples (S, width), segment of each sample) from (R, L * width) rows.

    A segment's first row gives all its L samples, every continuing row its newest one.
    """
    n_rows, cols = rows.shape
    length = cols // width
    starts = np.r_[True, ~continues(rows, width)]
    row_segment = np.cumsum(starts, dtype=np.int64) - 1
    take = np.where(starts, length, 1)
    row_of = np.repeat(np.arange(n_rows), take)
    first = np.cumsum(take) - take
    position = np.arange(row_of.size) - first[row_of] + (length - take[row_of])
    samples = rows.reshape(n_rows, length, width)[row_of, position]
    return samples, row_segment[row_of]


def synthetic_times(segment: I64, rate_hz: float) -> F64:
    """Sample times at the rate from 0 s, with a gap of `BREAK_PERIODS` at each segment break."""
    ticks = np.arange(segment.size, dtype=np.int64) + (BREAK_PERIODS - 1) * segment
    out: F64 = ticks.astype(np.float64) / rate_hz
    return out


def read_stud_csv(
    path: Path,
    profile: Profile,
    *,
    recording: str,
    display: str | None = None,
    length: int | None = None,
) -> Stream:
    """Read one legacy CSV; `length`, when given, must be the L the column count says."""
    spath = display or str(path)
    if profile.label_kind != "continuous":
        msg = (
            f"profile {profile.name} has class labels, but a legacy STUD CSV holds linear and "
            "angular velocities; pass --profile p3dx"
        )
        raise RecordingError(spath, msg)
    width = sample_width(profile)
    table = read_table(path, spath)
    cols = int(table.field_counts()[0])
    what = f"{profile.n_sensors} ranges, linear, angular per sample"
    if cols % width:
        raise table.error(1, f"{cols} columns is not a multiple of {width} ({what})")
    if length is not None and cols != length * width:
        msg = f"{cols} columns are {cols // width} samples of {width}, not the {length} given"
        raise table.error(1, msg)
    table.check_fields(cols, f"{cols // width} samples of {width}, as on line 1")
    rows = table.numbers(cols)
    n_rows = rows.shape[0]
    del table
    samples, segment = rebuild_samples(rows, width)
    t = synthetic_times(segment, profile.rate_hz)
    n = profile.n_sensors
    ranges = samples[:, :n].astype(np.float32)
    finite = np.isfinite(ranges).all(axis=1)
    ranges[~finite] = np.nan
    status = np.where(finite, ScanStatus.OK, ScanStatus.NON_FINITE).astype(np.int8)
    linear = samples[:, n].astype(np.float32)
    angular = samples[:, n + 1].astype(np.float32)
    good = np.isfinite(linear) & np.isfinite(angular)
    digest, size = sha256_source(path)
    n_segments = int(segment[-1]) + 1
    info = SourceInfo(
        recording=recording,
        file=spath,
        kind=KIND,
        sha256=digest,
        bytes=size,
        messages={"rows": n_rows, "samples": int(t.size)},
        time_span=(float(t[0]), float(t[-1])),
    )
    notes = (
        f"timestamps synthesised at {profile.rate_hz:g} Hz from 0 s; the CSV has none",
        f"{n_rows} rows of {cols // width} samples rebuilt into {t.size} samples in "
        f"{n_segments} segment(s); a break leaves a gap of {BREAK_PERIODS} sample periods",
    )
    return Stream(
        info=info,
        scan_time=t,
        scan_status=status,
        ranges=ranges,
        cmd_time=t[good],
        linear=linear[good],
        angular=angular[good],
        commands_rejected=int((~good).sum()),
        notes=notes,
    )
