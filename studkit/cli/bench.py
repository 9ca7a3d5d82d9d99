"""`studkit bench ...`: train a model, reproduce Table I, run Algorithm 1 (the bench extra)."""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from studkit.errors import UsageError

if TYPE_CHECKING:
    from studkit.bench.train import TrainConfig

QUICK = {"epochs": 2, "patience": 1, "max_train": 512, "max_eval": 256}
"""--quick: a smoke run of seconds to minutes, not a benchmark."""


@click.group("bench")
def command() -> None:
    """Benchmark driving-policy models on a dataset (PyTorch: the 'bench' extra)."""


def _config(
    epochs: int | None, patience: int, batch_size: int, seed: int, threads: int | None, quick: bool
) -> TrainConfig:
    from studkit.bench.train import TrainConfig

    values: dict[str, Any] = {"patience": patience, "batch_size": batch_size, "seed": seed}
    if quick:
        values.update(QUICK)
    if epochs is not None:
        values["epochs"] = epochs
    return TrainConfig(threads=threads, **values)


def _train_options(f: Any) -> Any:
    for option in reversed(
        [
            click.option("--epochs", type=int, default=None, help="Most epochs (default 100)."),
            click.option("--patience", type=int, default=5, show_default=True),
            click.option("--batch-size", type=int, default=128, show_default=True),
            click.option("--seed", type=int, default=0, show_default=True),
            click.option("--threads", type=int, default=None, help="torch threads (CPU count)."),
            click.option("--quick", is_flag=True, help="Tiny run: 2 epochs, 512 train instances."),
        ]
    ):
        f = option(f)
    return f


@command.command("train")
@click.argument("dataset")
@click.option(
    "--model",
    "model_name",
    default="mlp",
    show_default=True,
    help="constant, mlp, mpilotnet, mpilotnet3d, or your own package.module:factory.",
)
@click.option("--view", type=click.Choice(["1d", "2d", "3d"]), default=None, help="Model's own.")
@click.option("--length", type=int, default=None, help="L (the model's own, 12, by default).")
@click.option("--lr", type=float, default=None, help="Adam rate (model's own by default).")
@_train_options
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="Run folder.")
def train_command(
    dataset: str,
    model_name: str,
    view: str | None,
    length: int | None,
    lr: float | None,
    epochs: int | None,
    patience: int,
    batch_size: int,
    seed: int,
    threads: int | None,
    quick: bool,
    output: Path,
) -> None:
    """Train one model, early-stopped on validation R²_M; write results.json/.csv, checkpoint."""
    from studkit.bench.models import resolve_model
    from studkit.bench.train import run

    entry = resolve_model(model_name, view=view or "2d", length=length or 12, lr=lr or 1e-3)
    config = _config(epochs, patience, batch_size, seed, threads, quick)
    if lr is not None:
        config = replace(config, lr=lr)
    result, _, _ = run(entry, dataset, config, view=view, length=length, out=output)
    t = result.test
    click.echo(
        f"{result.model}: {result.epochs} epoch(s), best {result.best_epoch}; test RMSE "
        f"{t['rmse']:.4f} MAE {t['mae']:.4f} R² {t['r2']:.4f} R²_M {t['r2_m']:.4f} -> {output}"
    )


@command.command("table")
@click.argument("dataset")
@_train_options
@click.option("--stretch", type=int, default=300, show_default=True, help="Fig. 9 test instances.")
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path),
    default=Path("bench-table"),
    show_default=True,
)
def table_command(
    dataset: str,
    epochs: int | None,
    patience: int,
    batch_size: int,
    seed: int,
    threads: int | None,
    quick: bool,
    stretch: int,
    output: Path,
) -> None:
    """Table I: constant 0, MLP (1-D, 12), MPilotNet on 2-D (12) and 3-D (36) views; Fig. 9."""
    from studkit.bench.table import table_one

    config = _config(epochs, patience, batch_size, seed, threads, quick)
    text, markdown, _ = table_one(dataset, output, config, stretch=stretch)
    click.echo(text + "\n" + markdown, nl=False)
    click.echo(f"wrote {output}/table.txt, table.md, table.json, fig9.png and one folder per row")


