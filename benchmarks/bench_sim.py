"""Benchmark the sonar simulator: ticks per second on the bundled corridor map, one core.

Runs the expert (recovery 0.2) for `--minutes` of simulated time on the bundled map with the
p3dx profile's 16 sonars, and reports the map (walls, scenes), the rays cast per tick, the walls
the grid cull leaves per tick, ticks per second (wall clock and CPU), the wall time of one
simulated hour (measured with `--hour`, else projected), the same with pedestrians, and the
cost of one sonar sweep alone. The CPU time equal to the wall time shows it ran on one core.

Target: at least 5,000 ticks/s, i.e. an hour of driving (36,000 ticks) in under 8 s.

    python benchmarks/bench_sim.py [--minutes 10] [--pedestrians 8] [--hour] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from machine import cpu_model

from studkit.profiles import load_profile
from studkit.sim.geometry import WallGrid, WallSet
from studkit.sim.maps import load_map
from studkit.sim.run import SONAR_CELL_M, simulate
from studkit.sim.sonar import SonarArray

TARGET_TICKS_PER_S = 5_000
HOUR_TICKS = 36_000


def timed_run(minutes: float, *, pedestrians: int, seed: int) -> dict[str, Any]:
    """Simulate and time one run (wall clock and this process's CPU time)."""
    profile = load_profile("p3dx")
    sim_map = load_map("corridor")
    t0, c0 = time.perf_counter(), time.process_time()
    run = simulate(
        sim_map, profile, minutes=minutes, seed=seed, recovery=0.2, pedestrians=pedestrians
    )
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    ticks = len(run)
    return {
        "minutes": minutes,
        "pedestrians": pedestrians,
        "ticks": ticks,
        "wall_s": round(wall, 3),
        "cpu_s": round(cpu, 3),
        "ticks_per_s": round(ticks / wall, 1),
        "hour_wall_s": round(HOUR_TICKS / (ticks / wall), 2),
        "collisions": int(run.collision.sum()),
        "recovery_fraction": round(float(run.recovery.mean()), 4),
        "poses": run.pose,
    }


def walls_per_tick(poses: np.ndarray[Any, np.dtype[np.float64]]) -> float:
    """Mean number of walls the sonar grid hands the ray caster along the driven path."""
    sim_map = load_map("corridor")
    sonar = SonarArray.from_profile(load_profile("p3dx"))
    grid = WallGrid(WallSet.from_segments(sim_map.walls), SONAR_CELL_M, sonar.reach)
    return float(np.mean([len(grid.near(float(x), float(y))) for x, y, _ in poses.tolist()]))


def sweep_cost(poses: np.ndarray[Any, np.dtype[np.float64]], repeat: int = 3) -> float:
    """Microseconds of one 16-sonar sweep (cull + cast) at poses of the run."""
    sim_map = load_map("corridor")
    sonar = SonarArray.from_profile(load_profile("p3dx"))
    grid = WallGrid(WallSet.from_segments(sim_map.walls), SONAR_CELL_M, sonar.reach)
    sample = poses[:: max(1, len(poses) // 2000)].tolist()
    for x, y, th in sample:  # warm the grid's cache
        sonar.echoes(x, y, th, grid.near(x, y))
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for x, y, th in sample:
            sonar.echoes(x, y, th, grid.near(x, y))
        best = min(best, (time.perf_counter() - t0) / len(sample))
    return best * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--pedestrians", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hour", action="store_true", help="also time a full simulated hour")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args(argv)

    sim_map = load_map("corridor")
    profile = load_profile("p3dx")
    sonar = SonarArray.from_profile(profile)
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"machine   {cpu_model()}, nproc {os.cpu_count()} (affinity {affinity})")
    print(f"python    {platform.python_version()}, numpy {np.__version__}")
    print(
        f"map       {sim_map.name}: {sim_map.n_walls} walls, {len(sim_map.scenes)} scenes; "
        f"{sonar.n} sonars x {sonar.model.rays} rays = {sonar.rays_per_tick} rays per tick"
    )
    main_run = timed_run(args.minutes, pedestrians=0, seed=args.seed)
    wpt = walls_per_tick(main_run["poses"])
    print(
        f"cull      {wpt:.1f} walls per tick on average ({SONAR_CELL_M} m grid cells), "
        f"{wpt * sonar.rays_per_tick:.0f} ray-wall pairs per tick"
    )
    print(f"sweep     {sweep_cost(main_run['poses']):.1f} us per 16-sonar sweep")
    results: dict[str, Any] = {
        "cpu": cpu_model(),
        "nproc": os.cpu_count(),
        "walls": sim_map.n_walls,
        "scenes": len(sim_map.scenes),
        "rays_per_tick": sonar.rays_per_tick,
        "walls_per_tick": round(wpt, 1),
    }
    runs = [("expert", main_run)]
    if args.pedestrians:
        runs.append(
            (
                f"+{args.pedestrians} ped",
                timed_run(args.minutes, pedestrians=args.pedestrians, seed=args.seed),
            )
        )
    if args.hour:
        runs.append(("hour", timed_run(60.0, pedestrians=0, seed=args.seed)))
    ok = True
    for name, r in runs:
        r.pop("poses")
        hour = "measured" if r["minutes"] == 60.0 else "projected"
        print(
            f"{name:<9} {r['ticks']} ticks in {r['wall_s']:.2f} s (cpu {r['cpu_s']:.2f} s): "
            f"{r['ticks_per_s']:,.0f} ticks/s; one hour {r['hour_wall_s']:.2f} s ({hour}); "
            f"{r['collisions']} collisions, {100 * r['recovery_fraction']:.1f} % recovery"
        )
        results[name] = r
        if r["pedestrians"] == 0:
            ok = ok and r["ticks_per_s"] >= TARGET_TICKS_PER_S
    verdict = "meets" if ok else "MISSES"
    print(f"target    {TARGET_TICKS_PER_S:,} ticks/s without pedestrians: {verdict} it")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
