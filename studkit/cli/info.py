"""`studkit info DIR|NAME|URL`: summarise a dataset (a URL's dataset.json is all that is read)."""

from __future__ import annotations

import json

import click

from studkit.format.metadata import read_metadata


@click.command("info")
@click.argument("source")
@click.option("--json", "as_json", is_flag=True, help="Print dataset.json.")
def command(source: str, as_json: bool) -> None:
    """Name, version, profile, splits and counts of a dataset folder, name or URL."""
    from studkit.resolve import resolve_source
    from studkit.store import shown

    root = resolve_source(source)
    meta = read_metadata(root)
    where = shown(root)
    if as_json:
        click.echo(json.dumps(meta, indent=2))
        return
    c = meta["counts"]
    p = meta["profile"]
    click.echo(f"{meta['name']} {meta['version']}  ({where})")
    click.echo(
        f"  format {meta['format']['version']}, written by studkit {meta['studkit_version']}"
        f" at {meta['created']}"
    )
    click.echo(f"  profile {p['name']}: {len(p['sensors'])} sensors at {p['rate_hz']} Hz")
    click.echo(
        f"  instances of {meta['instance']['length']} samples, stride {meta['instance']['stride']}"
    )
    click.echo(f"  split {meta['split']['method']} (seed {meta['split']['seed']})")
    for split, s in meta["splits"].items():
        size = sum(sh["bytes"] for sh in s["shards"])
        click.echo(
            f"    {split:<10} {s['rows']:>8} instances  {len(s['shards'])} shard(s)  {size:,} bytes"
        )
    click.echo(
        f"  sources {len(meta['sources'])}; scans read {c['scans_read']}, "
        f"accepted {c['accepted']}, "
        f"dropped for leakage {c['dropped_for_leakage']}"
    )
