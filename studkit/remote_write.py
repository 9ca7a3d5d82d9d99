"""Publish a finished dataset folder to an object store (`convert -o s3://...`), all or nothing.

Object stores have no rename, so the local protocol (stage beside the target, rename into place)
becomes, for a dataset already built in a local temporary folder:

1. check the target prefix: a dataset there is replaced only with --overwrite / --refresh
   (:class:`OutputExistsError`); objects there without a dataset.json are somebody else's
   (:class:`StorageError`), so nothing is written;
2. upload every file but dataset.json under a staging prefix beside the target,
   `<parent>/.<name>.partial-<uuid>/`;
3. when replacing, delete the target's old dataset.json first, so that readers see no dataset
   (rather than an old dataset.json over new shards) until step 7;
4. copy the staged files into the target (server-side copies);
5. delete the files of the old version that the new one does not have;
6. list the target and check that every new file is there with its size;
7. write dataset.json, last: from here on readers see the new version;
8. delete the staging prefix.

Any failure removes the staging prefix (best effort) and never writes dataset.json, so the target
holds a whole dataset or none (readers treat a prefix without dataset.json as absent). A failure
after step 3 has already taken the old version away, so the target's files are removed too,
leaving an empty prefix. A process killed during 2 leaves only its staging prefix behind (nothing
reads it); killed during 3 to 7 it leaves the target with studkit's files but no dataset.json,
which the next `convert --overwrite` to it replaces (without --overwrite it is refused).
"""

from __future__ import annotations

import json
import re
import tempfile
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from studkit.constants import SPLITS
from studkit.diff import check_replacement
from studkit.errors import OutputExistsError, StorageError, VersionConflictError
from studkit.format.layout import DATASET_JSON
from studkit.store import Location, storage_errors

__all__ = ["check_remote_replacement", "check_target", "publish_remote", "staging_prefix"]

STAGING_MARK = ".partial-"
_LAYOUT = re.compile(
    r"(checksums\.sha256|README\.md|report\.json|data/(train|validation|test)-\d{5}-of-\d{5}\.parquet)"
)
"""The files of a studkit dataset but dataset.json: what an interrupted publish leaves."""


def staging_prefix(target: Location) -> Location:
    """A fresh staging prefix beside the target: `<parent>/.<name>.partial-<uuid>`."""
    return target.sibling(f".{target.name}{STAGING_MARK}{uuid.uuid4().hex}")


def _listing(target: Location) -> dict[str, int]:
    """{relative path: bytes} under the target as the store holds it now."""
    target.forget()
    try:
        return target.sizes()  # a missing bucket is a StorageError from storage_errors
    except FileNotFoundError:
        return {}


def check_target(target: Location, *, replace: bool) -> dict[str, int]:
    """The target's files now; refused if a dataset is there and `replace` is off, or if
    objects are there that are not a studkit dataset."""
    files = _listing(target)
    if DATASET_JSON in files:
        if not replace:
            raise OutputExistsError.at(target.url)
    elif files and all(_LAYOUT.fullmatch(rel) for rel in files):
        if not replace:
            msg = (
                f"{target.url}: holds an unfinished studkit dataset ({len(files)} files, no "
                f"{DATASET_JSON}: an interrupted conversion?); pass --overwrite to replace it"
            )
            raise OutputExistsError(msg)
    elif files:
        msg = (
            f"{target.url}: holds {len(files)} objects but no {DATASET_JSON}: not a studkit "
            "dataset; choose an empty prefix"
        )
        raise StorageError(msg)
    return files


def _local_files(stage: Path) -> dict[str, Path]:
    """{relative path: local file} of the finished dataset folder, sorted."""
    return {p.relative_to(stage).as_posix(): p for p in sorted(stage.rglob("*")) if p.is_file()}


