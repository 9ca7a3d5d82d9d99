"""Fetch a dataset version from the Hub into the Hugging Face cache and verify it before use.

`snapshot_download` fills the usual cache (`$HF_HUB_CACHE`); every file is then checked against
the dataset's checksums.sha256. A snapshot that fails is removed from the cache (its links and
the blobs they point to), so it is never used; one that passes is marked, so later loads of the
same commit skip the hashing.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from studkit.constants import hub_endpoint, hub_token
from studkit.errors import ChecksumError
from studkit.hub.client import hf, hub_errors, parse_repo_id
from studkit.hub.verify import local_mismatches

MARKER = ".studkit-verified"


def _marker(snapshot: Path) -> Path:
    """Beside the snapshots, named by commit: the snapshot folder itself stays untouched."""
    return snapshot.parent.parent / MARKER / snapshot.name


def _discard(snapshot: Path) -> None:
    for link in snapshot.rglob("*"):
        if link.is_symlink():
            target = Path(os.path.realpath(link))
            target.unlink(missing_ok=True)
    shutil.rmtree(snapshot, ignore_errors=True)


def fetch(
    repo_id: str,
    revision: str | None = None,
    *,
    endpoint: str | None = None,
    cache_dir: Path | None = None,
    token: str | None = None,
) -> Path:
    """Download `repo_id` at `revision` (a tag like v1.0.0, a branch or a commit); the folder."""
    rid = parse_repo_id(repo_id)
    url = (endpoint or hub_endpoint()).rstrip("/")
    with hub_errors(rid, url, revision):
        path = Path(
            hf().snapshot_download(
                rid,
                repo_type="dataset",
                revision=revision,
                endpoint=url,
                cache_dir=cache_dir,
                token=token or hub_token(),
                ignore_patterns=[".gitattributes"],
            )
        )
    marker = _marker(path)
    if marker.is_file():
        return path
    bad = local_mismatches(path)
    if bad:
        _discard(path)
        where = f"{rid}@{revision or 'main'}"
        msg = (
            f"{where}: the download does not match its checksums.sha256 ({bad[0]}"
            f"{f' and {len(bad) - 1} more' if len(bad) > 1 else ''}); the cached copy was "
            "removed and not used: download again, or tell the publisher"
        )
        raise ChecksumError(msg)
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text("ok\n", "utf-8")
    return path
