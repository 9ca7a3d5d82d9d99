"""Errors of the simulator: a map that cannot be used, a start pose that cannot be driven from."""

from __future__ import annotations

from studkit.errors import StudkitError


class MapError(StudkitError, ValueError):
    """An ARIA map is malformed (no LINES, a non-numeric coordinate, no walls) or unusable."""

    exit_code = 2


class StartPoseError(MapError):
    """The robot's start pose puts its footprint inside a wall."""
