"""dataset.json's counts and train statistics against what the shards and the ledger hold.

These read dataset.json values the schema may not have vouched for (the schema is checked, but
its findings do not stop the run), so each check runs :func:`_guarded`: a malformed value is one
finding, not a crash.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from studkit.validate.folder import DATASET_JSON
from studkit.validate.ledger import _Ledger
from studkit.validate.metadata import MALFORMED
from studkit.validate.report import Check, _Collector


def _check_counts(meta: dict[str, Any], rows: dict[str, int | None], out: _Collector) -> None:
    """counts.* against the rows found in the shards, and scans = accepted + rejected."""
    counts = meta["counts"]
    per = counts["instances_per_split"]
    for split, n in rows.items():
        if n is not None and per.get(split) != n:
            msg = f"counts.instances_per_split.{split} is {per.get(split)}, the split has {n} rows"
            out.add(Check.COUNTS, DATASET_JSON, msg)
    if counts["instances"] != sum(per.values()):
        msg = f"counts.instances {counts['instances']} != sum of instances_per_split"
        out.add(Check.COUNTS, DATASET_JSON, msg)
    rejected = sum(counts["rejected"].values())
    if counts["scans_read"] != counts["accepted"] + rejected:
        msg = f"counts.scans_read {counts['scans_read']} != accepted + rejected ({rejected})"
        out.add(Check.COUNTS, DATASET_JSON, msg)


def _check_statistics(meta: dict[str, Any], ledger: _Ledger, out: _Collector) -> None:
    """The train statistics count the distinct samples the train split covers."""
    stated, covered = meta["statistics"]["ranges"]["count"], ledger.covered("train")
    if stated != covered:
        msg = f"statistics.ranges.count is {stated}, the train split covers {covered} samples"
        out.add(Check.STATISTICS, DATASET_JSON, msg)


def _guarded(out: _Collector, check: Check, fn: Callable[[], None]) -> None:
    """Run a check on dataset.json values that the schema may not have vouched for."""
    try:
        fn()
    except MALFORMED as err:
        out.add(check, DATASET_JSON, f"cannot be checked: malformed dataset.json ({err!r})")
