"""Expand the INPUT arguments of `convert` into recordings, each with a unique name.

A file is a recording when its suffix is known (`READER_BY_SUFFIX`); a folder with a
`metadata.yaml` is one ROS2 recording; any other folder is searched recursively. A recording's
name is its path relative to the INPUT it was found under, without the suffix.

An INPUT may also be an fsspec URL (`s3://bucket/bags/`, `file:///data/x.bag`) of a file or a
folder; a folder is listed recursively by the same rules. Such a recording keeps its URL
(`RecordingInput.url`); it is read from a local copy that `studkit.sources.fetch.local_copy`
makes where it is converted.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from studkit.errors import RecordingError, UsageError
from studkit.store import is_url, locate, storage_errors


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
    """One recording to convert: where it is, what it is called, how to read it.

    A recording found behind a URL has `url` set (what messages and dataset.json name) and
    `path` is its path inside that URL's filesystem, not a local file; read it through
    `studkit.sources.fetch.local_copy`, which gives a copy with a local `path` and the same url.
    """

    path: Path
    recording: str
    reader: ReaderKind
    url: str | None = None

    @property
    def display(self) -> str:
        return self.url if self.url is not None else str(self.path)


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


def _unknown_type(suffix: str) -> str:
    return (
        f"unknown recording type {suffix or '(no suffix)'}; "
        f"studkit reads {_known()} files and ROS2 bag folders"
    )


def _walk_listing(files: Sequence[str]) -> list[tuple[str, bool]]:
    """(relative path, is a ROS2 folder) of the recordings in a folder listing (/-separated
    file paths relative to it), by the rules of `_walk`: dot names skipped at every level, a
    folder with a metadata.yaml is one recording, other files count by their suffix."""
    parts = [tuple(f.split("/")) for f in files if f and not f.endswith("/")]
    visible = [p for p in parts if not any(c.startswith(".") for c in p)]
    ros2 = {p[:-1] for p in visible if len(p) > 1 and p[-1] == "metadata.yaml"}
    found: dict[str, bool] = {}
    for p in visible:
        folder = next((p[:i] for i in range(1, len(p)) if p[:i] in ros2), None)
        if folder is not None:
            found["/".join(folder)] = True
        elif PurePosixPath(p[-1]).suffix in READER_BY_SUFFIX:
            found["/".join(p)] = False
    return sorted(found.items())


def _discover_url(url: str) -> list[RecordingInput]:
    """The recordings behind one URL: a file, a ROS2 folder, or a folder searched recursively."""
    loc = locate(url)
    with storage_errors(url):
        loc.fs.invalidate_cache()
        if not loc.exists():
            raise RecordingError(loc.url, "no such file or folder; check the URL")
        if loc.is_file():
            file = PurePosixPath(loc.path)
            if file.suffix not in READER_BY_SUFFIX:
                raise RecordingError(loc.url, _unknown_type(file.suffix))
            reader = READER_BY_SUFFIX[file.suffix]
            return [RecordingInput(Path(loc.path), file.stem, reader, url=loc.url)]
        files = loc.files()
    if "metadata.yaml" in files:
        name = PurePosixPath(loc.path).name
        return [RecordingInput(Path(loc.path), name, ReaderKind.ROSBAG, url=loc.url)]
    found = _walk_listing(files)
    if not found:
        raise RecordingError(
            loc.url, f"folder holds no recordings ({_known()} files or ROS2 folders)"
        )
    out = []
    for rel, folder in found:
        child = loc.child(rel)
        reader = ReaderKind.ROSBAG if folder else READER_BY_SUFFIX[PurePosixPath(rel).suffix]
        name = rel if folder else PurePosixPath(rel).with_suffix("").as_posix()
        out.append(RecordingInput(Path(child.path), name, reader, url=child.url))
    return out


def discover(inputs: Sequence[Path | str]) -> list[RecordingInput]:
    """Recordings named by INPUT arguments (paths or fsspec URLs), sorted by name; names must
    be unique."""
    out: list[RecordingInput] = []
    for item in inputs:
        if is_url(item):
            out.extend(_discover_url(str(item)))
            continue
        given = Path(item)
        if not given.exists():
            raise RecordingError(str(given), "no such file or folder; check the path")
        if given.is_file() or _is_ros2_folder(given):
            if given.is_file() and given.suffix not in READER_BY_SUFFIX:
                raise RecordingError(str(given), _unknown_type(given.suffix))
            out.append(RecordingInput(given, _name(given, given.parent), _kind(given)))
            continue
        found = _walk(given)
        if not found:
            raise RecordingError(
                str(given), f"folder holds no recordings ({_known()} files or ROS2 folders)"
            )
        out.extend(RecordingInput(p, _name(p, given), _kind(p)) for p in found)
    names: dict[str, str] = {}
    for rec in out:
        if rec.recording in names:
            msg = (
                f"two inputs have the recording name {rec.recording!r}: {names[rec.recording]} and "
                f"{rec.display}; pass them from folders that keep their names apart"
            )
            raise UsageError(msg)
        names[rec.recording] = rec.display
    return sorted(out, key=lambda r: r.recording)
