"""`studkit plot DATASET` (instances as the paper's Fig. 4 / Fig. 5) and `studkit plot-map MAP`."""

from __future__ import annotations

from pathlib import Path

import click

from studkit.errors import UsageError


@click.command("plot")
@click.argument("dataset")
@click.option("--instance", "instances", multiple=True, help="Instance id (repeatable).")
@click.option("--random", "random_k", type=int, default=None, help="Draw K instances at random.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of --random.")
@click.option(
    "--view",
    type=click.Choice(["2d", "3d"]),
    default="2d",
    show_default=True,
    help="2d: time x sensor image with the angular velocity (Fig. 4); 3d: three slices (Fig. 5).",
)
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="PNG file.")
def command(
    dataset: str,
    instances: tuple[str, ...],
    random_k: int | None,
    seed: int,
    view: str,
    output: Path,
) -> None:
    """Draw instances of a dataset (three random ones unless --instance or --random)."""
    from studkit.sim.plot_instances import PlotView, plot_instances, read_instances

    if instances and random_k is not None:
        raise UsageError("pass --instance or --random, not both")
    rows = read_instances(dataset, ids=list(instances) or None, random=random_k, seed=seed)
    plot_instances(rows, output, view=PlotView(view))
    click.echo(f"wrote {output} ({len(rows.ids)} instance(s), {view})")


@click.command("plot-map")
@click.argument("map_name", metavar="MAP")
@click.option(
    "--log",
    "log_path",
    type=click.Path(path_type=Path),
    default=None,
    help="A simlog whose path to draw.",
)
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="PNG file.")
def map_command(map_name: str, log_path: Path | None, output: Path) -> None:
    """Draw a map (bundled name or ARIA .map file): walls, scenes, route, and a driven path."""
    from studkit.sim.maps import load_map
    from studkit.sim.plot_map import plot_map
    from studkit.sim.simlog import read_simlog_data

    sim_map = load_map(map_name)
    log = read_simlog_data(log_path) if log_path is not None else None
    plot_map(sim_map, output, log=log)
    click.echo(f"wrote {output}")
