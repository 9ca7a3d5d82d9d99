"""`studkit validate BAG...`: what each recording would give, without writing anything.

Each recording is read, synchronised and cut by :func:`~studkit.recording.convert_recording`,
as `studkit convert` does, and reported as its report.json entry (scans read, accepted and
rejected per reason, sync-bias distribution, segments, instances). Printing them and the exit
code are the command's (`studkit.cli.validate`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from studkit.profiles import Profile
from studkit.recording import SampleOptions, convert_recording
from studkit.sources.discover import discover
from studkit.sources.fetch import local_copy


def validate_recordings(
    inputs: Sequence[Path | str], profile: Profile, options: SampleOptions
) -> list[dict[str, Any]]:
    """The report.json entry of each recording the inputs (paths or URLs) name, in discovery
    order; a recording behind a URL is fetched to a temporary folder first, as for convert."""
    entries: list[dict[str, Any]] = []
    for rec in discover(list(inputs)):
        with local_copy(rec) as local:
            result = convert_recording(local, profile, options)
        entries.append(result.report(options.tolerance))
    return entries
