"""Table I: the constant-0 baseline, the MLP and MPilotNet on the 2-D and 3-D views."""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from studkit.bench.models import MODELS
from studkit.bench.plots import plot_fig9
from studkit.bench.train import RunResult, TrainConfig, predict, run

__all__ = ["ROWS", "Row", "format_markdown", "format_text", "table_one"]


@dataclass(frozen=True)
class Row:
    """One row of Table I: a registered model and how the paper describes its input."""

    key: str
    model: str
    label: str
    variation: str


ROWS = (
    Row("constant", "constant", "Constant 0 baseline", "–"),
    Row("mlp", "mlp", "MLP", "stacked sequence"),
    Row("mpilotnet2d", "mpilotnet", "MPilotNet", "spatial + short-term temporal"),
    Row("mpilotnet3d", "mpilotnet3d", "MPilotNet", "spatial + short-term + long-term temporal"),
)
COLUMNS = (
    "Model",
    "Input variation",
    "Input shape",
    "RMSE",
    "MAE",
    "R²",
    "R²_M",
    "Num. parameters",
)


def _shape(result: RunResult) -> str:
    if result.model == "constant":
        return "–"
    s = result.input_shape
    return str(s[0]) if len(s) == 1 else f"{s[0]}@{s[1]}×{s[2]}"


def _num(value: float) -> str:
    return f"{value:.4f}" if math.isfinite(value) else "–"


def _params(count: int) -> str:
    if count == 0:
        return "–"
    exponent = math.floor(math.log10(count))
    return f"{count / 10**exponent:.2f}×10^{exponent}"


def cells(row: Row, result: RunResult) -> list[str]:
    """The row's cells, scored on the test split (R²_M left out for the constant, as the paper)."""
    test = result.test
    r2m = math.nan if row.model == "constant" else test["r2_m"]
    return [
        row.label,
        row.variation,
        _shape(result),
        _num(test["rmse"]),
        _num(test["mae"]),
        _num(test["r2"]),
        _num(r2m),
        _params(result.parameters),
    ]


def format_markdown(rows: list[list[str]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def format_text(rows: list[list[str]]) -> str:
    """A plain aligned table."""
    table = [list(COLUMNS), *rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(COLUMNS))]
    return (
        "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in table)
        + "\n"
    )


def table_one(
    dataset: str | os.PathLike[str],
    out: Path,
    config: TrainConfig,
    *,
    stretch: int = 300,
    rows: tuple[Row, ...] = ROWS,
) -> tuple[str, str, dict[str, RunResult]]:
    """Train and test every row; writes runs, table.{txt,md,json} and fig9.png into `out`."""
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, RunResult] = {}
    preds: dict[str, Any] = {}
    truth: Any = None
    rate = 10.0
    for row in rows:
        entry = replace(MODELS[row.model], name=row.key)
        result, model, splits = run(entry, dataset, config, out=out / row.key)
        results[row.key] = result
        test = splits["test"]
        rate = float(test.info.get("profile", {}).get("rate_hz", rate))
        limit = min(stretch, len(test))
        if row.model != "constant":
            preds[f"{row.label} ({_shape(result)})"] = predict(model, test, limit)
        if truth is None:
            truth = test.take(list(range(limit)))[1]
    body = [cells(row, results[row.key]) for row in rows]
    text, markdown = format_text(body), format_markdown(body)
    (out / "table.txt").write_text(text)
    (out / "table.md").write_text(markdown)
    summary = {k: asdict(v) for k, v in results.items()}
    (out / "table.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if preds:
        plot_fig9(truth, preds, out / "fig9.png", rate)
    return text, markdown, results
