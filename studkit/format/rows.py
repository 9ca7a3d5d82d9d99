"""Every instance of a dataset, all splits together, as numpy arrays sorted by (recording, end).

For tools that look at a dataset as a whole (`studkit export`, `studkit compare`) rather than a
split in a view (`studkit.load`). Columns are read from the shards with pyarrow and checked
against dataset.json's instance length and sensor count.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.constants import SPLITS
from studkit.errors import DatasetFormatError
from studkit.format.layout import Layout
from studkit.format.metadata import read_metadata
from studkit.format.shardfile import numpy_values

I8 = npt.NDArray[np.int8]
I64 = npt.NDArray[np.int64]


@dataclass(frozen=True)
class DatasetRows:
    """All instances of one dataset: split code (0 train, 1 validation, 2 test), recording,
    end and segment of each, and the asked-for columns, in (recording, end) order."""

    root: Path
    meta: dict[str, Any]
    split: I8
    recording: npt.NDArray[np.str_]
    end: I64
    segment: I64
    columns: dict[str, npt.NDArray[Any]]

    def __len__(self) -> int:
        return int(self.end.shape[0])

    @property
    def length(self) -> int:
        """Samples per instance."""
        return int(self.meta["instance"]["length"])

    @property
    def n_sensors(self) -> int:
        return int(self.meta["fields"]["ranges"]["shape"][1])


def _read_shard(path: Path, names: Sequence[str], length: int, n: int) -> dict[str, Any]:
    if not path.is_file():
        msg = f"{path}: shard listed in dataset.json is missing"
        raise DatasetFormatError(msg)
    try:
        table = pq.read_table(path, columns=["recording", "end", "segment", *names])
    except (pa.ArrowException, OSError) as err:
        msg = f"{path}: cannot read the shard ({err}); the dataset is damaged"
        raise DatasetFormatError(msg) from err
    rows = table.num_rows
    out: dict[str, Any] = {
        "recording": np.asarray(table.column("recording").to_pylist(), dtype=np.str_),
        "end": numpy_values(table.column("end"), 0, str(path), "end").astype(np.int64),
        "segment": numpy_values(table.column("segment"), 0, str(path), "segment").astype(np.int64),
    }
    for name in names:
        shape = (rows, length, n) if name == "ranges" else (rows, length)
        values = numpy_values(table.column(name), 2 if name == "ranges" else 1, str(path), name)
        if values.size != int(np.prod(shape)):
            msg = f"{path}: column {name!r} does not hold {shape[1:]} values per row"
            raise DatasetFormatError(msg)
        out[name] = values.reshape(shape)
    return out


def read_rows(root: Path, columns: Sequence[str]) -> DatasetRows:
    """Every instance of the dataset at `root`, with `columns` (e.g. `ranges`, `linear`)."""
    meta = read_metadata(root)
    try:
        length = int(meta["instance"]["length"])
        n = int(meta["fields"]["ranges"]["shape"][1])
    except (KeyError, IndexError, TypeError, ValueError) as err:
        msg = f"{root}: dataset.json has no instance length or ranges shape ({err!r})"
        raise DatasetFormatError(msg) from err
    missing = [c for c in columns if c not in meta["fields"]]
    if missing:
        msg = f"{root}: the dataset has no column {', '.join(missing)}"
        raise DatasetFormatError(msg)
    layout = Layout(root)
    parts: list[dict[str, Any]] = []
    codes: list[I8] = []
    for code, split in enumerate(SPLITS):
        for shard in meta["splits"][split]["shards"]:
            part = _read_shard(layout.shard(shard["path"]), columns, length, n)
            parts.append(part)
            codes.append(np.full(part["end"].shape, code, dtype=np.int8))

    def cat(key: str, empty: npt.NDArray[Any]) -> npt.NDArray[Any]:
        return np.concatenate([p[key] for p in parts]) if parts else empty

    recording = cat("recording", np.zeros(0, np.str_))
    end = cat("end", np.zeros(0, np.int64))
    order = np.lexsort((end, recording))
    shapes = {c: (0, length, n) if c == "ranges" else (0, length) for c in columns}
    data = {c: cat(c, np.zeros(shapes[c], np.float32))[order] for c in columns}
    return DatasetRows(
        root=root,
        meta=meta,
        split=(np.concatenate(codes) if codes else np.zeros(0, np.int8))[order],
        recording=recording[order],
        end=end[order],
        segment=cat("segment", np.zeros(0, np.int64))[order],
        columns=data,
    )
