"""`studkit convert INPUT... [-o DIR]`: recordings to a dataset version.

INPUTs and `-o` are paths or fsspec URLs (`s3://bucket/bags/`); click.Path would fold the `//`
of a URL, so they are taken as strings and every non-URL becomes a Path.
"""

from __future__ import annotations

import sys

import click

from studkit.cli.options import auto_profile, auto_profile_options, path_or_url, resolve_profile
from studkit.convert import ConvertOptions, convert
from studkit.errors import UsageError
from studkit.executors import EXECUTORS
from studkit.format.shards import DEFAULT_MAX_SHARD_ROWS
from studkit.instances import DEFAULT_LENGTH
from studkit.recording import SampleOptions
from studkit.samples import SyncMethod
from studkit.sources.base import TimeSource
from studkit.splits import DEFAULT_BLOCK, SplitMethod, SplitSettings


def _ratios(text: str) -> tuple[float, float, float]:
    try:
        parts = tuple(float(p) for p in text.replace(":", ",").split(","))
    except ValueError as err:
        msg = f"--ratios {text!r}: expected three numbers like 0.8,0.1,0.1"
        raise UsageError(msg) from err
    if len(parts) != 3:
        msg = f"--ratios {text!r}: expected three numbers (train, validation, test)"
        raise UsageError(msg)
    return parts[0], parts[1], parts[2]


@click.command("convert")
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...")
@click.option(
    "-o",
    "--output",
    default=None,
    help="Dataset folder or URL (default: $STUDKIT_HOME/datasets/NAME/VERSION).",
)
@click.option("--name", default="stud", show_default=True, help="Dataset name.")
@click.option(
    "--version", "version", default="1.0.0", show_default=True, help="Data version (semver)."
)
@auto_profile_options
@click.option(
    "--time-source",
    type=click.Choice([t.value for t in TimeSource]),
    default="header",
    show_default=True,
    help="header.stamp when non-zero, else log time; or always log time.",
)
@click.option(
    "--sync",
    type=click.Choice([s.value for s in SyncMethod]),
    default="nearest",
    show_default=True,
    help="Nearest command in time, or latest command at or before.",
)
@click.option(
    "--tolerance",
    type=float,
    default=0.1,
    show_default=True,
    help="Largest |t_scan - t_cmd| accepted, seconds.",
)
@click.option(
    "--max-gap",
    type=float,
    default=None,
    help="Largest step inside a segment, seconds (default 1.5 / rate).",
)
@click.option("--instance-length", type=int, default=DEFAULT_LENGTH, show_default=True)
@click.option("--stride", type=int, default=1, show_default=True)
@click.option(
    "--domain",
    type=click.Choice(["real", "sim"]),
    default=None,
    help="Tag every instance with this domain (default: real for bags and CSV, sim for simlogs).",
)
@click.option(
    "--split",
    "split_method",
    type=click.Choice([m.value for m in SplitMethod]),
    default="block",
    show_default=True,
)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--ratios", default="0.8,0.1,0.1", show_default=True, help="train,validation,test")
@click.option(
    "--block-size",
    type=int,
    default=DEFAULT_BLOCK,
    show_default=True,
    help="Instances per block for --split block.",
)
@click.option("--max-shard-rows", type=int, default=DEFAULT_MAX_SHARD_ROWS, show_default=True)
@click.option(
    "--jobs",
    type=int,
    default=1,
    show_default=True,
    help="Recordings converted in parallel (local processes, or the CPUs of a local Ray).",
)
@click.option(
    "--executor",
    type=click.Choice(EXECUTORS),
    default="local",
    show_default=True,
    help="Where recordings convert: local processes, or Ray tasks (needs studkit[ray]).",
)
@click.option(
    "--address",
    default=None,
    help=(
        "Ray cluster to join with --executor ray: auto (RAY_ADDRESS or the local `ray start`) "
        "or HOST:PORT; default: start a local Ray with --jobs CPUs."
    ),
)
@click.option("--overwrite", is_flag=True, help="Replace an existing dataset version.")
@click.option(
    "--refresh",
    is_flag=True,
    help=(
        "Replace an existing version only if its instances and fields are unchanged (new card, "
        "metadata or shard layout); refused when the data differs: give a new --version."
    ),
)
@click.option(
    "--skip-bad", is_flag=True, help="List bad recordings in the report and convert the rest."
)
@click.option("--release-notes", default="", help="What changed in this version.")
def command(
    inputs: tuple[str, ...],
    output: str | None,
    name: str,
    version: str,
    profile_name: str | None,
    sonar_topic: str | None,
    cmd_topic: str | None,
    time_source: str,
    sync: str,
    tolerance: float,
    max_gap: float | None,
    instance_length: int,
    stride: int,
    domain: str | None,
    split_method: str,
    seed: int,
    ratios: str,
    block_size: int,
    max_shard_rows: int,
    jobs: int,
    executor: str,
    address: str | None,
    overwrite: bool,
    refresh: bool,
    skip_bad: bool,
    release_notes: str,
) -> None:
    """Convert recordings (ROS bags, simulator logs, legacy STUD CSV, UCI Wall-Following files;
    files or folders, searched recursively, local or fsspec URLs like s3://bucket/bags/) into a
    dataset."""
    sources = [path_or_url(i) for i in inputs]
    chosen = profile_name or auto_profile(sources)
    options = ConvertOptions(
        profile=resolve_profile(chosen, sonar_topic, cmd_topic),
        name=name,
        version=version,
        samples=SampleOptions(
            time_source=TimeSource(time_source),
            sync=SyncMethod(sync),
            tolerance=tolerance,
            max_gap=max_gap,
            length=instance_length,
            stride=stride,
            domain=domain,
        ),
        split=SplitSettings(
            method=SplitMethod(split_method),
            seed=seed,
            ratios=_ratios(ratios),
            block_size=block_size,
        ),
        max_shard_rows=max_shard_rows,
        jobs=jobs,
        executor=executor,
        address=address,
        overwrite=overwrite,
        refresh=refresh,
        skip_bad=skip_bad,
        release_notes=release_notes,
        progress=sys.stderr.isatty(),
    )
    target = None if output is None else path_or_url(output)
    result = convert(sources, target, options)
    c = result.meta["counts"]
    per = ", ".join(f"{k} {v}" for k, v in c["instances_per_split"].items())
    rejected = sum(c["rejected"].values())
    click.echo(
        f"wrote {result.where}: {c['instances']} instances ({per}) "
        f"from {len(result.meta['sources'])} "
        f"recording(s); scans read {c['scans_read']}, accepted {c['accepted']}, rejected {rejected}"
    )
    for s in result.skipped:
        click.echo(f"skipped {s.file}: {s.reason}", err=True)
