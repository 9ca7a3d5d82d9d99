"""One Parquet shard as a reader opens it: memory-mapped from a local folder, or behind an fsspec
Location, where only what is needed crosses the network.

A remote shard is read in one of two ways (docs/remote.md, "What is read when"):

- **in parts** (:meth:`ShardFile.footer`, :meth:`ShardFile.ranged`): the footer (one ranged read
  of its last 64 KiB, as pyarrow does), then each needed row group's column chunks, one ranged
  read each. The footer's row count and column types are checked against dataset.json by the
  caller; the bytes are not hashed, since a hash needs all of them.
- **whole** (:meth:`ShardFile.whole`): one request for the whole object, hashed and compared with
  its line of checksums.sha256 before a byte of it is parsed (from memory). A mismatch is a
  :class:`~studkit.errors.ChecksumError` naming the shard's URL.

A shard no larger than the footer read is always read whole: the footer read would fetch all of
it anyway.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.errors import ChecksumError, DatasetFormatError
from studkit.format.layout import CHECKSUMS
from studkit.store import Location, shown, storage_errors

__all__ = ["FOOTER_READ", "ShardFile", "numpy_values"]

FOOTER_READ = 64 << 10
"""pyarrow's first read of a Parquet footer (the file's last 64 KiB)."""


@dataclass
class ShardFile:
    """A shard's place (a local Path or a remote Location) and what dataset.json says of it."""

    where: Path | Location
    rows: int
    size: int
    """Bytes, from dataset.json (the remote reads use it instead of asking the store)."""
    sha256: str | None = None
    """The shard's digest in checksums.sha256: remote shards are checked against it."""
    _metadata: pq.FileMetaData | None = field(default=None, repr=False)

    @property
    def url(self) -> str:
        """The shard's path or URL, for messages."""
        return shown(self.where)

    @property
    def remote(self) -> bool:
        return isinstance(self.where, Location)

    @property
    def small(self) -> bool:
        """At most the footer read: reading it in parts would fetch it whole anyway."""
        return self.size <= FOOTER_READ

    def fresh(self) -> ShardFile:
        """The same shard with nothing cached (for another process)."""
        return ShardFile(self.where, self.rows, self.size, self.sha256)

    # -- local

    def local(self) -> pq.ParquetFile:
        """The local shard, memory-mapped."""
        assert isinstance(self.where, Path)
        if not self.where.is_file():
            msg = f"{self.where}: shard listed in dataset.json is missing"
            raise DatasetFormatError(msg)
        return self._parse(lambda: pq.ParquetFile(self.where, memory_map=True))

    # -- remote

    def footer(self) -> pq.FileMetaData:
        """The remote shard's footer (ranged reads, kept for later reads of its row groups)."""
        if self._metadata is None:
            with self._handle() as fh:
                self._metadata = self._parse(lambda: pq.ParquetFile(fh)).metadata
        return self._metadata

    @contextmanager
    def ranged(self) -> Iterator[pq.ParquetFile]:
        """The remote shard as a ParquetFile whose reads are ranged requests (footer cached)."""
        metadata = self.footer()
        with self._handle() as fh:
            yield self._parse(lambda: pq.ParquetFile(fh, metadata=metadata))

    def whole(self) -> pq.ParquetFile:
        """The remote shard fetched in one request, checked against checksums.sha256, parsed
        from memory."""
        assert isinstance(self.where, Location)
        try:
            data = self.where.read_bytes()
        except FileNotFoundError as err:
            raise self._missing() from err
        digest = hashlib.sha256(data).hexdigest()
        if self.sha256 is not None and digest != self.sha256:
            msg = (
                f"{self.url}: sha256 {digest[:16]}... does not match {CHECKSUMS} "
                f"({self.sha256[:16]}...); the shard changed after it was written: "
                "convert or publish the dataset again, or tell its publisher"
            )
            raise ChecksumError(msg)
        pf = self._parse(lambda: pq.ParquetFile(pa.BufferReader(data)))
        self._metadata = pf.metadata
        return pf

    @contextmanager
    def _handle(self) -> Iterator[Any]:
        """An open file on the store: no read-ahead, so each read is one ranged request."""
        assert isinstance(self.where, Location)
        try:
            fh = self.where.open("rb", cache_type="none", size=self.size)
        except FileNotFoundError as err:
            raise self._missing() from err
        try:
            with storage_errors(self.url):
                yield fh
        finally:
            fh.close()

    def _missing(self) -> DatasetFormatError:
        return DatasetFormatError(f"{self.url}: shard listed in dataset.json is missing")

    def _parse(self, open_file: Callable[[], pq.ParquetFile]) -> pq.ParquetFile:
        try:
            pf = open_file()
        except (pa.ArrowException, OSError) as err:
            if isinstance(err, FileNotFoundError):
                raise self._missing() from err
            msg = f"{self.url}: not a readable Parquet file ({err}); the shard is damaged"
            raise DatasetFormatError(msg) from err
        return pf


def numpy_values(
    column: pa.ChunkedArray | pa.Array, depth: int, path: str, name: str
) -> npt.NDArray[Any]:
    """The flat values under `depth` levels of fixed-size lists, zero-copy where Arrow allows."""
    if isinstance(column, pa.ChunkedArray):
        arr = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
    else:
        arr = column
    if arr.null_count:
        msg = f"{path}: column {name!r} has {arr.null_count} null rows; the shard is damaged"
        raise DatasetFormatError(msg)
    for _ in range(depth):
        arr = arr.flatten()
    if arr.null_count:
        msg = f"{path}: column {name!r} has null values; the shard is damaged"
        raise DatasetFormatError(msg)
    return np.asarray(arr.to_numpy(zero_copy_only=False))
