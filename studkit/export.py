"""A dataset back to the paper's legacy CSV layout (`studkit export --format stud-csv`).

One row per instance, no header: L samples oldest first, each its n ranges (16 for p3dx), linear
and angular velocity. Rows are every split's instances merged and sorted by (recording, end),
which is the order `convert` read them from a CSV, so importing a CSV and exporting it gives the
same rows in the same order. With L below the instance length a row holds the instance's newest
L samples (the paper's own code took the oldest L of its 48; with stride-1 instances that is the
same set of windows shifted by 48 - L instances). Every value is written in the shortest text
that reads back to the same float32. The file is written beside the target and renamed in.
"""

from __future__ import annotations

import enum
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc

from studkit.atomic import staged
from studkit.errors import OutputExistsError, UsageError
from studkit.format.metadata import read_metadata
from studkit.format.rows import read_rows
from studkit.loader import resolve_dataset

F32 = npt.NDArray[np.float32]

CHUNK_ROWS = 4096


class ExportFormat(enum.StrEnum):
    """Layouts `studkit export` writes."""

    STUD_CSV = "stud-csv"


@dataclass(frozen=True)
class ExportResult:
    path: Path
    rows: int
    length: int
    columns: int
    dropped: int = 0
    """Instances the conversion dropped for leakage (block split): not in the dataset, so not
    in the export."""


def stud_csv_rows(ranges: F32, linear: F32, angular: F32, length: int) -> F32:
    """(N, length * (n + 2)) rows: the newest `length` samples, each n ranges, linear, angular."""
    sl = slice(ranges.shape[1] - length, None)
    samples = np.concatenate(
        [ranges[:, sl], linear[:, sl, None], angular[:, sl, None]], axis=2, dtype=np.float32
    )
    return samples.reshape(samples.shape[0], -1)


def csv_chunks(rows: F32) -> Iterator[bytes]:
    """Comma-separated lines, each float32 in its shortest round-trip text, LF endings, a few
    thousand rows per chunk."""
    for a in range(0, rows.shape[0], CHUNK_ROWS):
        block = np.ascontiguousarray(rows[a : a + CHUNK_ROWS])
        text = pc.cast(pa.array(block.reshape(-1)), pa.string())
        offsets = pa.array(np.arange(0, block.size + 1, block.shape[1], dtype=np.int32))
        joined = pc.binary_join(pa.ListArray.from_arrays(offsets, text), ",")
        yield "".join(f"{line}\n" for line in joined.to_pylist()).encode("ascii")


def _write_atomic(path: Path, chunks: Iterable[bytes]) -> None:
    """Write beside `path`, then rename onto it; nothing is left behind on failure."""
    with staged(path) as tmp, tmp.open("wb") as fh:
        for chunk in chunks:
            fh.write(chunk)


def export_stud_csv(
    source: str | os.PathLike[str],
    output: Path,
    *,
    length: int | None = None,
    overwrite: bool = False,
) -> ExportResult:
    """Write every instance of a continuous-label dataset as a legacy STUD CSV."""
    root = resolve_dataset(source)
    meta = read_metadata(root)
    labels = meta.get("labels", {})
    if labels.get("kind") == "classes":
        names = ", ".join(labels.get("classes", []))
        msg = (
            f"{root}: dataset has class labels ({names}); the legacy STUD CSV layout holds "
            "linear and angular velocities"
        )
        raise UsageError(msg)
    full = int(meta["instance"]["length"])
    chosen = full if length is None else length
    if not 1 <= chosen <= full:
        msg = f"--length {chosen}: must be between 1 and the instance length {full}"
        raise UsageError(msg)
    if output.exists() and not overwrite:
        msg = f"{output}: file exists; pass --overwrite to replace it"
        raise OutputExistsError(msg)
    data = read_rows(root, ["ranges", "linear", "angular"])
    c = data.columns
    rows = stud_csv_rows(c["ranges"], c["linear"], c["angular"], chosen)
    _write_atomic(output, csv_chunks(rows))
    dropped = int(meta.get("counts", {}).get("dropped_for_leakage", 0))
    return ExportResult(output, int(rows.shape[0]), chosen, int(rows.shape[1]), dropped)
