"""`validate_dataset`: run every check of a dataset folder in order, collecting all findings.

The flow: dataset.json (:mod:`~studkit.validate.metadata`) -> every file hashed
(:mod:`~studkit.validate.folder`) -> checksums, layout and declared shards
(:mod:`~studkit.validate.files`) -> each shard's content (:mod:`~studkit.validate.shards`,
:mod:`~studkit.validate.rows`, :mod:`~studkit.validate.ledger`) -> leakage, counts and statistics
(:mod:`~studkit.validate.counts`). A check whose input is unusable is skipped rather than
reporting what follows from it: an unknown format stops after dataset.json, and a dataset.json
the plan cannot be read from leaves the shards unchecked.
"""

from __future__ import annotations

from pathlib import Path

from studkit.constants import SPLITS
from studkit.store import Location
from studkit.validate.counts import _check_counts, _check_statistics, _guarded
from studkit.validate.files import _check_checksums, _check_declared, _check_required
from studkit.validate.folder import DATASET_JSON, _Folder, _LocalFolder, _RemoteFolder
from studkit.validate.ledger import _check_leakage, _Ledger
from studkit.validate.metadata import MALFORMED, _load_meta, _Plan, _plan
from studkit.validate.report import Check, Summary, ValidationReport, _Collector
from studkit.validate.shards import _check_shards


def validate_dataset(root: Path | Location) -> ValidationReport:
    """Check every file of a dataset folder (a local Path, or a Location read in place),
    collecting all findings rather than stopping.

    Failures of the store itself (unreachable, no credentials) raise StorageError rather than
    becoming findings.
    """
    out = _Collector()
    folder: _Folder
    if isinstance(root, Location) and root.local_path is not None:
        root = root.local_path
    if isinstance(root, Location):
        root.forget()
        folder = _RemoteFolder(root)
    else:
        root = Path(root)
        if not root.is_dir():
            out.add(Check.METADATA, str(root), "not a folder")
            return ValidationReport(root, out.close(), Summary(dict.fromkeys(SPLITS, 0), 0, 0, 0))
        folder = _LocalFolder(root)
    meta, known = _load_meta(folder, out)
    hashed = folder.hash_files() if known else {}
    if known:
        _check_checksums(folder, hashed, out)
        _check_required(hashed, out)
    plan: _Plan | None = None
    if meta is not None:
        try:
            plan = _plan(meta)
        except MALFORMED as err:
            out.add(Check.METADATA, DATASET_JSON, f"lacks what the shard checks need ({err!r})")
    rows: dict[str, int | None] = dict.fromkeys(SPLITS, 0)
    checked, ledger = 0, _Ledger(1)
    if meta is not None and plan is not None:
        _check_declared(plan, hashed, out)
        ledger = _Ledger(plan.length)
        rows, partial, checked = _check_shards(folder, plan, hashed, ledger, out)
        _check_leakage(plan, ledger, out)
        _guarded(out, Check.COUNTS, lambda: _check_counts(meta, rows, out))
        if "train" not in partial:
            _guarded(out, Check.STATISTICS, lambda: _check_statistics(meta, ledger, out))
    per_split = {s: n or 0 for s, n in rows.items()}
    size = sum(n for _, n in hashed.values())
    return ValidationReport(
        root, out.close(), Summary(per_split, checked, size, ledger.shared()[0])
    )
