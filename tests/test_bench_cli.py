"""`studkit bench` refusals: one line and exit 2, with or without torch installed."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from legacy import UCI_CLASSES, assert_one_line_error, run, write_uci

from studkit.bench import _torch


def make_sim_dataset(folder: Path, minutes: int = 3) -> Path:
    """A small simulated p3dx dataset with all three splits (about 1,500 instances)."""
    rec = folder / "rec"
    result = run("simulate", "--minutes", minutes, "--seed", 3, "-o", rec / "rec.jsonl")
    assert result.exit_code == 0, result.output
    out = folder / "ds"
    result = run("convert", rec, "-o", out, "--block-size", 100, "--ratios", "0.5,0.25,0.25")
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def sim_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_sim_dataset(tmp_path_factory.mktemp("bench"))


@pytest.fixture(scope="module")
def class_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("uci")
    rows = 200
    values = np.random.default_rng(0).uniform(0.3, 4.0, size=(rows, 4)).astype(np.float32)
    write_uci(
        folder / "in" / "sensor_readings_4.data", values, [UCI_CLASSES[k % 4] for k in range(rows)]
    )
    out = folder / "ds"
    result = run(
        "convert", folder / "in" / "sensor_readings_4.data", "-o", out, "--instance-length", 12
    )
    assert result.exit_code == 0, result.output
    return out


def test_class_labelled_dataset_is_refused(class_dataset: Path, tmp_path: Path) -> None:
    for args in (
        ("train", class_dataset, "--model", "mlp", "-o", tmp_path / "r"),
        ("select-length", class_dataset, "--lengths", "1", "-o", tmp_path / "s"),
    ):
        assert_one_line_error(run("bench", *args), "class-labelled", "accuracy / macro_f1")


def test_length_longer_than_the_instance(sim_dataset: Path, tmp_path: Path) -> None:
    result = run("bench", "train", sim_dataset, "--length", 60, "-o", tmp_path / "r")
    assert_one_line_error(result, "60", "only 48")
    result = run("bench", "select-length", sim_dataset, "--lengths", "1-49", "-o", tmp_path / "s")
    assert_one_line_error(result, "49", "48")
    result = run(
        "bench", "train", sim_dataset, "--model", "mpilotnet3d", "--length", 17, "-o", tmp_path
    )
    assert_one_line_error(result, "3 x 17 = 51")


def test_unknown_model(sim_dataset: Path, tmp_path: Path) -> None:
    result = run("bench", "train", sim_dataset, "--model", "resnet", "-o", tmp_path / "r")
    assert_one_line_error(result, "unknown model 'resnet'", "module:factory")
    result = run("bench", "train", sim_dataset, "--model", "no_such_mod:f", "-o", tmp_path / "r")
    assert_one_line_error(result, "cannot import")


def test_missing_torch_is_one_line(
    sim_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _torch.require_torch.cache_clear()
    monkeypatch.setitem(sys.modules, "torch", None)
    try:
        result = run("bench", "train", sim_dataset, "--quick", "-o", tmp_path / "r")
        assert_one_line_error(result, "needs PyTorch", "studkit[bench]")
    finally:
        _torch.require_torch.cache_clear()
