"""What changed between two dataset versions, and which semantic-version bump that implies.

Instances are matched by `instance_id` within each split and compared by a per-row content hash
over the columns both versions have. Patch: the same instances with the same content (only the
card, metadata, profile text or shard layout changed). Minor: the same instances, new fields.
Major: instances added, removed, changed or moved between splits, or fields removed or retyped.
"""

from __future__ import annotations

import enum
import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from studkit.constants import SPLITS
from studkit.errors import DatasetFormatError, VersionConflictError
from studkit.format.metadata import read_metadata

__all__ = [
    "Bump",
    "DatasetDiff",
    "SplitDiff",
    "check_replacement",
    "diff_datasets",
    "row_hashes",
    "version_bump",
]


class Bump(enum.IntEnum):
    """The semantic-version part a change needs, ordered so max() gives the strongest."""

    NONE = 0
    PATCH = 1
    MINOR = 2
    MAJOR = 3

    @property
    def label(self) -> str:
        return self.name.lower()


@dataclass(frozen=True)
class SplitDiff:
    """Instance ids added, removed and changed in one split (sorted)."""

    split: str
    added: list[str]
    removed: list[str]
    changed: list[str]
    unchanged: int

    @property
    def same(self) -> bool:
        return not (self.added or self.removed or self.changed)


@dataclass(frozen=True)
class DatasetDiff:
    """Everything that differs between dataset `old` and dataset `new`."""

    old: dict[str, Any]
    new: dict[str, Any]
    splits: list[SplitDiff]
    fields_added: list[str] = field(default_factory=list)
    fields_removed: list[str] = field(default_factory=list)
    fields_changed: list[str] = field(default_factory=list)
    profile_changed: list[str] = field(default_factory=list)
    files_differ: bool = False

    @property
    def same_instances(self) -> bool:
        return all(s.same for s in self.splits)

    @property
    def bump(self) -> Bump:
        """The smallest bump from old's version that describes the change."""
        if not self.same_instances or self.fields_removed or self.fields_changed:
            return Bump.MAJOR
        if self.fields_added:
            return Bump.MINOR
        if self.profile_changed or self.files_differ:
            return Bump.PATCH
        return Bump.NONE

    def to_dict(self) -> dict[str, Any]:
        return {
            "old": {"name": self.old["name"], "version": self.old["version"]},
            "new": {"name": self.new["name"], "version": self.new["version"]},
            "bump": self.bump.label,
            "version_bump": version_bump(self.old["version"], self.new["version"]).label,
            "splits": {
                s.split: {
                    "added": s.added,
                    "removed": s.removed,
                    "changed": s.changed,
                    "unchanged": s.unchanged,
                }
                for s in self.splits
            },
            "fields": {
                "added": self.fields_added,
                "removed": self.fields_removed,
                "changed": self.fields_changed,
            },
            "profile_changed": self.profile_changed,
        }

    def lines(self, *, limit: int = 5) -> list[str]:
        """Human-readable summary, a few ids per list."""
        o, n = self.old, self.new
        out = [f"{o['name']} {o['version']} -> {n['name']} {n['version']}"]
        for s in self.splits:
            out.append(
                f"  {s.split}: +{len(s.added)} added, -{len(s.removed)} removed, "
                f"~{len(s.changed)} changed, {s.unchanged} unchanged"
            )
            for sign, ids in (("+", s.added), ("-", s.removed), ("~", s.changed)):
                shown = ", ".join(ids[:limit]) + (" ..." if len(ids) > limit else "")
                if ids:
                    out.append(f"    {sign} {shown}")
        for what, names in (
            ("fields added", self.fields_added),
            ("fields removed", self.fields_removed),
            ("fields changed", self.fields_changed),
            ("profile changed", self.profile_changed),
        ):
            if names:
                out.append(f"  {what}: {', '.join(names)}")
        bump = self.bump
        have = version_bump(o["version"], n["version"])
        verdict = "no change" if bump is Bump.NONE else f"needs a {bump.label} bump"
        out.append(f"  {verdict}; the version change is {have.label}")
        if have < bump:
            out.append(f"  warning: {n['version']} is not a {bump.label} bump of {o['version']}")
        return out


def _core(version: str) -> tuple[int, int, int]:
    parts = version.split("-", 1)[0].split("+", 1)[0].split(".")
    return int(parts[0]), int(parts[1]), int(parts[2])


def version_bump(old: str, new: str) -> Bump:
    """Which part of the version moved up from old to new (NONE if equal or lower)."""
    a, b = _core(old), _core(new)
    if b <= a:
        return Bump.PATCH if b == a and old != new else Bump.NONE
    if b[0] > a[0]:
        return Bump.MAJOR
    if b[0] == a[0] and b[1] > a[1]:
        return Bump.MINOR
    return Bump.PATCH


