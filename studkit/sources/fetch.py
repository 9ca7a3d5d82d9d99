"""A local copy of a recording that lives behind a URL, for as long as it is being read.

The readers (rosbags, the CSV and simlog parsers) read local files, so a recording from
`s3://...` (any URL but file://, which is read in place) is copied with fsspec into a fresh
temporary folder under its own base name — a ROS2 folder with every file below it, at the same
relative paths, so its sha256 is that of the original — read, and the folder removed. This runs
where the recording is converted: in the worker process or on the Ray node, so recordings
download in parallel.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path, PurePosixPath

from studkit.errors import RecordingError, StudkitError
from studkit.sources.discover import RecordingInput
from studkit.store import locate, storage_errors

__all__ = ["local_copy"]


@contextmanager
def local_copy(rec: RecordingInput) -> Iterator[RecordingInput]:
    """`rec` itself for a local recording; for a URL one, the same recording (same name, same
    url, so messages and dataset.json name the URL) with `path` a local copy, removed on exit."""
    if rec.url is None:
        yield rec
        return
    local = locate(rec.url).local_path
    if local is not None:  # file://: read in place, nothing to copy
        if not local.exists():
            raise RecordingError(rec.url, "no such file or folder (was it removed?)")
        yield replace(rec, path=local)
        return
    tmp = Path(tempfile.mkdtemp(prefix="studkit-fetch-"))
    try:
        yield replace(rec, path=_fetch(rec.url, tmp))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _fetch(url: str, into: Path) -> Path:
    """Copy the file or folder at `url` to `into / its base name`; that local path."""
    loc = locate(url)
    dest = into / (PurePosixPath(loc.path).name or "recording")
    try:
        with storage_errors(url):
            fs = loc.fs
            fs.invalidate_cache(loc.path)
            if fs.isfile(loc.path):
                fs.get_file(loc.path, str(dest))
                return dest
            files = loc.files()
            if not files:
                raise RecordingError(url, "no such file or folder (was it removed?)")
            targets = [dest / rel for rel in files]
            for target in targets:
                target.parent.mkdir(parents=True, exist_ok=True)
            fs.get([f"{loc.path}/{rel}" for rel in files], [str(t) for t in targets])
            return dest
    except FileNotFoundError as err:
        raise RecordingError(url, "no such file or folder (was it removed?)") from err
    except OSError as err:
        if isinstance(err, StudkitError):  # StorageError: the store itself failed, not the file
            raise
        msg = f"cannot copy it to a local folder ({err.strerror or err})"
        raise RecordingError(url, msg) from err
