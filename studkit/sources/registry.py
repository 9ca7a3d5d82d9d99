"""Which reader turns each kind of recording into a Stream: one table, one place to add a source."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from studkit.errors import RecordingError
from studkit.profiles import Profile
from studkit.sources.base import Stream, TimeSource
from studkit.sources.discover import ReaderKind, RecordingInput
from studkit.sources.rosbag import read_rosbag

ReadFn = Callable[[RecordingInput, Profile, TimeSource, bool], Stream]


def _rosbag(
    rec: RecordingInput, profile: Profile, time_source: TimeSource, progress: bool
) -> Stream:
    return read_rosbag(
        rec.path,
        profile,
        recording=rec.recording,
        time_source=time_source,
        display=rec.display,
        progress=progress,
    )


READERS: dict[ReaderKind, ReadFn] = {ReaderKind.ROSBAG: _rosbag}


def read_recording(
    rec: RecordingInput,
    profile: Profile,
    *,
    time_source: TimeSource = TimeSource.HEADER,
    progress: bool = False,
) -> Stream:
    """Read one recording with the reader its kind needs."""
    reader = READERS.get(rec.reader)
    if reader is None:
        raise RecordingError(str(Path(rec.display)), f"no reader for {rec.reader} recordings")
    return reader(rec, profile, time_source, progress)
