"""Readers that turn one recording into a :class:`Stream` of scans and commands."""

from studkit.sources.base import Reason, ScanStatus, SourceInfo, Stream, TimeSource
from studkit.sources.discover import RecordingInput, discover
from studkit.sources.rosbag import read_rosbag

__all__ = [
    "Reason",
    "RecordingInput",
    "ScanStatus",
    "SourceInfo",
    "Stream",
    "TimeSource",
    "discover",
    "read_rosbag",
]
