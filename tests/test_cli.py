"""The `studkit` command line: convert (good and bad input), validate BAG, inspect BAG."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner, Result
from groundtruth import (
    ALL_DEFECTS,
    CMD_TOPIC,
    P3DX_POSES_MM,
    SONAR_TOPIC,
    Corpus,
    Defects,
    assert_rows_match,
    expect,
    make_recording,
    read_rows,
    rewrite_with_mcap_library,
    write_bare,
    write_recording,
)

from studkit.cli import cli
from studkit.sources.bagwriter import BagFormat, write_bag

STUDKIT = Path(sys.executable).with_name("studkit")


def run(*args: Any) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def assert_one_line_error(result: Result, path: Path | str, *fragments: str) -> str:
    """Exit 2, exactly one line on stderr naming `path`, no traceback."""
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert isinstance(result.exception, SystemExit), result.exception
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("studkit: error: "), line
    assert str(path) in line, line
    assert "Traceback" not in result.output
    for f in fragments:
        assert f in line, (f, line)
    return line


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


# ---------------------------------------------------------------- bad inputs


def _bag_index_pos(data: bytes) -> tuple[int, int]:
    """(offset of the index_pos field value in the bag header, index_pos)."""
    at = data.index(b"index_pos=") + len(b"index_pos=")
    return at, struct.unpack("<Q", data[at : at + 8])[0]


@pytest.fixture(scope="module")
def bad_inputs(
    corpus: Corpus, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, tuple[Path, list[str]]]:
    """Each bad input and the words its one-line error must contain."""
    root = tmp_path_factory.mktemp("bad")
    out: dict[str, tuple[Path, list[str]]] = {}
    bag = corpus.items["ros1_pc"].path.read_bytes()
    at, index_pos = _bag_index_pos(bag)
    assert 0 < index_pos < len(bag)

    def put(name: str, data: bytes, *words: str) -> None:
        (root / name).write_bytes(data)
        out[name] = (root / name, ["cannot read as a ROS bag", *words])

    put("truncated.bag", bag[: len(bag) // 2])
    put("unindexed.bag", bag[:at] + bytes(8) + bag[at + 8 :], "not indexed")
    put("index-cut.bag", bag[:index_pos], "index")
    put("index-zeroed.bag", bag[:index_pos] + bytes(len(bag) - index_pos), "index")
    mcap = corpus.items["bare_mcap"].path.read_bytes()
    put("truncated.mcap", mcap[: len(mcap) // 2])
    db3 = corpus.items["bare_db3"].path.read_bytes()
    put("truncated.db3", db3[: len(db3) // 2])
    put("random.bag", np.random.default_rng(0).bytes(4096), "not a ROS1 bag", "#ROSBAG V2.0")
    put("text.mcap", b"this is not a bag\n" * 20)
    put("empty.bag", b"")

    short = make_recording("short", 40, seed=60)
    out["short.bag"] = (
        write_recording(short, root / "short.bag", BagFormat.ROS1),
        ["too short for a single instance of 48 samples", "40 scans read"],
    )
    back = make_recording("back", 120, seed=61, defects=Defects(backwards=True))
    out["backwards.bag"] = (
        write_recording(back, root / "backwards.bag", BagFormat.ROS1),
        ["time goes backwards", "--time-source log"],
    )
    rec = make_recording("topics", 120, seed=62)
    out["no-sonar.bag"] = (
        write_recording(rec, root / "no-sonar.bag", BagFormat.ROS1, sonar_topic="/sonar"),
        ["no sonar topic /RosAria/sonar", "/sonar [sensor_msgs/msg/PointCloud]", "--sonar-topic"],
    )
    out["no-cmd"] = (
        write_recording(rec, root / "no-cmd", BagFormat.ROS2_SQLITE3, cmd_topic="/joy_vel"),
        ["no command topic /RosAria/cmd_vel", "/joy_vel", "--cmd-topic"],
    )
    out["no-messages.bag"] = (
        write_bag(root / "no-messages.bag", BagFormat.ROS1, [], []),
        ["too short", "0 scans read"],
    )
    folder = root / "promises"
    shutil.copytree(corpus.items["mcap_pc"].path, folder)
    meta = folder / "metadata.yaml"
    n = len(corpus.items["mcap_pc"].rec.scans)
    text = meta.read_text("utf-8")
    marker = f"- message_count: {n}\n    topic_metadata:\n      name: {SONAR_TOPIC}\n"
    assert text.count(marker) == 1, text
    meta.write_text(text.replace(marker, marker.replace(str(n), str(n + 30))), "utf-8")
    out["promises"] = (folder, ["metadata.yaml promises", f"{n + 30} promised, {n} read"])
    no_index = rewrite_with_mcap_library(
        corpus.items["bare_mcap"].path, root / "no-message-index.mcap", "chunk", chunk_size=8192
    )
    m = len(corpus.items["bare_mcap"].rec.scans)
    out["no-message-index.mcap"] = (no_index, ["summary promises", f"{m} promised, 0 read"])
    return out


BAD = [
    "truncated.bag",
    "unindexed.bag",
    "index-cut.bag",
    "index-zeroed.bag",
    "truncated.mcap",
    "truncated.db3",
    "random.bag",
    "text.mcap",
    "empty.bag",
    "short.bag",
    "backwards.bag",
    "no-sonar.bag",
    "no-cmd",
    "no-messages.bag",
    "promises",
    "no-message-index.mcap",
]


@pytest.mark.parametrize("name", BAD)
def test_bad_input_one_line_exit_2_nothing_written(
    name: str, bad_inputs: dict[str, tuple[Path, list[str]]], tmp_path: Path
) -> None:
    path, words = bad_inputs[name]
    result = run("convert", path, "-o", tmp_path / "out" / "ds")
    assert_one_line_error(result, path, *words)
    assert _leftovers(tmp_path / "out") == []
    assert result.stdout == ""


def test_bad_input_in_a_real_process(
    bad_inputs: dict[str, tuple[Path, list[str]]], tmp_path: Path
) -> None:
    """A real process: one line on stderr, exit 2, no traceback, for a truncated bag."""
    path, _ = bad_inputs["truncated.bag"]
    env = {k: v for k, v in os.environ.items() if k != "STUDKIT_DEBUG"}
    done = subprocess.run(
        [str(STUDKIT), "convert", str(path), "-o", str(tmp_path / "ds")],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and str(path) in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "ds").exists()


def test_backwards_converts_with_log_time(
    bad_inputs: dict[str, tuple[Path, list[str]]], tmp_path: Path
) -> None:
    path, _ = bad_inputs["backwards.bag"]
    result = run("convert", path, "-o", tmp_path / "ds", "--time-source", "log")
    assert result.exit_code == 0, result.output


def test_skip_bad_lists_bad_files_and_converts_the_rest(
    corpus: Corpus, bad_inputs: dict[str, tuple[Path, list[str]]], tmp_path: Path
) -> None:
    good = corpus.items["ros1_pc"]
    bad = [bad_inputs[n][0] for n in ("truncated.bag", "no-sonar.bag", "short.bag", "promises")]
    out = tmp_path / "ds"
    result = run("convert", good.path, *bad, "-o", out, "--skip-bad")
    assert result.exit_code == 0, result.output
    report = json.loads((out / "report.json").read_text("utf-8"))
    skipped = {s["file"]: s for s in report["sources"] if s["status"] == "skipped"}
    assert set(skipped) == {str(p) for p in bad}
    for p in bad:
        words = bad_inputs[p.name][1]
        assert all(w in skipped[str(p)]["reason"] for w in words), skipped[str(p)]
    converted = [s for s in report["sources"] if s["status"] == "converted"]
    assert [s["recording"] for s in converted] == ["ros1_pc"]
    exp = expect(good.rec)
    assert converted[0]["accepted"] == exp.accepted
    assert_rows_match(read_rows(out), exp)
    meta = json.loads((out / "dataset.json").read_text("utf-8"))
    assert [s["recording"] for s in meta["sources"]] == ["ros1_pc"]
    assert meta["counts"]["scans_read"] == exp.scans_read
    for p in bad:
        assert f"skipped {p}: " in result.stderr


def test_jobs_2_with_a_bad_recording(
    corpus: Corpus, bad_inputs: dict[str, tuple[Path, list[str]]], tmp_path: Path
) -> None:
    """An error raised in a worker process reaches the parent whole: one line, or skipped."""
    good = corpus.items["ros1_pc"].path
    bad = bad_inputs["truncated.bag"][0]
    out = tmp_path / "ds"
    result = run("convert", good, bad, "-o", out, "--jobs", "2")
    assert_one_line_error(result, bad, *bad_inputs["truncated.bag"][1])
    assert not out.exists()
    result = run("convert", good, bad, "-o", out, "--jobs", "2", "--skip-bad")
    assert result.exit_code == 0, result.output
    report = json.loads((out / "report.json").read_text("utf-8"))
    assert [s["status"] for s in report["sources"]] == ["converted", "skipped"]


def test_skip_bad_with_nothing_good_fails(
    bad_inputs: dict[str, tuple[Path, list[str]]], tmp_path: Path
) -> None:
    bad = [bad_inputs[n][0] for n in ("truncated.bag", "no-messages.bag")]
    result = run("convert", *bad, "-o", tmp_path / "ds", "--skip-bad")
    line = assert_one_line_error(result, bad[0], "no recording could be converted")
    assert str(bad[1]) in line
    assert not (tmp_path / "ds").exists()


def test_unknown_suffix_and_missing_input(tmp_path: Path) -> None:
    txt = tmp_path / "notes.txt"
    txt.write_text("x")
    assert_one_line_error(run("convert", txt, "-o", tmp_path / "ds"), txt, "unknown recording type")
    missing = tmp_path / "missing.bag"
    assert_one_line_error(run("convert", missing, "-o", tmp_path / "ds"), missing, "no such file")


# ---------------------------------------------------------------- topics and profiles


def _profile_toml(path: Path, sonar: str, sonar_type: str, cmd: str, cmd_type: str) -> Path:
    lines = [
        'name = "p3dx-cloud"',
        "rate_hz = 10.0",
        "[units]",
        'distance = "m"\ntime = "s"\nlinear = "m/s"\nangular = "rad/s"',
        "[topics]",
        f'sonar = "{sonar}"\nsonar_type = "{sonar_type}"\ncmd = "{cmd}"\ncmd_type = "{cmd_type}"',
        "[labels]",
        'kind = "continuous"',
    ]
    for i, (x, y, h) in enumerate(P3DX_POSES_MM):
        lines += [
            "[[sensors]]",
            f'name = "s{i}"\nx = {x / 1000}\ny = {y / 1000}\nheading_deg = {float(h)}',
            "range_min = 0.15\nrange_max = 5.0",
        ]
    path.write_text("\n".join(lines) + "\n", "utf-8")
    return path


def test_user_profile_file_with_pointcloud2_and_other_topics(tmp_path: Path) -> None:
    rec = make_recording("cloud", 300, seed=63, defects=ALL_DEFECTS, stamped_cmd=True)
    bag = write_recording(
        rec,
        tmp_path / "cloud.bag",
        BagFormat.ROS1,
        pointcloud2=True,
        sonar_topic="/p3dx/sonar_cloud",
        cmd_topic="/p3dx/cmd",
    )
    profile = _profile_toml(
        tmp_path / "mine.toml",
        "/p3dx/sonar_cloud",
        "sensor_msgs/msg/PointCloud2",
        "/p3dx/cmd",
        "geometry_msgs/msg/TwistStamped",
    )
    refused = run("convert", bag, "-o", tmp_path / "no")
    assert_one_line_error(refused, bag, "no sonar topic /RosAria/sonar", "/p3dx/sonar_cloud")
    out = tmp_path / "ds"
    result = run("convert", bag, "-o", out, "--profile", profile, "--ratios", "1,0,0")
    assert result.exit_code == 0, result.output
    exp = expect(rec)
    assert len(assert_rows_match(read_rows(out), exp)) == len(exp.ends)
    meta = json.loads((out / "dataset.json").read_text("utf-8"))
    assert meta["profile"]["name"] == "p3dx-cloud"
    assert meta["profile"]["topics"]["sonar"] == "/p3dx/sonar_cloud"
    assert meta["counts"]["rejected"] == exp.rejected
    wrote = result.stdout.strip().splitlines()[-1]
    assert wrote.startswith(f"wrote {out}: {len(exp.ends)} instances")
    assert f"scans read {exp.scans_read}, accepted {exp.accepted}" in wrote


def test_sonar_and_cmd_topic_options(tmp_path: Path) -> None:
    rec = make_recording("opts", 200, seed=64, defects=Defects(point_count=2, zero_stamps=3))
    bag = write_bare(
        rec,
        tmp_path / "opts.db3",
        BagFormat.ROS2_SQLITE3,
        sonar_topic="/a/sonar",
        cmd_topic="/a/cmd",
    )
    out = tmp_path / "ds"
    result = run(
        "convert",
        bag,
        "-o",
        out,
        "--sonar-topic",
        "/a/sonar",
        "--cmd-topic",
        "/a/cmd",
        "--ratios",
        "1,0,0",
    )
    assert result.exit_code == 0, result.output
    exp = expect(rec)
    assert len(assert_rows_match(read_rows(out), exp)) == len(exp.ends)
    report = json.loads((out / "report.json").read_text("utf-8"))
    assert report["sources"][0]["header_stamp_fallbacks"] == 3
    assert report["sources"][0]["rejected"]["point_count"] == 2


def test_bad_profile_file(tmp_path: Path, corpus: Corpus) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nrate_hz = 10\n', "utf-8")
    result = run("convert", corpus.items["ros1_pc"].path, "-o", tmp_path / "ds", "--profile", bad)
    assert_one_line_error(result, bad, "invalid profile")


# ---------------------------------------------------------------- output rules via the CLI


def test_existing_version_exit_2_unchanged_then_overwrite(
    corpus: Corpus, studkit_home: Path
) -> None:
    bag = corpus.items["sqlite_pc"].path
    assert run("convert", bag).exit_code == 0
    target = studkit_home / "datasets" / "stud" / "1.0.0"
    before = {p: p.read_bytes() for p in target.rglob("*") if p.is_file()}
    result = run("convert", bag, "--seed", "4")
    assert_one_line_error(result, target, "--overwrite")
    assert {p: p.read_bytes() for p in target.rglob("*") if p.is_file()} == before
    assert run("convert", bag, "--seed", "4", "--overwrite").exit_code == 0
    assert json.loads((target / "dataset.json").read_text("utf-8"))["split"]["seed"] == 4
    assert _leftovers(target.parent) == ["1.0.0"]


# ---------------------------------------------------------------- validate and inspect


def test_validate_bag_prints_sync_bias_and_rejections(corpus: Corpus) -> None:
    item = corpus.items["ros1_pc"]
    exp = expect(item.rec)
    result = run("validate", item.path)
    assert result.exit_code == 0, result.output
    lines = result.stdout.strip().splitlines()
    rej = ", ".join(f"{k} {v}" for k, v in sorted(exp.rejected.items()) if v)
    assert lines[0] == (
        f"{item.path}: scans {exp.scans_read}, accepted {exp.accepted}, rejected: {rej}"
    )
    assert "no_command 7" in lines[0] and "duplicate_timestamp 2" in lines[0]
    b = exp.bias.astype(np.float64)
    assert (
        lines[1].split()
        == (
            f"sync bias (s): min {b.min():+.4f}  median {np.median(b):+.4f}  "
            f"p95 |bias| {np.percentile(np.abs(b), 95):.4f}  max {b.max():+.4f}"
        ).split()
    )
    assert lines[2].split() == f"segments {exp.n_segments}, instances {len(exp.ends)}".split()


def test_validate_bag_json_and_short_recording(
    corpus: Corpus, bad_inputs: dict[str, tuple[Path, list[str]]]
) -> None:
    item = corpus.items["mcap_stamped"]
    exp = expect(item.rec)
    result = run("validate", item.path, "--json")
    assert result.exit_code == 0
    (entry,) = json.loads(result.stdout)
    assert entry["rejected"] == exp.rejected
    assert entry["header_stamp_fallbacks"] == exp.header_fallbacks
    assert entry["sync_bias"]["count"] == exp.accepted
    short, _ = bad_inputs["short.bag"]
    assert run("validate", short).exit_code == 1  # reported, but no instance
    truncated, words = bad_inputs["truncated.bag"]
    assert_one_line_error(run("validate", truncated), truncated, *words)


def test_inspect_bag(corpus: Corpus, bad_inputs: dict[str, tuple[Path, list[str]]]) -> None:
    item = corpus.items["ros1_stamped"]
    result = run("inspect", item.path)
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert f"{item.path} (ros1, " in out
    rows = {
        line.split()[0]: line.split()[1:] for line in out.splitlines() if line.startswith("  /")
    }
    assert rows[SONAR_TOPIC] == ["sensor_msgs/msg/PointCloud", str(len(item.rec.scans))]
    assert rows[CMD_TOPIC] == ["geometry_msgs/msg/TwistStamped", str(len(item.rec.cmds))]
    assert "profile: p3dx" in out
    other, _ = bad_inputs["no-sonar.bag"]
    js = json.loads(run("inspect", other, "--json").stdout)
    assert js[0]["profiles"] == []
    assert {t["topic"]: t["count"] for t in js[0]["topics"]} == {
        "/sonar": 120,
        CMD_TOPIC: len(make_recording("topics", 120, seed=62).cmds),
    }
    assert "profile: none" in run("inspect", other).stdout
    truncated, words = bad_inputs["truncated.mcap"]
    assert_one_line_error(run("inspect", truncated), truncated, *words)


def test_domain_option_tags_a_simulated_bag(corpus: Corpus, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    result = run("convert", corpus.items["ros1_pc"].path, "-o", out, "--domain", "sim")
    assert result.exit_code == 0, result.output
    meta = json.loads((out / "dataset.json").read_text("utf-8"))
    assert meta["domain"] == ["sim"]
    rows = read_rows(out)
    assert rows.domain and set(rows.domain) == {"sim"}
