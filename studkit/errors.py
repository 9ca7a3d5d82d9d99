"""One root error and one per stage. The CLI turns each into one line and an exit code.

Each error also subclasses the builtin it resembles, so callers may catch either.
"""

from __future__ import annotations


def first_line(err: BaseException) -> str:
    """The first non-blank line of an exception's text (its class name if it has none): what a
    one-line error quotes of a library's multi-line message."""
    lines = [ln.strip() for ln in str(err).strip().splitlines() if ln.strip()]
    return lines[0] if lines else type(err).__name__


class StudkitError(Exception):
    """Root of every error studkit raises on purpose."""

    exit_code = 1


class ProfileError(StudkitError, ValueError):
    """A robot profile is missing, malformed or invalid against its schema."""

    exit_code = 2


class RecordingError(StudkitError, ValueError):
    """A recording cannot be used: not a bag, truncated, a topic missing, time going backwards."""

    exit_code = 2

    def __init__(self, path: str, message: str) -> None:
        super().__init__(f"{path}: {message}")
        self.path = path
        self.reason = message

    def __reduce__(self) -> tuple[type[RecordingError], tuple[str, str]]:
        # Travel between processes (`--jobs N`) with both arguments.
        return (type(self), (self.path, self.reason))


class DatasetFormatError(StudkitError, ValueError):
    """A dataset on disk breaks the format (unknown version, bad metadata, missing file)."""

    exit_code = 2


class DatasetNotFoundError(StudkitError, FileNotFoundError):
    """No dataset under the given folder or name."""

    exit_code = 2


class DatasetWriteError(StudkitError, OSError):
    """The dataset could not be written (permissions, disk full)."""

    exit_code = 1


class OutputExistsError(StudkitError, FileExistsError):
    """The target dataset version exists and `--overwrite` was not given."""

    exit_code = 2

    @classmethod
    def at(cls, where: str) -> OutputExistsError:
        """The error for a dataset already at `where` (a folder or a URL)."""
        return cls(
            f"{where}: dataset exists; pass --overwrite to replace it or choose another --version"
        )


class MissingDependencyError(StudkitError, ImportError):
    """An optional dependency (an extra) is needed and not installed."""

    exit_code = 2


class UsageError(StudkitError, ValueError):
    """Options that contradict each other or are out of range."""

    exit_code = 2


class VersionConflictError(StudkitError, FileExistsError):
    """A dataset name and version already exists with other content; the version must change."""

    exit_code = 2


class HubError(StudkitError, OSError):
    """The Hub cannot be reached, refuses the token or has no such repository or revision."""

    exit_code = 2


class PublishError(StudkitError, ValueError):
    """A dataset cannot be published as asked (invalid, bad repo id, tag exists, mismatch)."""

    exit_code = 2


class ChecksumError(StudkitError, ValueError):
    """A downloaded file does not match the dataset's checksums.sha256."""

    exit_code = 2


class StorageError(StudkitError, OSError):
    """An object store or URL cannot be used: unreachable, no credentials, not a dataset."""

    exit_code = 2


class ExecutorError(StudkitError, RuntimeError):
    """The chosen executor (a Ray cluster) cannot be reached or started."""

    exit_code = 2
