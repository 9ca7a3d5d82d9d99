"""Train one model on a dataset's train split, early-stopped on validation R²_M, tested once.

Adam on the MSE loss; batches come from :meth:`StudDataset.batches` (or :meth:`take` on a seeded
subset with `max_train`), so only the newest samples the view needs are ever held, never the
whole 3-D view. Seeded and deterministic on CPU (`torch.use_deterministic_algorithms`, fixed
thread count). Each run writes `results.json`, `results.csv` and `checkpoint.pt` (the best
weights) into its folder.
"""

from __future__ import annotations

import csv
import json
import os
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from studkit import metrics
from studkit.bench._torch import require_torch, seed_everything
from studkit.bench.models import ModelEntry, build_model, count_parameters
from studkit.errors import UsageError
from studkit.format.metadata import read_metadata
from studkit.loader import StudDataset, load, resolve_dataset

__all__ = ["RunResult", "TrainConfig", "fit", "open_splits", "predict", "require_regression", "run"]

F32 = npt.NDArray[np.float32]
I64 = npt.NDArray[np.int64]


@dataclass(frozen=True)
class TrainConfig:
    """Options of one training run."""

    epochs: int = 100
    patience: int = 5
    batch_size: int = 128
    lr: float | None = None
    """Adam's learning rate; None takes the model's (1e-3 MLP, 1e-4 MPilotNet)."""
    seed: int = 0
    threads: int | None = None
    """torch threads; None = the CPU count."""
    max_train: int | None = None
    """Train on a seeded subset of this many train instances (quick runs)."""
    max_eval: int | None = None
    """Evaluate on the first this many validation / test instances (quick runs)."""
    progress: bool = True

    def __post_init__(self) -> None:
        if self.epochs < 0 or self.patience < 1 or self.batch_size < 1:
            msg = "epochs must be >= 0, patience and batch size >= 1"
            raise UsageError(msg)


@dataclass
class RunResult:
    """What one run did and measured."""

    model: str
    view: str
    length: int
    input_shape: list[int]
    parameters: int
    dataset: dict[str, Any]
    seed: int
    lr: float
    epochs: int
    best_epoch: int
    seconds: float
    validation: dict[str, float]
    test: dict[str, float]
    history: list[dict[str, float]] = field(default_factory=list)
    folder: str | None = None


def require_regression(meta: dict[str, Any], where: Path) -> None:
    """Refuse a class-labelled dataset: the benchmark regresses the angular velocity."""
    labels = meta.get("labels", {})
    if labels.get("kind") == "classes":
        msg = (
            f"dataset {where} is class-labelled ({', '.join(labels.get('classes', []))}); "
            "the benchmark regresses angular velocity — score a classifier with "
            "studkit.metrics.accuracy / macro_f1 instead"
        )
        raise UsageError(msg)


def open_splits(
    dataset: str | os.PathLike[str], view: str, length: int, normalize: str | None = None
) -> dict[str, StudDataset]:
    """train / validation / test of a regression dataset in one view."""
    root = resolve_dataset(dataset)
    require_regression(read_metadata(root), root)
    splits: dict[str, StudDataset] = {}
    for name in ("train", "validation", "test"):
        ds = load(root, view=view, split=name, length=length, normalize=normalize, target="angular")
        if len(ds) == 0:
            msg = f"dataset {ds.path} has no {name} instances; the benchmark needs all three splits"
            raise UsageError(msg)
        splits[name] = ds
    return splits


def _subset(n: int, limit: int | None, seed: int) -> I64 | None:
    if limit is None or limit >= n:
        return None
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n, size=limit, replace=False)).astype(np.int64)


def _train_batches(
    ds: StudDataset, subset: I64 | None, batch_size: int, seed: int
) -> Iterator[tuple[F32, npt.NDArray[Any]]]:
    if subset is None:
        yield from ds.batches(batch_size, shuffle=True, seed=seed)
        return
    order = np.random.default_rng(seed).permutation(subset)
    for a in range(0, len(order), batch_size):
        yield ds.take(order[a : a + batch_size])


def predict(model: Any, ds: StudDataset, limit: int | None = None, batch_size: int = 256) -> F32:
    """Predictions for the first `limit` (default all) instances of `ds`, in order."""
    torch = require_torch()
    n = len(ds) if limit is None else min(limit, len(ds))
    out = np.empty(n, dtype=np.float32)
    model.eval()
    with torch.no_grad():
        for a in range(0, n, batch_size):
            x, _ = ds.take(np.arange(a, min(a + batch_size, n)))
            out[a : a + len(x)] = model(torch.from_numpy(x)).reshape(-1).numpy()
    return out


def _labels(ds: StudDataset, limit: int | None) -> F32:
    n = len(ds) if limit is None else min(limit, len(ds))
    _, y = ds.take(np.arange(n))
    return np.asarray(y, dtype=np.float32).reshape(-1)


