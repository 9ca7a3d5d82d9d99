"""UCI Wall-Following Robot Navigation files -> a Stream (SPEC.md section 7).

`sensor_readings_24.data`, `_4.data` and `_2.data`: no header, each line `v1,...,vN,Class` with
the readings in metres and a class name, rows in time order at 9 Hz, CRLF or LF endings, with or
without a final newline. One file is one recording. The readings are stored as given: they are
each sensor's own distance, not echo points, so the centre-distance rule of bags (paper Eq. 1)
does not apply. The file has no timestamps: row k is given `t = k / rate_hz`, and its class is
the command at the same time (sync bias 0), stored as the index into the profile's classes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studkit.errors import RecordingError
from studkit.profiles import Profile
from studkit.sources.base import ScanStatus, SourceInfo, Stream
from studkit.sources.hashing import sha256_source
from studkit.sources.table import read_table

KIND = "uci-wall-following"
PROFILE_BY_FIELDS: dict[int, str] = {25: "scitos-g5-24", 5: "scitos-g5-4", 3: "scitos-g5-2"}
"""The built-in profile for each field count (24, 4 or 2 readings and the class)."""


def uci_profile_name(path: Path, display: str | None = None) -> str:
    """The built-in SCITOS G5 profile for a UCI file, by the field count of its first line."""
    spath = display or str(path)
    try:
        with path.open("rb") as fh:
            first = fh.readline()
    except OSError as err:
        raise RecordingError(spath, f"cannot read ({err.strerror or err})") from err
    if not first.strip():
        read_table(path, spath)  # raises the reader's own error for an empty file or line
    fields = first.count(b",") + 1
    name = PROFILE_BY_FIELDS.get(fields)
    if name is None:
        known = ", ".join(str(k) for k in sorted(PROFILE_BY_FIELDS, reverse=True))
        msg = (
            f"line 1: {fields} fields; UCI Wall-Following files have {known} "
            "(24, 4 or 2 readings and the class); pass --profile"
        )
        raise RecordingError(spath, msg)
    return name


def read_uci(path: Path, profile: Profile, *, recording: str, display: str | None = None) -> Stream:
    """Read one UCI Wall-Following file with a class-labelled profile of its sensor count."""
    spath = display or str(path)
    if profile.label_kind != "classes":
        msg = (
            f"profile {profile.name} has continuous labels; UCI Wall-Following files need a "
            "class-labelled profile such as scitos-g5-24"
        )
        raise RecordingError(spath, msg)
    n = profile.n_sensors
    table = read_table(path, spath)
    table.check_fields(n + 1, f"{n} readings and the class, profile {profile.name}")
    values = table.numbers(n)
    index = {c.encode("utf-8"): k for k, c in enumerate(profile.classes)}
    names = table.last_field()
    action = np.fromiter((index.get(c, -1) for c in names), np.int8, len(names))
    unknown = np.flatnonzero(action < 0)
    if unknown.size:
        k = int(unknown[0])
        text = names[k].decode("latin-1")
        msg = f"unknown class {text!r}; expected one of {', '.join(profile.classes)}"
        raise table.error(k + 1, msg)
    rows = len(table)
    del table
    ranges = values.astype(np.float32)
    finite = np.isfinite(ranges).all(axis=1)
    ranges[~finite] = np.nan
    t = np.arange(rows, dtype=np.float64) / profile.rate_hz
    digest, size = sha256_source(path)
    info = SourceInfo(
        recording=recording,
        file=spath,
        kind=KIND,
        sha256=digest,
        bytes=size,
        messages={"rows": rows},
        time_span=(float(t[0]), float(t[-1])),
    )
    nan = np.full(rows, np.nan, dtype=np.float32)
    return Stream(
        info=info,
        scan_time=t,
        scan_status=np.where(finite, ScanStatus.OK, ScanStatus.NON_FINITE).astype(np.int8),
        ranges=ranges,
        cmd_time=t.copy(),
        linear=nan,
        angular=nan.copy(),
        action=action,
        notes=(f"timestamps synthesised at {profile.rate_hz:g} Hz from 0 s; the file has none",),
    )
