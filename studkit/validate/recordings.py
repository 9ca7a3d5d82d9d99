"""`studkit validate BAG...`: what each recording would give, without writing anything.

Each recording is read, synchronised and cut by :func:`~studkit.recording.convert_recording`,
as `studkit convert` does, and reported as its report.json entry (scans read, accepted and
rejected per reason, sync-bias distribution, segments, instances). Printing them and the exit
code are the command's (`studkit.cli.validate`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from studkit.profiles import Profile
from studkit.recording import SampleOptions, convert_recording
from studkit.sources.discover import discover


def validate_recordings(
    inputs: list[Path], profile: Profile, options: SampleOptions
) -> list[dict[str, Any]]:
    """The report.json entry of each recording the inputs name, in discovery order."""
    entries: list[dict[str, Any]] = []
    for rec in discover(inputs):
        result = convert_recording(rec, profile, options)
        entries.append(result.report(options.tolerance))
    return entries
