"""Closed-loop driving: a trained model steers the simulated robot at 10 Hz.

The model sees what it was trained on: the segment's newest readings as the loader's view (the
same `ViewSpec`), padded at the start of a segment by repeating the oldest reading. It is scored
against the expert and the constant-0 baseline on the same map, seeds and minutes: collisions per
km, distance before the first collision, scenes passed, and smoothness (mean |Δangular| per tick).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from studkit.bench._torch import require_torch
from studkit.bench.models import build_model, resolve_model
from studkit.errors import UsageError
from studkit.profiles import Profile
from studkit.sim.maps import SimMap
from studkit.sim.run import POLICY_HISTORY, Policy, SimOptions, SimRun, simulate_with
from studkit.views import ViewSpec

F64 = np.ndarray[Any, np.dtype[np.float64]]


@dataclass(frozen=True)
class DriveScore:
    """One driver's closed-loop figures over all seeds."""

    driver: str
    minutes: float
    distance_m: float
    collisions: int
    collisions_per_km: float
    distance_before_first_collision_m: float | None
    scenes_passed: int
    smoothness: float
    """Mean |Δangular| per tick (rad/s), within segments."""


def load_policy(folder: Path) -> tuple[str, Policy]:
    """A policy from a `studkit bench train` run folder (results.json + checkpoint.pt)."""
    torch = require_torch()
    results = folder / "results.json"
    if not results.is_file():
        msg = f"{folder}: no results.json; pass a folder written by `studkit bench train -o`"
        raise UsageError(msg)
    info = json.loads(results.read_text("utf-8"))
    entry = resolve_model(info["model"], view=info["view"], length=int(info["length"]))
    model = build_model(entry, tuple(info["input_shape"]))
    checkpoint = folder / "checkpoint.pt"
    if checkpoint.is_file():
        model.load_state_dict(torch.load(checkpoint, weights_only=True))
    elif entry.trainable:
        msg = f"{folder}: no checkpoint.pt; the run trained no epoch (train with --epochs >= 1)"
        raise UsageError(msg)
    model.eval()
    spec = ViewSpec.create(info["view"], length=int(info["length"]), normalize=entry.normalize)
    spec.check_instance_length(POLICY_HISTORY)

    def policy(history: F64) -> float:
        window = np.empty((1, POLICY_HISTORY, history.shape[1]), dtype=np.float32)
        pad = POLICY_HISTORY - history.shape[0]
        window[0, :pad] = history[0]
        window[0, pad:] = history
        with torch.no_grad():
            return float(model(torch.from_numpy(spec.apply(window))).reshape(-1)[0])

    return str(info["model"]), policy


def constant_policy(_history: F64) -> float:
    """The constant-0 baseline: never turn."""
    return 0.0


def score(driver: str, runs: Sequence[SimRun]) -> DriveScore:
    """Closed-loop figures of one driver's runs (one per seed)."""
    distance = 0.0
    collisions = 0
    first: float | None = None
    scenes: set[int] = set()
    deltas: list[F64] = []
    minutes = 0.0
    for run in runs:
        dt = 1.0 / run.profile.rate_hz
        minutes += len(run) * dt / 60.0
        moved = np.where(run.collision, 0.0, run.linear * dt)
        hits = np.flatnonzero(run.collision)
        if first is None and hits.size:
            first = distance + float(moved[: hits[0]].sum())
        distance += float(moved.sum())
        collisions += int(hits.size)
        scenes.update(int(s) for s in np.unique(run.scene) if s >= 0)
        same = run.segment[1:] == run.segment[:-1]
        deltas.append(np.abs(np.diff(run.angular))[same])
    d = np.concatenate(deltas) if deltas else np.zeros(0)
    return DriveScore(
        driver=driver,
        minutes=round(minutes, 3),
        distance_m=round(distance, 3),
        collisions=collisions,
        collisions_per_km=round(collisions / (distance / 1000.0), 3) if distance else 0.0,
        distance_before_first_collision_m=None if first is None else round(first, 3),
        scenes_passed=len(scenes),
        smoothness=round(float(d.mean()), 5) if d.size else 0.0,
    )


def drive(
    sim_map: SimMap,
    profile: Profile,
    drivers: dict[str, Policy | None],
    *,
    minutes: float,
    seeds: Sequence[int],
    on_run: Callable[[str, int, SimRun], None] | None = None,
) -> list[DriveScore]:
    """Each driver (None = the expert) over the same seeds and minutes, without recovery."""
    out = []
    for name, policy in drivers.items():
        runs = []
        for seed in seeds:
            options = SimOptions(minutes=minutes, seed=seed, recovery=0.0, policy=policy)
            run = simulate_with(sim_map, profile, options)
            if on_run is not None:
                on_run(name, seed, run)
            runs.append(run)
        out.append(score(name, runs))
    return out


def scores_table(scores: Sequence[DriveScore]) -> str:
    """A markdown table of the scores."""
    head = (
        "| driver | minutes | distance (m) | collisions | per km | m before first | scenes "
        "| mean abs dangular |\n|---|---|---|---|---|---|---|---|\n"
    )

    def first(s: DriveScore) -> str:
        d = s.distance_before_first_collision_m
        return "no collision" if d is None else f"{d:.1f}"

    rows = [
        f"| {s.driver} | {s.minutes:g} | {s.distance_m:.1f} | {s.collisions} | "
        f"{s.collisions_per_km:.2f} | {first(s)} | {s.scenes_passed} | {s.smoothness:.4f} |"
        for s in scores
    ]
    return head + "\n".join(rows)


def scores_json(scores: Sequence[DriveScore]) -> str:
    return json.dumps([asdict(s) for s in scores], indent=2)
