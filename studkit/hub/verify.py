"""Files as checksums.sha256 lists them, compared with a local folder or a remote revision."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studkit.format.checksums import read_checksums
from studkit.format.layout import CHECKSUMS, Layout
from studkit.sources.hashing import sha256_file


@dataclass(frozen=True)
class Expected:
    """One file's size, sha256 and git blob id (what the Hub reports for a non-LFS file)."""

    size: int
    sha256: str
    git_oid: str


def git_blob_oid(path: Path) -> str:
    data = path.read_bytes()
    return hashlib.sha1(b"blob %d\0" % len(data) + data, usedforsecurity=False).hexdigest()


def expected_files(root: Path) -> dict[str, Expected]:
    """Every file to publish: those in checksums.sha256 and the checksum file itself."""
    layout = Layout(root)
    listed = read_checksums(layout.checksums)
    listed[CHECKSUMS] = sha256_file(layout.checksums)
    return {
        rel: Expected((root / rel).stat().st_size, digest, git_blob_oid(root / rel))
        for rel, digest in listed.items()
        if (root / rel).is_file()
    }


def remote_mismatches(
    client: Any, repo_id: str, revision: str, files: dict[str, Expected]
) -> list[str]:
    """'path: why' for every expected file that is missing or differs at the remote revision.

    LFS files are compared by their sha256 and size as the Hub lists them; other files by size
    and git blob id (the sha1 of the same bytes).
    """
    remote = {
        f.path: f
        for f in client.list_repo_tree(
            repo_id, recursive=True, expand=True, revision=revision, repo_type="dataset"
        )
        if hasattr(f, "size") and hasattr(f, "blob_id")
    }
    bad = []
    for path, want in sorted(files.items()):
        got = remote.get(path)
        if got is None:
            bad.append(f"{path}: missing")
        elif got.size != want.size:
            bad.append(f"{path}: {got.size} bytes, expected {want.size}")
        elif got.lfs is not None and got.lfs.sha256 != want.sha256:
            bad.append(f"{path}: sha256 {got.lfs.sha256[:12]}, expected {want.sha256[:12]}")
        elif got.lfs is None and got.blob_id != want.git_oid:
            bad.append(f"{path}: git blob {got.blob_id[:12]}, expected {want.git_oid[:12]}")
    extra = sorted(p for p in set(remote) - set(files) if p != ".gitattributes")
    bad += [f"{p}: not part of this version" for p in extra]
    return bad


def local_mismatches(root: Path) -> list[str]:
    """'path: why' for every file of checksums.sha256 that is missing or differs under root."""
    layout = Layout(root)
    if not layout.checksums.is_file():
        return [f"{CHECKSUMS}: missing"]
    try:
        listed = read_checksums(layout.checksums)
    except ValueError as err:
        return [str(err)]
    bad = []
    for rel, digest in sorted(listed.items()):
        path = root / rel
        if not path.is_file():
            bad.append(f"{rel}: missing")
        elif sha256_file(path) != digest:
            bad.append(f"{rel}: sha256 differs from {CHECKSUMS}")
    return bad
