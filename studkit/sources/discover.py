"""Expand the INPUT arguments of `convert` into recordings, each with a unique name.

A file is a recording when its suffix is known (`READER_BY_SUFFIX`); a folder with a
`metadata.yaml` is one ROS2 recording; any other folder is searched recursively. A recording's
name is its path relative to the INPUT it was found under, without the suffix.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path

from studkit.errors import RecordingError, UsageError


class ReaderKind(enum.StrEnum):
    """Which reader turns a recording into a Stream (`studkit.sources.registry`)."""

    ROSBAG = "rosbag"
    SIMLOG = "simlog"
    STUD_CSV = "stud-csv"
    UCI = "uci"


READER_BY_SUFFIX: dict[str, ReaderKind] = {
    ".bag": ReaderKind.ROSBAG,
    ".db3": ReaderKind.ROSBAG,
    ".mcap": ReaderKind.ROSBAG,
    ".jsonl": ReaderKind.SIMLOG,
    ".csv": ReaderKind.STUD_CSV,
    ".data": ReaderKind.UCI,
}
BAG_SUFFIXES = frozenset(s for s, k in READER_BY_SUFFIX.items() if k is ReaderKind.ROSBAG)


@dataclass(frozen=True)
class RecordingInput:
    """One recording to convert: where it is, what it is called, how to read it."""

    path: Path
    recording: str
    reader: ReaderKind

    @property
    def display(self) -> str:
        return str(self.path)


def _is_ros2_folder(path: Path) -> bool:
    return path.is_dir() and (path / "metadata.yaml").is_file()


def _name(path: Path, root: Path) -> str:
    rel = path.relative_to(root) if path != root else Path(path.name)
    if not rel.parts:
        rel = Path(path.name)
    stem = rel.with_suffix("") if path.is_file() else rel
    return stem.as_posix()


def _walk(folder: Path) -> list[Path]:
    found: list[Path] = []
    for child in sorted(folder.iterdir()):
        if child.name.startswith("."):
            continue
        if _is_ros2_folder(child):
            found.append(child)
        elif child.is_dir():
            found.extend(_walk(child))
        elif child.suffix in READER_BY_SUFFIX:
            found.append(child)
    return found


def _known() -> str:
    return ", ".join(sorted(READER_BY_SUFFIX))


def _kind(path: Path) -> ReaderKind:
    return ReaderKind.ROSBAG if path.is_dir() else READER_BY_SUFFIX[path.suffix]


def discover(inputs: list[Path]) -> list[RecordingInput]:
    """Recordings named by INPUT arguments, sorted by name; names must be unique."""
    out: list[RecordingInput] = []
    for given in inputs:
        if not given.exists():
            raise RecordingError(str(given), "no such file or folder")
        if given.is_file() or _is_ros2_folder(given):
            if given.is_file() and given.suffix not in READER_BY_SUFFIX:
                msg = (
                    f"unknown recording type {given.suffix or '(no suffix)'}; "
                    f"studkit reads {_known()} files and ROS2 bag folders"
                )
                raise RecordingError(str(given), msg)
            out.append(RecordingInput(given, _name(given, given.parent), _kind(given)))
            continue
        found = _walk(given)
        if not found:
            raise RecordingError(
                str(given), f"folder holds no recordings ({_known()} files or ROS2 folders)"
            )
        out.extend(RecordingInput(p, _name(p, given), _kind(p)) for p in found)
    names: dict[str, Path] = {}
    for rec in out:
        if rec.recording in names:
            msg = (
                f"two inputs have the recording name {rec.recording!r}: {names[rec.recording]} and "
                f"{rec.path}; pass them from folders that keep their names apart"
            )
            raise UsageError(msg)
        names[rec.recording] = rec.path
    return sorted(out, key=lambda r: r.recording)
