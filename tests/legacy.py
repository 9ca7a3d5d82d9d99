"""Test-side ground truth for the legacy STUD CSV and UCI tests: known samples, files, CLI helpers.

Samples are made here with plain numpy inside the p3dx bounds (from SPEC.md's poses, via
`groundtruth.bounds`); a CSV is written from them as the paper's files are laid out (one row per
window of L samples, 18 columns each, oldest first, no header), with "%.9g" text, which reads
back to the same float32. Nothing here calls the studkit code under test.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from click.testing import CliRunner, Result
from groundtruth import bounds

from studkit.cli import cli

F32 = npt.NDArray[np.float32]

RATE_HZ = 10.0
BREAK_PERIODS = 10
"""docs/format.md: a segment break leaves 10 sample periods between the segments."""
UCI_CLASSES = ("Move-Forward", "Slight-Right-Turn", "Sharp-Right-Turn", "Slight-Left-Turn")


@dataclass(frozen=True)
class Segment:
    """Known samples of one segment: (m, 16) ranges, (m,) linear and angular."""

    ranges: F32
    linear: F32
    angular: F32

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    def samples(self) -> F32:
        """(m, 18): ranges, linear, angular per sample."""
        return np.concatenate(
            [self.ranges, self.linear[:, None], self.angular[:, None]], axis=1, dtype=np.float32
        )

    def rows(self, length: int) -> F32:
        """(m - length + 1, 18 * length) stride-1 windows, oldest sample first."""
        s = self.samples()
        return np.stack([s[k : k + length].reshape(-1) for k in range(len(self) - length + 1)])


def make_segment(m: int, seed: int, *, saturate_every: int = 0) -> Segment:
    """A smooth random walk inside the p3dx bounds; every `saturate_every`-th reading of sensor 3
    set to its upper bound (0 = none). Velocities repeat for a few samples, as a driver's do."""
    rng = np.random.default_rng(seed)
    lo, hi = bounds()
    walk = 2.0 + np.cumsum(rng.normal(0.0, 0.05, (m, lo.size)), axis=0)
    ranges = np.clip(walk, lo + 0.01, hi - 0.01).astype(np.float32)
    if saturate_every:
        ranges[::saturate_every, 3] = hi[3]
    hold = 4
    lin = np.repeat(np.round(rng.random(m // hold + 1), 2), hold)[:m].astype(np.float32)
    ang = np.repeat(np.round(rng.normal(0.0, 0.3, m // hold + 1), 3), hold)[:m].astype(np.float32)
    return Segment(ranges, lin, ang)


def csv_text(rows: F32) -> str:
    return "".join(",".join(f"{v:.9g}" for v in row.tolist()) + "\n" for row in rows)


def write_csv(path: Path, segments: list[Segment], length: int) -> F32:
    """Write the segments' windows as a legacy CSV; returns the rows written."""
    rows = np.concatenate([s.rows(length) for s in segments])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(csv_text(rows), "ascii")
    return rows


def sample_times(segments: list[Segment]) -> npt.NDArray[np.float64]:
    """Documented synthetic times: tick k / rate from 0, BREAK_PERIODS between segments."""
    ticks: list[int] = []
    tick = 0
    for s in segments:
        ticks.extend(range(tick, tick + len(s)))
        tick += len(s) - 1 + BREAK_PERIODS
    return np.array(ticks, dtype=np.float64) / RATE_HZ


def write_uci(path: Path, values: F32, classes: list[str], *, newline: str = "\r\n") -> None:
    """A UCI-style file: values as d.ddd, then the class; `newline` after every row."""
    cells = zip(values.tolist(), classes, strict=True)
    lines = [",".join(f"{v:.3f}" for v in row) + f",{c}" for row, c in cells]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes((newline.join(lines) + newline).encode("ascii"))


def run(*args: Any) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def assert_one_line_error(result: Result, *fragments: str) -> str:
    """Exit 2, exactly one line on stderr holding every fragment, no traceback."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert isinstance(result.exception, SystemExit), result.exception
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("studkit: error: "), lines[0]
    assert "Traceback" not in result.output
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []
