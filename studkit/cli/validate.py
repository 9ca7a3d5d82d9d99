"""`studkit validate DIR|URL|BAG...`: prove a dataset is what it claims, or report recordings'
sync.

A dataset is a local folder holding dataset.json or the URL of one (`s3://...`,
`hf://datasets/NS/NAME@REV`, `file://...`; read in place). click.Path would fold the `//` of a
URL, so the arguments are taken as strings and every non-URL becomes a Path. The checks are
:mod:`studkit.validate` (datasets) and :mod:`studkit.validate.recordings` (recordings); this
module sorts the arguments and prints the results.
"""

from __future__ import annotations

import json
from pathlib import Path, PurePosixPath

import click

from studkit.cli.options import auto_profile, auto_profile_options, resolve_profile
from studkit.errors import UsageError
from studkit.format.layout import DATASET_JSON
from studkit.recording import SampleOptions
from studkit.samples import SyncMethod
from studkit.sources.base import TimeSource
from studkit.sources.discover import READER_BY_SUFFIX
from studkit.store import Location, is_url, shown


def _validate_dir(root: Path | Location, as_json: bool) -> int:
    from studkit.validate import validate_dataset

    report = validate_dataset(root)
    where = shown(root)
    if as_json:
        click.echo(json.dumps(report.to_dict(), indent=2))
    else:
        for f in report.findings:
            click.echo(str(f))
        status = "valid" if report.ok else "INVALID"
        click.echo(f"{where}: {status} ({report.summary_line()})")
    return 0 if report.ok else 1


def _validate_recordings(
    inputs: list[Path | str],
    options: SampleOptions,
    profile_args: tuple[str | None, str | None, str | None],
    as_json: bool,
) -> int:
    from studkit.validate.recordings import validate_recordings

    name, sonar_topic, cmd_topic = profile_args
    chosen = name or auto_profile(inputs)  # as `convert` chooses
    entries = validate_recordings(inputs, resolve_profile(chosen, sonar_topic, cmd_topic), options)
    code = 0 if all(e["instances"] > 0 for e in entries) else 1
    if as_json:
        click.echo(json.dumps(entries, indent=2))
        return code
    for e in entries:
        b = e["sync_bias"]
        rej = ", ".join(f"{k} {v}" for k, v in e["rejected"].items() if v) or "none"
        click.echo(
            f"{e['file']}: scans {e['scans_read']}, accepted {e['accepted']}, rejected: {rej}"
        )
        if b["count"]:
            click.echo(
                f"  sync bias (s): min {b['min']:+.4f}  median {b['median']:+.4f}  "
                f"p95 |bias| {b['p95_abs']:.4f}  max {b['max']:+.4f}"
            )
        click.echo(f"  segments {e['segments']}, instances {e['instances']}")
    return code


@click.command("validate")
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@auto_profile_options
@click.option("--time-source", type=click.Choice([t.value for t in TimeSource]), default="header")
@click.option("--sync", type=click.Choice([s.value for s in SyncMethod]), default="nearest")
@click.option("--tolerance", type=float, default=0.1)
@click.pass_context
def command(
    ctx: click.Context,
    inputs: tuple[str, ...],
    as_json: bool,
    profile_name: str | None,
    sonar_topic: str | None,
    cmd_topic: str | None,
    time_source: str,
    sync: str,
    tolerance: float,
) -> None:
    """Check a dataset folder or URL (exit 1 on any violation), or report recordings' sync bias."""
    from studkit.resolve import resolve_source

    datasets: list[Path | Location] = []
    paths: list[Path | str] = []
    for item in inputs:
        if is_url(item) and PurePosixPath(item).suffix in READER_BY_SUFFIX:
            paths.append(item)  # one recording behind a URL (s3://bucket/bags/r1.bag)
        elif is_url(item):
            datasets.append(resolve_source(item))
        elif (Path(item) / DATASET_JSON).is_file():
            datasets.append(Path(item))
        else:
            paths.append(Path(item))
    if datasets and paths:
        msg = "give either dataset folders or recordings, not both"
        raise UsageError(msg)
    if datasets:
        codes = [_validate_dir(p, as_json) for p in datasets]
        ctx.exit(max(codes))
    options = SampleOptions(
        time_source=TimeSource(time_source), sync=SyncMethod(sync), tolerance=tolerance
    )
    ctx.exit(_validate_recordings(paths, options, (profile_name, sonar_topic, cmd_topic), as_json))
