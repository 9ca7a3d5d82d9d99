"""`make demo`: the whole pipeline on the embedded default, on a bare machine.

Simulates a few minutes on the bundled corridor map (once as a ROS1 bag, once as a simulator
log), converts both into one dataset, validates it, loads the 3-D view, and draws a few instances
and the driven path. Everything lands under `out/demo/`.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

from studkit.convert import ConvertOptions, convert
from studkit.loader import load
from studkit.profiles import load_profile
from studkit.recording import SampleOptions
from studkit.sim import load_map, read_simlog_data, simulate, write_sim_bag, write_simlog
from studkit.sim.plot_instances import PlotView, plot_instances, read_instances
from studkit.sim.plot_map import plot_map
from studkit.sources.bagwriter import BagFormat
from studkit.splits import SplitSettings
from studkit.validate import validate_dataset

MINUTES = 4.0


def main(out: Path = Path("out/demo")) -> int:
    """Simulate, convert, validate, load, plot; print what each step produced and where."""
    t0 = time.perf_counter()
    profile = load_profile("p3dx")
    corridor = load_map("corridor")
    shutil.rmtree(out, ignore_errors=True)
    recordings = out / "recordings"
    recordings.mkdir(parents=True)

    bag_run = simulate(corridor, profile, minutes=MINUTES, seed=7)
    bag = write_sim_bag(bag_run, recordings / "corridor-seed7.bag", BagFormat.ROS1)
    log_run = simulate(corridor, profile, minutes=MINUTES, seed=8, recovery=0.3)
    log = write_simlog(log_run, recordings / "corridor-seed8.jsonl")
    print(
        f"1. simulated  {MINUTES:g} min twice on '{corridor.name}' ({len(corridor.scenes)} scenes)"
    )
    print(f"     ROS1 bag       {bag} ({bag.stat().st_size:,} bytes)")
    print(f"     simulator log  {log} ({log.stat().st_size:,} bytes)")

    result = convert(
        [recordings],
        out / "datasets" / "stud-demo" / "1.0.0",
        ConvertOptions(
            profile=profile,
            name="stud-demo",
            samples=SampleOptions(domain="sim"),  # the bag, too, came from the simulator
            split=SplitSettings(block_size=200),
        ),
    )
    c = result.meta["counts"]
    print(
        f"2. converted  {result.path}: {c['instances']} instances {c['instances_per_split']}, "
        f"{c['dropped_for_leakage']} dropped at split borders"
    )

    report = validate_dataset(result.path)
    print(f"3. validated  {'OK' if report.ok else 'INVALID'} ({report.summary_line()})")
    for f in report.findings:
        print(f"     {f}")

    ds = load(result.path, view="3d", split="train")
    x, y = next(iter(ds.batches(batch_size=256)))
    print(
        f"4. loaded     3-D view: {len(ds)} train instances, batch x {x.shape} {x.dtype}, "
        f"y {y.shape}; x in [{x.min():.2f}, {x.max():.2f}] m"
    )

    figures = out / "figures"
    figures.mkdir()
    rows = read_instances(result.path, random=3, seed=0)
    pictures = [
        plot_instances(rows, figures / "instances-2d.png", view=PlotView.TWO_D),
        plot_instances(rows, figures / "instances-3d.png", view=PlotView.THREE_D),
        plot_map(corridor, figures / "driven-path.png", log=read_simlog_data(log)),
    ]
    print("5. plotted    " + "\n             ".join(str(p) for p in pictures))
    print(f"done in {time.perf_counter() - t0:.1f} s; everything is under {out}/")
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
