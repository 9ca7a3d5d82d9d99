"""`studkit simulate -o OUT`: drive the sonar simulator and write a simlog or a ROS bag."""

from __future__ import annotations

import math
from pathlib import Path

import click

from studkit.cli.options import profile_options, resolve_profile
from studkit.errors import OutputExistsError, UsageError

FORMATS = ("simlog", "ros1", "ros2-mcap", "ros2-sqlite3")


def _pose(text: str) -> tuple[float, float, float]:
    """`x,y,deg` as (x, y, theta in radians)."""
    try:
        x, y, deg = (float(v) for v in text.split(","))
    except ValueError:
        msg = f"--start {text!r}: expected X,Y,DEG like 1.5,0,90"
        raise UsageError(msg) from None
    return x, y, math.radians(deg)


@click.command("simulate")
@click.option(
    "--map",
    "map_name",
    default="corridor",
    show_default=True,
    help="Bundled map name or an ARIA .map file.",
)
@click.option(
    "--minutes",
    type=float,
    default=None,
    help="Simulated minutes [default: 10; a replay replays its whole file].",
)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--recovery",
    type=float,
    default=0.2,
    show_default=True,
    help="Fraction of episodes that start with a mistake to recover from.",
)
@click.option("--pedestrians", type=int, default=0, show_default=True, help="Moving people.")
@click.option(
    "--driver", type=click.Choice(["expert", "replay"]), default="expert", show_default=True
)
@click.option(
    "--replay",
    "replay_path",
    type=click.Path(path_type=Path),
    default=None,
    help="Commands to replay: a simlog or a CSV of t,linear,angular.",
)
@click.option(
    "--start",
    default=None,
    metavar="X,Y,DEG",
    help="Start pose in metres and degrees [default: the map's RobotHome, else its route].",
)
@click.option("--speed", type=float, default=0.4, show_default=True, help="Linear velocity, m/s.")
@click.option(
    "--noise", type=float, default=0.01, show_default=True, help="Sonar noise std, metres."
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(FORMATS),
    default="simlog",
    show_default=True,
    help="A JSON Lines simlog, or a bag with the robot's topics.",
)
@profile_options
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path),
    required=True,
    help="Output file (a folder for ROS2 bags).",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing output.")
def command(
    map_name: str,
    minutes: float | None,
    seed: int,
    recovery: float,
    pedestrians: int,
    driver: str,
    replay_path: Path | None,
    start: str | None,
    speed: float,
    noise: float,
    fmt: str,
    profile_name: str,
    sonar_topic: str | None,
    cmd_topic: str | None,
    output: Path,
    overwrite: bool,
) -> None:
    """Simulate a Pioneer driving the corridor map and record its sonars and commands."""
    from studkit.sim.bags import write_sim_bag
    from studkit.sim.drivers import DriverKind
    from studkit.sim.maps import load_map
    from studkit.sim.run import SimOptions, simulate_with
    from studkit.sim.simlog import write_simlog
    from studkit.sim.sonar import SonarModel
    from studkit.sources.bagwriter import BagFormat

    if output.exists() and not overwrite:
        msg = f"{output} exists; pass --overwrite to replace it"
        raise OutputExistsError(msg)
    kind = DriverKind(driver)
    if minutes is None and kind is DriverKind.EXPERT:
        minutes = 10.0
    profile = resolve_profile(profile_name, sonar_topic, cmd_topic)
    options = SimOptions(
        minutes=minutes,
        seed=seed,
        recovery=recovery,
        pedestrians=pedestrians,
        driver=kind,
        replay=replay_path,
        speed=speed,
        sonar=SonarModel(noise_std=noise),
        start=_pose(start) if start is not None else None,
    )
    sim_map = load_map(map_name)
    run = simulate_with(sim_map, profile, options)
    if fmt == "simlog":
        write_simlog(run, output)
    else:
        write_sim_bag(run, output, BagFormat(fmt))
    names = {n for n in run.scene_names if n}
    click.echo(
        f"simulated {len(run)} ticks ({len(run) / profile.rate_hz / 60:.1f} min) on "
        f"{sim_map.name}: {int(run.segment.max()) + 1} segment(s), "
        f"{int(run.collision.sum())} collision(s), {100 * run.recovery.mean():.1f} % recovery, "
        f"{len(names)}/{len(sim_map.scenes)} scenes -> {output}"
    )