def evaluate(model: Any, ds: StudDataset, limit: int | None = None) -> dict[str, float]:
    """rmse, mae, r2, r2_m of `model` on `ds` (R²_M with L = the samples the view reads)."""
    y = _labels(ds, limit)
    return metrics.regression_report(y, predict(model, ds, limit), ds.spec.samples, ds.n_sensors)


def fit(
    model: Any,
    train: StudDataset,
    validation: StudDataset,
    config: TrainConfig,
    lr: float,
    checkpoint: Path | None = None,
) -> tuple[int, int, list[dict[str, float]]]:
    """Train in place with early stopping on validation R²_M; returns epochs, best, history.

    The best weights (by validation R²_M, or R² when R²_M is undefined) are restored at the end.
    """
    torch = seed_everything(config.seed, config.threads or os.cpu_count() or 1)
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    loss_fn = torch.nn.MSELoss()
    subset = _subset(len(train), config.max_train, config.seed)
    best_score, best_epoch, stale = -np.inf, 0, 0
    best_state = {k: v.clone() for k, v in model.state_dict().items()}
    history: list[dict[str, float]] = []
    epochs = tqdm(range(1, config.epochs + 1), desc="epochs", disable=not config.progress)
    done = 0
    for epoch in epochs:
        model.train()
        total, count = 0.0, 0
        for x, y in _train_batches(train, subset, config.batch_size, config.seed * 100_003 + epoch):
            xt = torch.from_numpy(x)
            yt = torch.from_numpy(np.ascontiguousarray(y, dtype=np.float32)).reshape(-1)
            optimiser.zero_grad()
            loss = loss_fn(model(xt).reshape(-1), yt)
            loss.backward()
            optimiser.step()
            total += float(loss.item()) * len(x)
            count += len(x)
        scores = evaluate(model, validation, config.max_eval)
        score = scores["r2_m"] if np.isfinite(scores["r2_m"]) else scores["r2"]
        history.append({"epoch": float(epoch), "train_mse": total / max(count, 1), **scores})
        epochs.set_postfix(loss=f"{total / max(count, 1):.4f}", val_r2m=f"{score:.4f}")
        done = epoch
        if score > best_score:
            best_score, best_epoch, stale = score, epoch, 0
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
            if checkpoint is not None:
                torch.save(best_state, checkpoint)
        else:
            stale += 1
            if stale >= config.patience:
                break
    model.load_state_dict(best_state)
    return done, best_epoch, history


def run(
    entry: ModelEntry,
    dataset: str | os.PathLike[str],
    config: TrainConfig,
    *,
    view: str | None = None,
    length: int | None = None,
    out: Path | None = None,
    model_options: dict[str, Any] | None = None,
) -> tuple[RunResult, Any, dict[str, StudDataset]]:
    """Train `entry` on a dataset's train split and score it on validation and test.

    Returns the result, the trained model and the opened splits; writes the results files and
    the checkpoint into `out` when given.
    """
    view = view or entry.view
    length = length or entry.length
    splits = open_splits(dataset, view, length, entry.normalize)
    shape = splits["train"].x_shape
    seed_everything(config.seed, config.threads or os.cpu_count() or 1)
    model = build_model(entry, shape, **(model_options or {}))
    lr = config.lr if config.lr is not None else entry.lr
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    epochs, best = 0, 0
    history: list[dict[str, float]] = []
    if entry.trainable and config.epochs > 0 and count_parameters(model) > 0:
        ckpt = out / "checkpoint.pt" if out is not None else None
        epochs, best, history = fit(model, splits["train"], splits["validation"], config, lr, ckpt)
    elapsed = time.perf_counter() - start
    info = splits["train"].info
    result = RunResult(
        model=entry.name,
        view=view,
        length=length,
        input_shape=list(shape),
        parameters=count_parameters(model),
        dataset={
            "path": str(splits["train"].path),
            "name": info.get("name"),
            "version": info.get("version"),
            "split": info.get("split", {}),
            "rows": {k: len(v) for k, v in splits.items()},
        },
        seed=config.seed,
        lr=lr,
        epochs=epochs,
        best_epoch=best,
        seconds=round(elapsed, 3),
        validation=evaluate(model, splits["validation"], config.max_eval),
        test=evaluate(model, splits["test"], config.max_eval),
        history=history,
        folder=None if out is None else str(out),
    )
    if out is not None:
        write_results(result, out)
    return result, model, splits


def write_results(result: RunResult, out: Path) -> None:
    """results.json (everything) and results.csv (one row: run settings and metrics)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(asdict(result), indent=2, default=str) + "\n")
    row: dict[str, Any] = {
        "model": result.model,
        "view": result.view,
        "length": result.length,
        "parameters": result.parameters,
        "dataset": f"{result.dataset['name']}@{result.dataset['version']}",
        "seed": result.seed,
        "lr": result.lr,
        "epochs": result.epochs,
        "best_epoch": result.best_epoch,
    }
    for split in ("validation", "test"):
        scores = getattr(result, split)
        row.update({f"{split}_{k}": v for k, v in scores.items()})
    with (out / "results.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(row))
        writer.writeheader()
        writer.writerow(row)
