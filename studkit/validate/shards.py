"""Each shard's content: read it (locally, or fetched whole from a Location), check its row count
and Arrow schema against dataset.json, then stream it in record batches through the row checks
(:mod:`studkit.validate.rows`) and into the ledger (:mod:`studkit.validate.ledger`).

Only shards with a well-formed name that were found on disk are read; memory stays bounded by
one batch (one whole shard for a remote folder) and the ledger.
"""

from __future__ import annotations

import re

import pyarrow as pa

from studkit.constants import SPLITS
from studkit.errors import StorageError
from studkit.format.schema import arrow_schema
from studkit.validate.folder import DATASET_JSON, _Folder
from studkit.validate.ledger import _Ledger
from studkit.validate.metadata import _Plan, _Shard
from studkit.validate.report import Check, _Collector, _Rows
from studkit.validate.rows import _check_batch, _check_ids

BATCH_ROWS = 4096
SHARD_RE = re.compile(r"data/(train|validation|test)-[0-9]{5}-of-[0-9]{5}\.parquet")


def _check_schema(actual: pa.Schema, plan: _Plan, file: str, out: _Collector) -> bool:
    """Column names, types and nullability equal the schema dataset.json implies."""
    classes = plan.n_classes is not None
    want = arrow_schema(
        length=plan.length, n_sensors=plan.n_sensors, classes=classes, scenes=plan.scenes
    )
    if actual.names != want.names:
        out.add(Check.SCHEMA, file, f"columns {actual.names} differ from {want.names}")
        return False
    wrong = [(g, e) for g, e in zip(actual, want, strict=True) if not g.equals(e)]
    for got, exp in wrong:
        nulls = f"nullable={got.nullable}, expected {exp.nullable}"
        out.add(
            Check.SCHEMA, file, f"column {got.name} is {got.type}, expected {exp.type}; {nulls}"
        )
    return not wrong


def _check_shard(
    root: _Folder, shard: _Shard, plan: _Plan, ledger: _Ledger, out: _Collector
) -> tuple[int | None, bool]:
    """(rows in the file or None if unreadable, whether all of its content was checked)."""
    try:
        pf = root.parquet(shard.path)
    except StorageError:
        raise
    except (OSError, pa.ArrowException) as err:
        out.add(Check.SCHEMA, shard.path, f"not a readable Parquet file ({err})")
        return None, False
    rows = int(pf.metadata.num_rows)
    if rows != shard.rows:
        out.add(Check.ROWS, shard.path, f"has {rows} rows, {DATASET_JSON} says {shard.rows}")
    if not _check_schema(pf.schema_arrow, plan, shard.path, out):
        return rows, False
    try:
        for batch in pf.iter_batches(batch_size=BATCH_ROWS):
            flag = _Rows(out, shard.path, batch.column("instance_id"))
            _check_batch(batch, plan, flag)
            ledger.book(batch, shard.split, _check_ids(batch, plan, flag), plan, flag)
    except StorageError:
        raise
    except (OSError, pa.ArrowException) as err:
        out.add(Check.SCHEMA, shard.path, f"data cannot be read ({err})")
        return rows, False
    return rows, True


def _check_shards(
    root: _Folder, plan: _Plan, hashed: dict[str, tuple[str, int]], ledger: _Ledger, out: _Collector
) -> tuple[dict[str, int | None], set[str], int]:
    """(rows per split, None where a shard is unreadable; splits not fully read; shards read)."""
    rows: dict[str, int | None] = dict.fromkeys(SPLITS, 0)
    partial: set[str] = set()
    checked = 0
    for shard in plan.shards:
        n, done = None, False
        if SHARD_RE.fullmatch(shard.path) and shard.path in hashed:
            n, done = _check_shard(root, shard, plan, ledger, out)
        current = rows[shard.split]
        rows[shard.split] = None if n is None or current is None else current + n
        checked += done
        if not done:
            partial.add(shard.split)
    return rows, partial, checked
