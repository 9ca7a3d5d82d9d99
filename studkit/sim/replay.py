"""Recorded commands to replay: from a simlog, or from a CSV of `t,linear,angular`.

A simlog also gives each tick's pose and segment, so a replay starts each segment where the
recorded one started; a CSV gives commands only and starts at the map's home.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from studkit.errors import RecordingError
from studkit.sim.geometry import F64
from studkit.sim.simlog import SIMLOG_FORMAT, read_simlog_data

__all__ = ["CommandLog", "read_commands"]


@dataclass(frozen=True, eq=False)
class CommandLog:
    """Commands in time order, with the recorded poses and segments when known."""

    source: str
    t: F64
    linear: F64
    angular: F64
    segment: npt.NDArray[np.int32] | None = None
    pose: F64 | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def new_segment(self, k: int, max_step: float) -> bool:
        """Does tick k start a new segment (a segment number change or a gap in time)?"""
        if self.segment is not None and self.segment[k] != self.segment[k - 1]:
            return True
        return bool(self.t[k] - self.t[k - 1] > max_step)


def _read_csv(path: Path, text: str, spath: str) -> CommandLog:
    rows: list[tuple[float, float, float]] = []
    reader = csv.reader(io.StringIO(text))
    for lineno, row in enumerate(reader, start=1):
        cells = [c.strip() for c in row]
        if not cells or all(not c for c in cells):
            continue
        if lineno == 1 and [c.lower() for c in cells[:3]] == ["t", "linear", "angular"]:
            continue
        if len(cells) != 3:
            msg = f"line {lineno}: expected 3 values t,linear,angular, found {len(cells)}"
            raise RecordingError(spath, msg)
        try:
            vals = tuple(float(c) for c in cells)
        except ValueError:
            raise RecordingError(spath, f"line {lineno}: {row!r} is not three numbers") from None
        if not all(math.isfinite(v) for v in vals):
            raise RecordingError(spath, f"line {lineno}: non-finite value in {row!r}")
        if rows and vals[0] < rows[-1][0]:
            msg = f"line {lineno}: time goes backwards: t={vals[0]} s after t={rows[-1][0]} s"
            raise RecordingError(spath, msg)
        rows.append((vals[0], vals[1], vals[2]))
    if not rows:
        raise RecordingError(spath, "holds no commands (expected lines t,linear,angular)")
    arr = np.array(rows, dtype=np.float64)
    return CommandLog(spath, arr[:, 0].copy(), arr[:, 1].copy(), arr[:, 2].copy())


def read_commands(path: Path, *, display: str | None = None) -> CommandLog:
    """Commands from a simlog (recognised by its header) or a CSV file."""
    spath = display or str(path)
    try:
        text = path.read_text("utf-8")
    except FileNotFoundError:
        raise RecordingError(spath, "no such file to replay") from None
    except (OSError, UnicodeDecodeError) as err:
        raise RecordingError(spath, f"cannot read commands from it ({err})") from err
    if text.lstrip().startswith("{") and SIMLOG_FORMAT in text.split("\n", 1)[0]:
        data = read_simlog_data(path, display=spath)
        return CommandLog(spath, data.t, data.linear, data.angular, data.segment, data.pose)
    return _read_csv(path, text, spath)
