"""Reading a dataset folder for the checks, a local Path or a :class:`~studkit.store.Location`
read in place, behind one small interface (:class:`_Folder`).

Every file is streamed through sha256 (one listing, then one read per file); a remote shard is
then fetched once more, whole, and read from memory, so a remote check holds one shard at a time.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import pyarrow as pa
import pyarrow.parquet as pq

from studkit.store import Location

DATASET_JSON = "dataset.json"
CHECKSUMS = "checksums.sha256"
HUB_FILES = (".gitattributes",)
"""Files the Hub keeps in every repository (not the dataset's), ignored in an hf:// folder."""


class _Folder(Protocol):
    """What the checks read of a dataset folder, local or behind a Location."""

    def read_text(self, rel: str) -> str:
        """A file's text (OSError or UnicodeDecodeError when missing or unreadable)."""
        ...

    def hash_files(self) -> dict[str, tuple[str, int]]:
        """{relative path: (sha256, bytes)} of every file but the checksum file, sorted."""
        ...

    def parquet(self, rel: str) -> pq.ParquetFile:
        """A shard to read in record batches (OSError or ArrowException when unreadable)."""
        ...


def _sha256(chunks: Iterable[bytes]) -> tuple[str, int]:
    h, size = hashlib.sha256(), 0
    for chunk in chunks:
        h.update(chunk)
        size += len(chunk)
    return h.hexdigest(), size


def _chunks(path: Path) -> Iterator[bytes]:
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            yield chunk


@dataclass(frozen=True)
class _LocalFolder:
    root: Path

    def read_text(self, rel: str) -> str:
        return (self.root / rel).read_text("utf-8")

    def hash_files(self) -> dict[str, tuple[str, int]]:
        out: dict[str, tuple[str, int]] = {}
        for path in sorted(self.root.rglob("*")):
            rel = path.relative_to(self.root).as_posix()
            if path.is_file() and rel != CHECKSUMS:
                out[rel] = _sha256(_chunks(path))
        return out

    def parquet(self, rel: str) -> pq.ParquetFile:
        return pq.ParquetFile(self.root / rel)


@dataclass(frozen=True)
class _RemoteFolder:
    root: Location

    def read_text(self, rel: str) -> str:
        return self.root.child(rel).read_text()

    def hash_files(self) -> dict[str, tuple[str, int]]:
        skip = {CHECKSUMS, *(HUB_FILES if "hf" in self.root.protocols else ())}
        return {
            rel: _sha256(self.root.child(rel).chunks())
            for rel in self.root.files()
            if rel not in skip
        }

    def parquet(self, rel: str) -> pq.ParquetFile:
        return pq.ParquetFile(pa.BufferReader(self.root.child(rel).read_bytes()))