@command.command("select-length")
@click.argument("dataset")
@click.option("--lengths", default="1-48", show_default=True, help="e.g. 1-48 or 1,4,12.")
@click.option("--folds", type=int, default=5, show_default=True)
@click.option("--hidden-step", type=int, default=64, show_default=True)
@click.option("--max-hidden", type=int, default=832, show_default=True)
@click.option("--epochs", type=int, default=None, help="Most epochs per model (default 50).")
@click.option("--patience", type=int, default=3, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--threads", type=int, default=None, help="torch threads.")
@click.option("--quick", is_flag=True, help="Tiny run: 3 epochs, hidden up to 128, 2000 instances.")
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path),
    default=Path("bench-select"),
    show_default=True,
)
def select_command(
    dataset: str,
    lengths: str,
    folds: int,
    hidden_step: int,
    max_hidden: int,
    epochs: int | None,
    patience: int,
    seed: int,
    threads: int | None,
    quick: bool,
    output: Path,
) -> None:
    """Algorithm 1: the best sequence length by k-fold CV inside the train split; Fig. 7."""
    from studkit.bench.plots import plot_fig7
    from studkit.bench.select import (
        SelectConfig,
        algorithm1,
        cross_validate,
        load_select_data,
        parse_lengths,
    )

    if hidden_step < 1 or folds < 2:
        raise UsageError("--hidden-step must be >= 1 and --folds >= 2")
    config = SelectConfig(
        folds=folds,
        hidden_step=hidden_step,
        max_hidden=min(max_hidden, 2 * hidden_step) if quick else max_hidden,
        epochs=epochs if epochs is not None else (3 if quick else 50),
        patience=patience,
        seed=seed,
        threads=threads,
    )
    data = load_select_data(dataset, folds, seed=seed, limit=2000 if quick else None)
    wanted = parse_lengths(lengths, data.instance_length)
    results, best = algorithm1(
        wanted, lambda length, hidden: cross_validate(data, length, hidden, config), config
    )
    output.mkdir(parents=True, exist_ok=True)
    lines = ["| L | hidden | R²_M | R² | RMSE | sizes tried |", "|---|---|---|---|---|---|"]
    for r in results:
        lines.append(
            f"| {r.length} | {r.hidden} | {r.score.r2_m:.4f} | {r.score.r2:.4f} | "
            f"{r.score.rmse:.4f} | {len(r.tried)} |"
        )
    table = "\n".join(lines) + "\n"
    kept = int((data.folds >= 0).sum())
    summary = {
        "best_length": best,
        "folds": folds,
        "instances": {"train_split": len(data.folds), "kept_in_folds": kept},
        "config": asdict(config),
        "lengths": [asdict(r) for r in results],
    }
    (output / "select.md").write_text(table)
    (output / "select.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot_fig7(results, best, output / "fig7.png")
    click.echo(table, nl=False)
    click.echo(
        f"L* = {best} ({kept} of {len(data.folds)} train instances in {folds} folds) -> "
        f"{output}/select.md, select.json, fig7.png"
    )


@command.command("drive")
@click.argument("model", type=click.Path(path_type=Path, file_okay=False))
@click.option("--map", "map_name", default="corridor", show_default=True, help="Map name or file.")
@click.option("--minutes", type=float, default=5.0, show_default=True, help="Per seed.")
@click.option("--seeds", type=int, default=3, show_default=True, help="Runs: seeds 0..K-1.")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@click.option(
    "--plot",
    type=click.Path(path_type=Path, file_okay=False),
    default=None,
    help="Folder for each driver's seed-0 run: its simlog and its path on the map (PNG).",
)
def drive_command(
    model: Path, map_name: str, minutes: float, seeds: int, as_json: bool, plot: Path | None
) -> None:
    """Closed loop: MODEL (a `bench train -o` folder) drives the simulator, against the expert."""
    from studkit.bench.drive import constant_policy, drive, load_policy, scores_json, scores_table
    from studkit.profiles import load_profile
    from studkit.sim import load_map
    from studkit.sim.plot_map import plot_map
    from studkit.sim.run import SimRun
    from studkit.sim.simlog import read_simlog_data, write_simlog

    if seeds < 1:
        raise UsageError("--seeds must be at least 1")
    name, policy = load_policy(model)
    sim_map = load_map(map_name)
    profile = load_profile("p3dx")
    seed0: dict[str, SimRun] = {}

    def keep(driver: str, seed: int, run: SimRun) -> None:
        if seed == 0:
            seed0[driver] = run

    drivers = {name: policy, "expert": None, "constant-0": constant_policy}
    scores = drive(sim_map, profile, drivers, minutes=minutes, seeds=range(seeds), on_run=keep)
    click.echo(scores_json(scores) if as_json else scores_table(scores))
    if plot is not None:
        for driver, run in seed0.items():
            stem = plot / f"drive-{driver.replace(':', '_').replace('/', '_')}"
            log = write_simlog(run, stem.with_suffix(".jsonl"))
            png = plot_map(sim_map, stem.with_suffix(".png"), log=read_simlog_data(log))
            click.echo(f"wrote {log} and {png}", err=True)