def _row_bytes(column: pa.ChunkedArray) -> list[bytes]:
    """Each row's value of one column as bytes (fixed-size lists flattened)."""
    arr = column.combine_chunks()
    if pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type):
        return [(v or "").encode("utf-8") for v in arr.to_pylist()]
    n = len(arr)
    flat: Any = arr
    while pa.types.is_fixed_size_list(flat.type) or pa.types.is_list(flat.type):
        flat = pc.list_flatten(flat)
    values = np.ascontiguousarray(flat.to_numpy(zero_copy_only=False)).reshape(n, -1)
    return [values[i].tobytes() for i in range(n)]


def row_hashes(table: pa.Table, columns: Iterable[str]) -> dict[str, str]:
    """{instance_id: sha256 of the row's values in `columns`}."""
    names = sorted(columns)
    per_column = [_row_bytes(table.column(c)) for c in names]
    ids = table.column("instance_id").to_pylist()
    out: dict[str, str] = {}
    for i, iid in enumerate(ids):
        h = hashlib.sha256()
        for name, values in zip(names, per_column, strict=True):
            h.update(name.encode())
            h.update(len(values[i]).to_bytes(8, "little"))
            h.update(values[i])
        out[iid] = h.hexdigest()
    return out


def _split_table(root: Path, meta: dict[str, Any], split: str, columns: list[str]) -> pa.Table:
    paths = [root / s["path"] for s in meta["splits"].get(split, {}).get("shards", [])]
    if not paths:
        return pa.table({c: pa.array([], pa.string()) for c in ["instance_id"]})
    return pa.concat_tables(pq.read_table(p, columns=columns) for p in paths)


def _split_hashes(
    root: Path, meta: dict[str, Any], split: str, columns: list[str]
) -> dict[str, str]:
    table = _split_table(root, meta, split, ["instance_id", *columns])
    return row_hashes(table, columns) if table.num_rows else {}


def _diff_fields(old: dict[str, Any], new: dict[str, Any]) -> tuple[list[str], ...]:
    a, b = old["fields"], new["fields"]
    added = sorted(set(b) - set(a))
    removed = sorted(set(a) - set(b))
    changed = sorted(
        k
        for k in set(a) & set(b)
        if (a[k]["dtype"], list(a[k]["shape"])) != (b[k]["dtype"], list(b[k]["shape"]))
    )
    return added, removed, changed


def _shard_sums(meta: dict[str, Any]) -> list[tuple[str, str]]:
    return [(s["path"], s["sha256"]) for sp in SPLITS for s in meta["splits"][sp]["shards"]]


def diff_datasets(old_root: Path, new_root: Path) -> DatasetDiff:
    """Compare two dataset folders instance by instance."""
    old, new = read_metadata(old_root), read_metadata(new_root)
    added, removed, changed = _diff_fields(old, new)
    common = sorted((set(old["fields"]) & set(new["fields"])) - {"instance_id", *changed})
    splits = []
    for split in SPLITS:
        a = _split_hashes(old_root, old, split, common)
        b = _split_hashes(new_root, new, split, common)
        both = set(a) & set(b)
        diffs = sorted(i for i in both if a[i] != b[i])
        splits.append(
            SplitDiff(
                split,
                added=sorted(set(b) - set(a)),
                removed=sorted(set(a) - set(b)),
                changed=diffs,
                unchanged=len(both) - len(diffs),
            )
        )
    pa_, pb = old["profile"], new["profile"]
    profile = sorted(k for k in set(pa_) | set(pb) if pa_.get(k) != pb.get(k))
    return DatasetDiff(
        old,
        new,
        splits,
        fields_added=added,
        fields_removed=removed,
        fields_changed=changed,
        profile_changed=profile,
        files_differ=_shard_sums(old) != _shard_sums(new),
    )


def check_replacement(existing: Path, staged: Path) -> None:
    """Refuse to replace `existing` by `staged` when both are the same name and version but the
    instances or fields differ: that is a new version and needs a new version number."""
    try:
        old = read_metadata(existing, validate=False)
        new = read_metadata(staged, validate=False)
    except DatasetFormatError:
        return  # not a readable dataset: nothing to protect
    if (old.get("name"), old.get("version")) != (new["name"], new["version"]):
        return
    if _shard_sums(old) == _shard_sums(new):
        return
    diff = diff_datasets(existing, staged)
    if diff.bump < Bump.MINOR:
        return
    n = {k: sum(len(getattr(s, k)) for s in diff.splits) for k in ("added", "removed", "changed")}
    what = ", ".join(f"{v} {k}" for k, v in n.items() if v) or "fields " + ", ".join(
        diff.fields_added + diff.fields_removed + diff.fields_changed
    )
    msg = (
        f"{existing}: {new['name']} {new['version']} already exists with different data "
        f"(instances {what}); give this conversion a new --version (a {diff.bump.label} bump) "
        "instead of --refresh (or replace it on purpose with --overwrite)"
    )
    raise VersionConflictError(msg)
