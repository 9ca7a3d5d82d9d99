"""Closed-loop driving: the simulator's policy hook, the scores, and `studkit bench drive`.

The scores are checked against figures computed here from the runs' own arrays; the policy hook
against what a policy is shown (the centre distances the simulator measured, oldest first).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from legacy import run
from test_bench_cli import make_sim_dataset

from studkit.bench.drive import constant_policy, score
from studkit.profiles import load_profile
from studkit.sim import load_map
from studkit.sim.run import POLICY_HISTORY, SimOptions, simulate_with


def test_policy_sees_the_segments_centre_distances_and_steers() -> None:
    profile = load_profile("p3dx")
    seen: list[np.ndarray[Any, Any]] = []

    def policy(history: np.ndarray[Any, Any]) -> float:
        seen.append(history.copy())
        return 0.3  # a steady left turn

    options = SimOptions(minutes=0.5, seed=1, recovery=0.0, policy=policy)
    result = simulate_with(load_map("corridor"), profile, options)
    assert len(seen) == len(result)
    ranges = result.ranges
    for k, history in enumerate(seen[:60]):
        segment_start = int(np.flatnonzero(result.segment == result.segment[k])[0])
        first = max(segment_start, k - POLICY_HISTORY + 1)
        np.testing.assert_allclose(history, ranges[first : k + 1])
    ok = ~result.collision
    np.testing.assert_allclose(result.angular[ok], 0.3)
    np.testing.assert_allclose(result.linear[ok], options.speed)


def test_scores_from_the_runs_arrays() -> None:
    profile = load_profile("p3dx")
    sim_map = load_map("corridor")
    straight = simulate_with(
        sim_map, profile, SimOptions(minutes=3.0, seed=0, recovery=0.0, policy=constant_policy)
    )
    expert = simulate_with(sim_map, profile, SimOptions(minutes=3.0, seed=0, recovery=0.0))
    s = score("constant-0", [straight])
    e = score("expert", [expert])
    hits = np.flatnonzero(straight.collision)
    assert hits.size > 0, "driving straight down the corridor loop must hit a wall"
    moved = np.where(straight.collision, 0.0, straight.linear * 0.1)
    assert s.collisions == hits.size
    assert s.distance_m == pytest.approx(moved.sum(), abs=1e-3)
    assert s.distance_before_first_collision_m == pytest.approx(moved[: hits[0]].sum(), abs=1e-3)
    assert s.collisions_per_km == pytest.approx(hits.size / (moved.sum() / 1000), rel=1e-3)
    assert e.collisions == 0 and e.distance_before_first_collision_m is None
    same = expert.segment[1:] == expert.segment[:-1]
    assert e.smoothness == pytest.approx(np.abs(np.diff(expert.angular))[same].mean(), abs=1e-5)
    assert e.scenes_passed == len({int(i) for i in expert.scene if i >= 0})


def test_bench_drive_command(tmp_path: Path) -> None:
    pytest.importorskip("torch")
    dataset = make_sim_dataset(tmp_path / "data")
    model = tmp_path / "mlp"
    trained = run(
        "bench", "train", dataset, "--model", "mlp", "--epochs", "1", "--quick", "-o", model
    )
    assert trained.exit_code == 0, trained.output
    out = run(
        "bench",
        "drive",
        model,
        "--minutes",
        "0.5",
        "--seeds",
        "1",
        "--json",
        "--plot",
        tmp_path / "plots",
    )
    assert out.exit_code == 0, out.output
    scores = json.loads(out.stdout)
    assert [s["driver"] for s in scores] == ["mlp", "expert", "constant-0"]
    assert all(s["minutes"] == pytest.approx(0.5) for s in scores)
    assert (tmp_path / "plots" / "drive-mlp.png").stat().st_size > 0
    missing = run("bench", "drive", tmp_path / "nothing-here")
    assert missing.exit_code == 2
    assert "results.json" in missing.stderr
