"""Comma-separated text tables without a header (legacy STUD CSV, UCI Wall-Following).

The file is split into lines once (LF or CRLF, with or without a final newline) so that every
problem is reported as one line naming the file and the 1-based line number. Numbers are parsed
by numpy's C reader; only when it fails are the cells scanned, to say which one is bad.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from studkit.errors import RecordingError

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

NUMBER = re.compile(
    rb"[ \t]*[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)[ \t]*", re.IGNORECASE
)
"""What numpy's reader takes as a float (a decimal number, nan or inf, blanks around it)."""


@dataclass(frozen=True)
class TextTable:
    """The lines of a table file, line endings removed."""

    display: str
    lines: list[bytes]

    def __len__(self) -> int:
        return len(self.lines)

    def error(self, line: int, message: str) -> RecordingError:
        """A one-line error about the 1-based line `line`."""
        return RecordingError(self.display, f"line {line}: {message}")

    def field_counts(self) -> I64:
        """Comma-separated fields on each line."""
        return np.fromiter((ln.count(b",") + 1 for ln in self.lines), np.int64, len(self.lines))

    def check_fields(self, expected: int, what: str) -> None:
        """Every line has `expected` fields, else an error naming the first line that has not."""
        counts = self.field_counts()
        bad = np.flatnonzero(counts != expected)
        if bad.size:
            k = int(bad[0])
            raise self.error(k + 1, f"{counts[k]} fields, expected {expected} ({what})")

    def numbers(self, columns: int) -> F64:
        """(lines, columns) float64 of the first `columns` fields of every line."""
        try:
            values = np.loadtxt(
                self.lines,
                delimiter=",",
                comments=None,
                dtype=np.float64,
                usecols=range(columns),
                ndmin=2,
                encoding="latin-1",
            )
        except ValueError as err:
            raise self._bad_cell(columns, err) from err
        if values.shape[0] != len(self.lines):
            msg = f"read {values.shape[0]} rows from {len(self.lines)} lines"
            raise self.error(len(self.lines), msg)
        out: F64 = values
        return out

    def last_field(self) -> list[bytes]:
        """The last field of every line, stripped of blanks."""
        return [ln.rsplit(b",", 1)[-1].strip() for ln in self.lines]

    def _bad_cell(self, columns: int, err: ValueError) -> RecordingError:
        for k, ln in enumerate(self.lines):
            for c, cell in enumerate(ln.split(b",")[:columns]):
                if NUMBER.fullmatch(cell) is None:
                    text = cell.decode("latin-1")
                    hint = " (a header line? these files have none)" if k == 0 else ""
                    return self.error(k + 1, f"column {c + 1}: {text!r} is not a number{hint}")
        return RecordingError(self.display, f"cannot read the numbers ({err})")


def read_table(path: Path, display: str) -> TextTable:
    """The file's lines: refused when it is empty or has an empty line."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise RecordingError(display, f"cannot read ({err.strerror or err})") from err
    if not raw or raw.isspace():
        raise RecordingError(display, "line 1: empty file, no rows")
    lines = raw.split(b"\n")
    if lines[-1] == b"":
        lines.pop()
    lines = [ln[:-1] if ln.endswith(b"\r") else ln for ln in lines]
    table = TextTable(display, lines)
    blank = next((k for k, ln in enumerate(lines) if not ln.strip()), None)
    if blank is not None:
        raise table.error(blank + 1, "empty line")
    return table
