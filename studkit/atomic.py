"""Outputs that appear whole or not at all: write into a staging folder, then rename."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from studkit.errors import DatasetWriteError


@contextmanager
def staged(path: Path) -> Iterator[Path]:
    """A not-yet-existing path with `path`'s name inside a hidden folder beside it.

    Whatever the block writes there (a file or a folder, e.g. a ROS2 bag) is renamed onto
    `path` when the block succeeds, replacing what was there; on any error it is removed.
    Writing under the final name keeps names inside the output (a ROS2 bag's storage file)
    the same as a direct write would make them.
    """
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmpdir = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent))
    except OSError as err:
        raise DatasetWriteError(f"{path}: cannot write here ({err.strerror or err})") from err
    try:
        target = tmpdir / path.name
        yield target
        if path.is_dir() and not path.is_symlink():
            old = tmpdir / ".replaced"
            path.rename(old)
            target.rename(path)
        else:
            target.replace(path)
    except OSError as err:
        raise DatasetWriteError(f"{path}: cannot write it ({err.strerror or err})") from err
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