def _remove(where: Location) -> None:
    """Delete everything under a prefix; errors are ignored (best effort)."""
    try:
        where.forget()
        if where.fs.exists(where.path):
            where.fs.rm(where.path, recursive=True)
    except Exception:  # cleanup must not hide the error that caused it
        pass


def publish_remote(stage: Path, target: Location, *, replace: bool) -> None:
    """Publish the dataset folder `stage` at `target` by the protocol of the module docstring."""
    old = check_target(target, replace=replace)
    files = _local_files(stage)
    if DATASET_JSON not in files:
        msg = f"{stage}: no {DATASET_JSON} to publish"
        raise StorageError(msg)
    body = [rel for rel in files if rel != DATASET_JSON]
    staging = staging_prefix(target)
    fs = target.fs
    touched = False
    try:
        with storage_errors(target.url):
            fs.put([str(files[r]) for r in body], [staging.child(r).path for r in body])
            if DATASET_JSON in old:
                fs.rm_file(target.child(DATASET_JSON).path)
            touched = True  # from here on the target no longer holds its old version whole
            fs.copy([staging.child(r).path for r in body], [target.child(r).path for r in body])
            stale = sorted(set(old) - set(files))
            if stale:
                fs.rm([target.child(r).path for r in stale])
            _check_copied(target, {r: files[r].stat().st_size for r in body})
            fs.put_file(str(files[DATASET_JSON]), target.child(DATASET_JSON).path)
    except BaseException:
        _remove(staging)
        if touched:
            _remove(target)
        raise
    _remove(staging)
    target.forget()


def _check_copied(target: Location, want: dict[str, int]) -> None:
    """Every file of the new version is under the target with its size (before dataset.json)."""
    have = _listing(target)
    wrong = [r for r, size in want.items() if have.get(r) != size]
    if wrong:
        msg = (
            f"{target.url}: after copying, {wrong[0]} is missing or has another size"
            f"{f' (and {len(wrong) - 1} more)' if len(wrong) > 1 else ''}; "
            "nothing was published (no dataset.json written)"
        )
        raise StorageError(msg)


# --------------------------------------------------------------------------- --refresh


def _shard_sums(meta: dict[str, Any]) -> list[tuple[str, str]]:
    return [
        (str(s["path"]), str(s["sha256"]))
        for sp in SPLITS
        for s in meta.get("splits", {}).get(sp, {}).get("shards", [])
    ]


@contextmanager
def _mirror(target: Location, meta: dict[str, Any], raw: bytes) -> Iterator[Path]:
    """A local copy of the old version's dataset.json and shards (what the diff reads)."""
    with tempfile.TemporaryDirectory(prefix="studkit-refresh-") as tmp:
        root = Path(tmp) / target.name
        (root / "data").mkdir(parents=True)
        (root / DATASET_JSON).write_bytes(raw)
        rels = [rel for rel, _ in _shard_sums(meta)]
        if rels:
            with storage_errors(target.url):
                target.fs.get([target.child(r).path for r in rels], [str(root / r) for r in rels])
        yield root


def check_remote_replacement(target: Location, stage: Path) -> None:
    """`--refresh` against a remote target: refuse to replace it when the instances or fields
    differ (:func:`studkit.diff.check_replacement`). Only the old dataset.json is read when the
    shards are the same; otherwise the old shards are downloaded into a temporary folder."""
    try:
        raw = target.child(DATASET_JSON).read_bytes()
    except FileNotFoundError:
        return
    try:
        old = json.loads(raw)
        new = json.loads((stage / DATASET_JSON).read_bytes())
    except ValueError:
        return  # not a readable dataset: nothing to protect
    if not isinstance(old, dict) or (old.get("name"), old.get("version")) != (
        new.get("name"),
        new.get("version"),
    ):
        return
    if _shard_sums(old) == _shard_sums(new):
        return
    with _mirror(target, old, raw) as mirror:
        try:
            check_replacement(mirror, stage)
        except VersionConflictError as err:
            raise VersionConflictError(str(err).replace(str(mirror), target.url)) from err
