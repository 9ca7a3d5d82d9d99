"""Models, training and the bench commands end to end (skipped without torch)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from legacy import run
from test_bench_cli import make_sim_dataset

torch = pytest.importorskip("torch")

from studkit import loader  # noqa: E402
from studkit.bench import select, train  # noqa: E402
from studkit.bench.folds import grouped_folds  # noqa: E402
from studkit.bench.models import MODELS, build_model, count_parameters  # noqa: E402
from studkit.bench.select import SelectConfig, SelectData, algorithm1, cross_validate  # noqa: E402
from studkit.bench.train import TrainConfig  # noqa: E402


@pytest.fixture(scope="module")
def sim_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_sim_dataset(tmp_path_factory.mktemp("bench_torch"))


@pytest.mark.parametrize(("channels", "params"), [(1, 720_997), (3, 722_197)])
def test_mpilotnet_shape_and_parameters(channels: int, params: int) -> None:
    model = build_model(MODELS["mpilotnet"], (channels, 66, 200))
    assert count_parameters(model) == params  # the paper: 7.20e5 and 7.22e5
    model.eval()
    out = model(torch.full((5, channels, 66, 200), 2.5))
    assert out.shape == (5, 1)
    convs = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [24, 36, 48, 64, 64]
    assert [c.stride for c in convs] == [(2, 2)] * 3 + [(1, 1)] * 2
    assert not any(isinstance(m, torch.nn.MaxPool2d | torch.nn.AvgPool2d) for m in model.modules())


def test_mlp_and_constant() -> None:
    mlp = build_model(MODELS["mlp"], (192,))
    assert count_parameters(mlp) == 62_081  # the paper: 6.21e4
    const = build_model(MODELS["constant"], (192,))
    assert count_parameters(const) == 0
    assert torch.equal(const(torch.ones(3, 192)), torch.zeros(3))


def _synthetic(n: int = 2000, t: int = 8, sensors: int = 16, lag: int = 3) -> SelectData:
    """y is the ranges of sensor 0 `lag` samples before the newest: the best L is lag + 1."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.5, 0.5, (n, t, sensors)).astype(np.float32)
    y = (2 * x[:, t - 1 - lag, 0] + 0.05 * rng.standard_normal(n)).astype(np.float32)
    return SelectData(x, y, grouped_folds(["r"] * n, np.arange(n), 1, 5))


def test_algorithm1_finds_the_known_best_length() -> None:
    data = _synthetic()
    config = SelectConfig(epochs=25, patience=3, max_hidden=128, progress=False, threads=2)
    results, best = algorithm1(
        [2, 4, 8], lambda length, h: cross_validate(data, length, h, config), config
    )
    assert best == 4
    scores = {r.length: r.score.r2_m for r in results}
    assert scores[2] < 0.1
    assert scores[4] > 0.8
    again = cross_validate(data, 4, 64, config)
    assert again == cross_validate(data, 4, 64, config)  # seeded and deterministic


def test_no_test_instance_reaches_training_or_folds(
    sim_dataset: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened: list[str] = []
    real_load = loader.load

    def spy(*args: Any, **kwargs: Any) -> Any:
        opened.append(kwargs["split"])
        return real_load(*args, **kwargs)

    monkeypatch.setattr(select, "load", spy)
    data = select.load_select_data(sim_dataset, 5)
    assert opened == ["train"]
    assert (
        len(data.folds)
        == json.loads((sim_dataset / "dataset.json").read_text())["splits"]["train"]["rows"]
    )

    fitted: list[tuple[str, str]] = []
    real_fit = train.fit

    def fit_spy(model: Any, tr: Any, va: Any, *args: Any) -> Any:
        fitted.append((tr.split, va.split))
        return real_fit(model, tr, va, *args)

    monkeypatch.setattr(train, "fit", fit_spy)
    config = TrainConfig(epochs=1, max_train=128, max_eval=64, progress=False, threads=2)
    result, _, _ = train.run(MODELS["mlp"], sim_dataset, config)
    assert fitted == [("train", "validation")]
    assert result.test["n"] == 64


def test_training_is_deterministic(sim_dataset: Path) -> None:
    config = TrainConfig(epochs=2, max_train=256, max_eval=128, progress=False, threads=2)
    a, _, _ = train.run(MODELS["mlp"], sim_dataset, config)
    b, _, _ = train.run(MODELS["mlp"], sim_dataset, config)
    assert a.validation == b.validation
    assert a.test == b.test


def test_bench_train_writes_results_and_takes_a_plugin(
    sim_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    plugin = tmp_path / "my_models.py"
    plugin.write_text(
        "import torch\n"
        "def linear(shape):\n"
        "    return torch.nn.Sequential(torch.nn.Flatten(), torch.nn.Linear(shape[0], 1))\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_models", raising=False)
    out = tmp_path / "run"
    result = run(
        "bench", "train", sim_dataset, "--model", "my_models:linear", "--view", "1d",
        "--epochs", 2, "--quick", "-o", out,
    )  # fmt: skip
    assert result.exit_code == 0, (result.output, result.exception)
    meta = json.loads((out / "results.json").read_text())
    assert meta["model"] == "my_models:linear"
    assert meta["parameters"] == 193
    assert meta["dataset"]["version"]
    assert {"validation", "test", "seed", "epochs"} <= meta.keys()
    assert (out / "checkpoint.pt").is_file()
    header = (out / "results.csv").read_text().splitlines()[0]
    assert "validation_r2_m" in header
    assert "test_rmse" in header


def test_bench_table_and_select_length_end_to_end(sim_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "table"
    result = run(
        "bench", "table", sim_dataset, "--quick", "--epochs", 1, "--stretch", 50, "-o", out
    )
    assert result.exit_code == 0, (result.output, result.exception)
    md = (out / "table.md").read_text()
    assert "| MLP | stacked sequence | 192 |" in md
    assert "3@66×200" in md
    assert "7.21×10^5" in md
    assert (out / "fig9.png").stat().st_size > 1000
    out = tmp_path / "select"
    result = run(
        "bench", "select-length", sim_dataset, "--quick", "--lengths", "1,2", "--folds", 3,
        "--epochs", 1, "-o", out,
    )  # fmt: skip
    assert result.exit_code == 0, (result.output, result.exception)
    summary = json.loads((out / "select.json").read_text())
    assert summary["best_length"] in (1, 2)
    assert (out / "fig7.png").stat().st_size > 1000
