"""The dataset's set of files against what it claims: checksums.sha256, the files every folder
has, and the shards dataset.json declares (names, presence, sha256 and bytes, rows per split).

All of it works from the hashes :meth:`_Folder.hash_files` computed, so no file is read twice
here; a shard's content is the job of :mod:`studkit.validate.shards`.
"""

from __future__ import annotations

import re

from studkit.constants import SPLITS
from studkit.errors import StorageError
from studkit.validate.folder import CHECKSUMS, DATASET_JSON, _Folder
from studkit.validate.metadata import _Plan
from studkit.validate.report import Check, _Collector

REQUIRED = ("README.md", "report.json")
"""Files of the layout (SPEC.md section 4) besides dataset.json, the checksums and the shards."""
LINE_RE = re.compile(r"([0-9a-fA-F]{64}) [ *](.+)")


def _check_checksums(root: _Folder, actual: dict[str, tuple[str, int]], out: _Collector) -> None:
    """checksums.sha256 is well-formed, lists exactly the other files, and every digest matches."""
    try:
        lines = root.read_text(CHECKSUMS).splitlines()
    except StorageError:
        raise
    except (OSError, UnicodeDecodeError) as err:
        out.add(Check.CHECKSUM, CHECKSUMS, f"missing or unreadable ({err})")
        return
    listed: dict[str, str] = {}
    for n, line in enumerate(lines, start=1):
        m = LINE_RE.fullmatch(line)
        if m is None or m.group(2) in listed or m.group(2) == CHECKSUMS:
            msg = f"line {n} is not '<sha256>  <path of another file>' or repeats a file"
            out.add(Check.CHECKSUM, CHECKSUMS, msg)
        else:
            listed[m.group(2)] = m.group(1).lower()
    for name in sorted(listed.keys() - actual.keys()):
        out.add(Check.CHECKSUM, name, f"listed in {CHECKSUMS} but missing")
    for name in sorted(actual.keys() - listed.keys()):
        out.add(Check.CHECKSUM, name, f"not listed in {CHECKSUMS}")
    for name in sorted(listed.keys() & actual.keys()):
        if listed[name] != actual[name][0]:
            out.add(Check.CHECKSUM, name, f"sha256 {actual[name][0]} does not match {CHECKSUMS}")


def _check_required(actual: dict[str, tuple[str, int]], out: _Collector) -> None:
    """The files of the layout (`REQUIRED`) are there."""
    for name in (n for n in REQUIRED if n not in actual):
        out.add(Check.LAYOUT, name, "missing: every dataset folder has one")


def _check_declared(plan: _Plan, actual: dict[str, tuple[str, int]], out: _Collector) -> None:
    """Rows per split, shard names, presence and sha256/bytes against dataset.json."""
    for split in SPLITS:
        total = sum(s.rows for s in plan.shards if s.split == split)
        if total != plan.split_rows[split]:
            msg = f"splits.{split}.rows is {plan.split_rows[split]}, its shards hold {total}"
            out.add(Check.ROWS, DATASET_JSON, msg)
    for s in plan.shards:
        name = f"data/{s.split}-{s.position:05d}-of-{s.count:05d}.parquet"
        if s.path != name:
            out.add(Check.SHARDS, s.path, f"shard {s.position} of {s.split} should be {name}")
        if s.path not in actual:
            out.add(Check.SHARDS, s.path, f"listed in {DATASET_JSON} but missing")
        elif actual[s.path] != (s.sha256, s.bytes):
            msg = f"sha256 / bytes {actual[s.path]} do not match {DATASET_JSON}"
            out.add(Check.CHECKSUM, s.path, msg)
    listed = {s.path for s in plan.shards}
    for name in sorted(actual):
        if name.startswith("data/") and name.endswith(".parquet") and name not in listed:
            out.add(Check.SHARDS, name, f"Parquet file not listed in {DATASET_JSON}")
