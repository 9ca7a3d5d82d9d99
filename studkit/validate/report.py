"""What a validation produces: findings (check, severity, file, message), the summary, the report,
and the collector every check writes to.

Per-instance findings go through the collector's cap (`MAX_PER_CHECK` per check and file, the
rest counted in one '... more' line), so a badly broken shard gives a readable report.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from studkit.store import Location, shown

Bools = npt.NDArray[np.bool_]

MAX_PER_CHECK = 20
"""Per-instance findings shown per check and file; the rest are counted in one '... more' line."""


class Check(enum.StrEnum):
    METADATA = "metadata"
    LAYOUT = "layout"
    CHECKSUM = "checksum"
    SHARDS = "shards"
    SCHEMA = "schema"
    ROWS = "rows"
    TIMESTAMPS = "timestamps"
    SYNC_BIAS = "sync_bias"
    RANGES = "ranges"
    LABELS = "labels"
    IDS = "ids"
    DOMAIN = "domain"
    LEAKAGE = "leakage"
    CONSISTENCY = "consistency"
    COUNTS = "counts"
    STATISTICS = "statistics"


class Severity(enum.StrEnum):
    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True)
class Finding:
    """One problem: which check, how bad, the file (relative to the dataset folder), one line."""

    check: Check
    severity: Severity
    file: str
    message: str

    def __str__(self) -> str:
        return f"{self.severity}: [{self.check}] {self.file}: {self.message}"

    def to_dict(self) -> dict[str, str]:
        return {
            "check": self.check.value,
            "severity": self.severity.value,
            "file": self.file,
            "message": self.message,
        }


@dataclass(frozen=True)
class Summary:
    """What was looked at: rows per split, shards whose content was read, bytes hashed."""

    instances_per_split: dict[str, int]
    shards_checked: int
    bytes_hashed: int
    shared_samples: int
    """Raw samples found in more than one split (a warning for split method 'random')."""


@dataclass(frozen=True)
class ValidationReport:
    root: Path | Location
    findings: tuple[Finding, ...]
    summary: Summary

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity is Severity.ERROR]

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.severity is Severity.WARNING]

    @property
    def ok(self) -> bool:
        return not self.errors

    def summary_line(self) -> str:
        """One line: instances per split, shards, bytes hashed, errors and warnings."""
        per = self.summary.instances_per_split
        splits = ", ".join(f"{k} {v}" for k, v in per.items())
        return (
            f"{sum(per.values())} instances ({splits}), {self.summary.shards_checked} shards, "
            f"{self.summary.bytes_hashed:,} bytes hashed; {len(self.errors)} errors, "
            f"{len(self.warnings)} warnings"
        )

    def to_dict(self) -> dict[str, Any]:
        """The report as JSON-ready data, for `studkit validate --json`."""
        return {
            "root": shown(self.root),
            "ok": self.ok,
            "summary": asdict(self.summary),
            "findings": [f.to_dict() for f in self.findings],
        }


class _Collector:
    """Findings in order; per-instance ones capped per (check, file)."""

    def __init__(self) -> None:
        self.findings: list[Finding] = []
        self._shown: dict[tuple[Check, str], int] = {}
        self._more: dict[tuple[Check, str], int] = {}

    def add(self, check: Check, file: str, msg: str, sev: Severity = Severity.ERROR) -> None:
        self.findings.append(Finding(check, sev, file, msg))

    def rows(self, check: Check, file: str, bad: Bools, describe: Callable[[int], str]) -> None:
        """One error per flagged row, at most MAX_PER_CHECK per check and file."""
        where = np.flatnonzero(bad)
        key = (check, file)
        room = max(0, MAX_PER_CHECK - self._shown.get(key, 0))
        for i in where[:room].tolist():
            self.add(check, file, describe(i))
        self._shown[key] = self._shown.get(key, 0) + min(room, where.size)
        self._more[key] = self._more.get(key, 0) + max(0, where.size - room)

    def close(self) -> tuple[Finding, ...]:
        for (check, file), n in self._more.items():
            if n:
                self.add(check, file, f"... and {n} more {check} findings in this file")
        self._more.clear()
        return tuple(self.findings)


def _py(value: Any) -> Any:
    """A numpy or Arrow scalar as a plain Python value, for messages."""
    return value.as_py() if hasattr(value, "as_py") else getattr(value, "item", lambda: value)()


@dataclass(frozen=True)
class _Rows:
    """Per-row findings of one batch, each 'instance ID: message', through the collector's cap."""

    out: _Collector
    file: str
    ids: Any

    def flag(self, check: Check, bad: Bools, text: str, *values: Any) -> None:
        """Rows where `bad`; `text` is formatted with each row's entry of `values` (numpy/Arrow)."""

        def describe(i: int) -> str:
            return f"instance {_py(self.ids[i])!r}: " + text.format(*(_py(v[i]) for v in values))

        self.out.rows(check, self.file, bad, describe)
