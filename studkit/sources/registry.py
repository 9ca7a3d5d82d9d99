"""Which reader turns each kind of recording into a Stream: one table, one place to add a source."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from studkit.errors import RecordingError, UsageError
from studkit.profiles import Profile
from studkit.sources.base import Stream, TimeSource
from studkit.sources.discover import ReaderKind, RecordingInput
from studkit.sources.rosbag import read_rosbag
from studkit.sources.stud_csv import read_stud_csv
from studkit.sources.uci import read_uci, uci_profile_name

if TYPE_CHECKING:
    from studkit.sim.simlog import SimRecording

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


def _stud_csv(rec: RecordingInput, profile: Profile, _time: TimeSource, _progress: bool) -> Stream:
    return read_stud_csv(rec.path, profile, recording=rec.recording, display=rec.display)


def _uci(rec: RecordingInput, profile: Profile, _time: TimeSource, _progress: bool) -> Stream:
    return read_uci(rec.path, profile, recording=rec.recording, display=rec.display)


def _read_simlog(rec: RecordingInput, profile: Profile) -> SimRecording:
    from studkit.sim.simlog import read_simlog  # the simulator is imported only when needed

    return read_simlog(rec.path, profile, recording=rec.recording, display=rec.display)


def _simlog(rec: RecordingInput, profile: Profile, _time: TimeSource, _progress: bool) -> Stream:
    return _read_simlog(rec, profile).stream


def _simlog_profile(rec: RecordingInput) -> str:
    from studkit.sim.simlog import read_simlog_header

    return read_simlog_header(rec.path, display=rec.display)[1].name


READERS: dict[ReaderKind, ReadFn] = {
    ReaderKind.ROSBAG: _rosbag,
    ReaderKind.STUD_CSV: _stud_csv,
    ReaderKind.UCI: _uci,
    ReaderKind.SIMLOG: _simlog,
}

DEFAULT_PROFILE = "p3dx"
PROFILE_CHOOSERS: dict[ReaderKind, Callable[[RecordingInput], str]] = {
    ReaderKind.UCI: lambda rec: uci_profile_name(rec.path, rec.display),
    ReaderKind.SIMLOG: _simlog_profile,
}
"""Kinds whose built-in profile depends on the file (UCI: by its column count)."""


def default_profile(recordings: Sequence[RecordingInput]) -> str:
    """The built-in profile the recordings need when none is given; one for all of them.

    UCI files pick scitos-g5-24, -4 or -2 by their column count; everything else p3dx. Inputs
    that need different profiles are refused: convert them separately.
    """
    chosen: dict[str, RecordingInput] = {}
    for rec in recordings:
        chooser = PROFILE_CHOOSERS.get(rec.reader)
        chosen.setdefault(chooser(rec) if chooser else DEFAULT_PROFILE, rec)
    if len(chosen) > 1:
        detail = ", ".join(f"{r.display} needs {name}" for name, r in chosen.items())
        msg = f"the inputs need different profiles ({detail}); convert them separately"
        raise UsageError(msg)
    return next(iter(chosen), DEFAULT_PROFILE)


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
