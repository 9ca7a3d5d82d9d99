"""`StudDataset.to_ray()`: one split in one view as a `ray.data.Dataset` of `x` and `y` rows.

The split's shards are read with `ray.data.read_parquet` (only `ranges` and the target's label
columns) and each batch is turned into the view by the same :meth:`ViewSpec.transform_tail` the
loader uses: the newest `spec.samples` rows of `ranges`, and the newest value of each label
column. Order is preserved (on this dataset's own context, not Ray's global one), so row `i` is
`ds[i]`. A dataset behind a URL (`ds.path` a :class:`studkit.store.Location`) is read through
its fsspec filesystem (as a pyarrow filesystem). Ray is the `ray` extra, imported only here.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from studkit.errors import MissingDependencyError
from studkit.executors import RAY_HINT
from studkit.format.shardfile import numpy_values
from studkit.store import Location
from studkit.views import ViewSpec

if TYPE_CHECKING:
    from studkit.loader import StudDataset


__all__ = ["to_ray"]

BATCH_ROWS = 256
"""Instances per view batch in the Ray tasks: 40 MB of 3-D x at (66, 200). Left to Ray, a batch
was a whole shard (2.8 GB of 3-D x for 18,000 instances), 2.4x slower to stream."""


def _ray_data() -> Any:
    try:
        import ray.data
    except ImportError as err:
        msg = f"StudDataset.to_ray() needs Ray Data, which is not installed: {RAY_HINT}"
        raise MissingDependencyError(msg) from err
    return ray.data


def _view_batch(
    batch: pa.Table,
    *,
    spec: ViewSpec,
    length: int,
    n_sensors: int,
    labels: tuple[str, ...],
    both: bool,
    classes: bool,
) -> dict[str, npt.NDArray[Any]]:
    """A batch of shard rows as {"x": (B, *x_shape) float32, "y": (B,) or (B, 2)}."""
    m = batch.num_rows
    ranges = numpy_values(batch.column("ranges"), 2, "a shard", "ranges").reshape(
        m, length, n_sensors
    )
    x = spec.transform_tail(ranges[:, length - spec.samples :], copy=True)
    newest = [
        numpy_values(batch.column(c), 1, "a shard", c).reshape(m, length)[:, -1] for c in labels
    ]
    y_dtype = np.int64 if classes else np.float32
    y = np.stack(newest, axis=1) if both else newest[0]
    return {"x": x, "y": np.ascontiguousarray(y, dtype=y_dtype)}


def _shard_paths(ds: StudDataset) -> tuple[list[str], Any]:
    """The split's shard paths and the pyarrow filesystem to read them with (None: local; a
    file:// dataset is a local Path by the time it is loaded)."""
    rels = [str(s["path"]) for s in ds.info["splits"][ds.split]["shards"]]
    root: Path | Location = ds.path
    if isinstance(root, Location):
        import pyarrow.fs as pafs

        base = root.path.rstrip("/")
        return [f"{base}/{r}" for r in rels], pafs.PyFileSystem(pafs.FSSpecHandler(root.fs))
    return [str(Path(root) / r) for r in rels], None


def to_ray(ds: StudDataset) -> Any:
    """The split and view of `ds` as a `ray.data.Dataset` with columns `x` and `y`, in order.

    `x` is float32 of shape `ds.x_shape`, `y` as `ds[i]` gives it (float32 scalar, float32
    `[linear, angular]` for target="both", int64 class index). Connects to (or starts) Ray the
    way `ray.data` does when the dataset is first executed.
    """
    data = _ray_data()
    paths, filesystem = _shard_paths(ds)
    columns = ["ranges", *ds.target.columns]
    if not paths:
        empty = data.from_items([])
        empty.context.execution_options.preserve_order = True
        return empty
    read = data.read_parquet(paths, filesystem=filesystem).select_columns(columns)
    read.context.execution_options.preserve_order = True  # this dataset's context, not global
    return read.map_batches(
        _view_batch,
        batch_format="pyarrow",
        batch_size=BATCH_ROWS,
        zero_copy_batch=True,
        fn_kwargs={
            "spec": ds.spec,
            "length": ds.instance_length,
            "n_sensors": ds.n_sensors,
            "labels": tuple(ds.target.columns),
            "both": len(ds.y_shape) == 1,
            "classes": ds.target.value == "class",
        },
    )
