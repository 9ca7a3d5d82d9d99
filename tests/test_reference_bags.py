"""Real recordings from public repositories (shared/reference/bags, see its SOURCE.md).

None has a Pioneer's sonar: each must be inspected correctly and refused with one clear line
(exit 2, nothing written), never converted into an empty dataset reported as success.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner, Result

from studkit.cli import cli

BAGS = Path(__file__).resolve().parents[2] / "shared" / "reference" / "bags"
pytestmark = pytest.mark.skipif(not BAGS.is_dir(), reason="shared/reference/bags not present")

# From SOURCE.md: (path, file whose sha256 is listed, sha256)
SHA256 = {
    "btp-ros-laserscan.bag": (
        "btp-ros-laserscan.bag",
        "a67f906aade6941543b79f20fcea5d610c24d89024e2a28436ec493d87e58952",
    ),
    "rosbag2-sqlite3-talker": (
        "rosbag2-sqlite3-talker/talker.db3",
        "2753e17c8ffeb50fd44d1768014f0fadc05fc184006c2c042abb7fdbef52e084",
    ),
    "rosbag2-mcap-talker": (
        "rosbag2-mcap-talker/talker.mcap",
        "134c570d7713025b41cfc448519b376373e0c78bd57debadcb30186eaa3b111d",
    ),
    "rosbag2-sqlite3-cdr_test": (
        "rosbag2-sqlite3-cdr_test/cdr_test_0.db3",
        "4a79f31b8e8126dc2616ecdb2a0d7d13e7edf883cad48c00c86345f1f90787f1",
    ),
    "rosbag2-mcap-cdr_test": (
        "rosbag2-mcap-cdr_test/cdr_test_0.mcap",
        "deb2e9e548cb853b04c7e005eb34ecbc95034fbf1e4bf442bade6b6e7bec561f",
    ),
}
TOPICS = {
    "btp-ros-laserscan.bag": {"/scan": ("sensor_msgs/msg/LaserScan", 427)},
    "rosbag2-sqlite3-talker": {
        "/topic": ("std_msgs/msg/String", 10),
        "/rosout": ("rcl_interfaces/msg/Log", 10),
        "/parameter_events": ("rcl_interfaces/msg/ParameterEvent", 0),
    },
    "rosbag2-sqlite3-cdr_test": {
        "/array_topic": ("test_msgs/msg/Arrays", 4),
        "/test_topic": ("test_msgs/msg/BasicTypes", 3),
    },
}
TOPICS["rosbag2-mcap-talker"] = TOPICS["rosbag2-sqlite3-talker"]
TOPICS["rosbag2-mcap-cdr_test"] = TOPICS["rosbag2-sqlite3-cdr_test"]
NAMES = sorted(SHA256)


def run(*args: object) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def one_line_error(result: Result, path: Path) -> str:
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(path) in lines[0]
    assert "Traceback" not in result.output
    return lines[0]


@pytest.mark.parametrize("name", NAMES)
def test_reference_files_are_the_documented_ones(name: str) -> None:
    rel, digest = SHA256[name]
    assert hashlib.sha256((BAGS / rel).read_bytes()).hexdigest() == digest


@pytest.mark.parametrize("name", NAMES)
def test_inspect_lists_topics_types_counts(name: str) -> None:
    result = run("inspect", BAGS / name, "--json")
    assert result.exit_code == 0, result.output
    (entry,) = json.loads(result.stdout)
    assert {t["topic"]: (t["type"], t["count"]) for t in entry["topics"]} == TOPICS[name]
    assert entry["profiles"] == []
    kind = "ros1" if name.endswith(".bag") else f"ros2-{name.split('-')[1]}"
    assert entry["kind"] == kind
    if name == "btp-ros-laserscan.bag":
        assert entry["duration_s"] == pytest.approx(58.8, abs=0.05)
    text = run("inspect", BAGS / name).stdout
    assert "profile: none" in text


@pytest.mark.parametrize("name", NAMES)
def test_convert_refuses_with_one_line(name: str, tmp_path: Path) -> None:
    line = one_line_error(run("convert", BAGS / name, "-o", tmp_path / "ds"), BAGS / name)
    assert "no sonar topic /RosAria/sonar" in line
    for topic in TOPICS[name]:
        assert topic in line
    assert not (tmp_path / "ds").exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", NAMES)
def test_naming_a_foreign_topic_is_refused_by_type(name: str, tmp_path: Path) -> None:
    topics = list(TOPICS[name])
    sonar, cmd = topics[0], topics[-1]
    result = run(
        "convert", BAGS / name, "-o", tmp_path / "ds", "--sonar-topic", sonar, "--cmd-topic", cmd
    )
    line = one_line_error(result, BAGS / name)
    assert f"sonar topic {sonar} has type {TOPICS[name][sonar][0]}" in line
    assert not (tmp_path / "ds").exists()


@pytest.mark.parametrize("name", ["rosbag2-sqlite3-talker", "rosbag2-mcap-talker"])
def test_talker_storage_file_alone(name: str, tmp_path: Path) -> None:
    """The storage file out of its folder (no metadata.yaml) is refused the same way."""
    rel, _ = SHA256[name]
    bare = tmp_path / Path(rel).name
    shutil.copyfile(BAGS / rel, bare)
    line = one_line_error(run("convert", bare, "-o", tmp_path / "ds"), bare)
    assert "no sonar topic" in line and "/topic [std_msgs/msg/String]" in line
    assert not (tmp_path / "ds").exists()


def test_skip_bad_with_only_reference_bags_is_not_success(tmp_path: Path) -> None:
    result = run("convert", *(BAGS / n for n in NAMES), "-o", tmp_path / "ds", "--skip-bad")
    line = one_line_error(result, BAGS / NAMES[0])
    assert "no recording could be converted" in line
    assert not (tmp_path / "ds").exists()


def test_laserscan_in_a_real_process(tmp_path: Path) -> None:
    bag = BAGS / "btp-ros-laserscan.bag"
    studkit = Path(sys.executable).with_name("studkit")
    done = subprocess.run(
        [str(studkit), "convert", str(bag), "-o", str(tmp_path / "ds")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.count("\n") == 1
    assert str(bag) in done.stderr and "/scan [sensor_msgs/msg/LaserScan]" in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "ds").exists()
