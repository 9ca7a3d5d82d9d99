"""A simulated run converts into a dataset that `validate` accepts, with its scenes and domain.

The expectations come from the SimRun arrays themselves (the ground truth the simulator made),
not from the converter: the ranges written are the run's centre distances (clipped into the
profile's bounds), the labels its commands, and each instance's scene the scene of its newest tick.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from studkit.convert import ConvertOptions, convert
from studkit.profiles import Profile, load_profile
from studkit.sim import SimRun, load_map, simulate, write_sim_bag, write_simlog
from studkit.sources.bagwriter import BagFormat
from studkit.splits import SplitSettings
from studkit.validate import validate_dataset


@pytest.fixture(scope="module")
def profile() -> Profile:
    return load_profile("p3dx")


@pytest.fixture(scope="module")
def run(profile: Profile) -> SimRun:
    return simulate(load_map("corridor"), profile, minutes=2.0, seed=3, recovery=0.3)


def _table(root: Path) -> pa.Table:
    return pa.concat_tables(pq.read_table(p) for p in sorted((root / "data").glob("*.parquet")))


def test_simlog_converts_validates_and_keeps_scenes(
    tmp_path: Path, profile: Profile, run: SimRun
) -> None:
    rec = tmp_path / "rec"
    rec.mkdir()
    write_simlog(run, rec / "drive.jsonl")
    result = convert(
        [rec], tmp_path / "ds", ConvertOptions(profile=profile, split=SplitSettings(block_size=100))
    )
    report = validate_dataset(result.path)
    assert report.ok, [str(f) for f in report.findings]
    assert result.meta["domain"] == ["sim"]
    assert result.meta["counts"]["scans_read"] == len(run)
    table = _table(result.path)
    ends = np.asarray(table.column("end").to_pylist())
    # every tick is accepted, so the sample index is the tick index
    assert result.meta["counts"]["accepted"] == len(run)
    names = [s.name for s in run.sim_map.scenes]
    want_scene = [names[i] if i >= 0 else "" for i in run.scene[ends].tolist()]
    assert table.column("scene").to_pylist() == want_scene
    lo, hi = profile.lower_bounds, profile.upper_bounds
    want = np.clip(run.ranges.astype(np.float32), lo, hi)
    got = np.asarray(table.column("ranges").to_pylist(), dtype=np.float32)
    # the simlog keeps 6 decimals of each range
    np.testing.assert_allclose(got[:, -1, :], want[ends], atol=1e-6)
    ang = np.asarray(table.column("angular").to_pylist(), dtype=np.float32)[:, -1]
    np.testing.assert_allclose(ang, run.angular[ends].astype(np.float32), atol=1e-6)
    assert set(table.column("domain").to_pylist()) == {"sim"}


def test_simulated_bag_takes_the_real_robots_path(
    tmp_path: Path, profile: Profile, run: SimRun
) -> None:
    bag = write_sim_bag(run, tmp_path / "drive.bag", BagFormat.ROS1)
    result = convert(
        [bag], tmp_path / "ds", ConvertOptions(profile=profile, split=SplitSettings(block_size=100))
    )
    assert validate_dataset(result.path).ok
    counts = result.meta["counts"]
    assert counts["scans_read"] == len(run)
    assert counts["scans_read"] == counts["accepted"] + sum(counts["rejected"].values())
    assert result.meta["sources"][0]["kind"] == "ros1"
