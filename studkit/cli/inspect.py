"""`studkit inspect BAG|URL...`: topics, types, counts, duration, and which profile fits.

A recording behind a URL (`s3://bucket/bags/r1.bag`, or a prefix of them) is fetched to a
temporary folder for the look, as `convert` fetches it."""

from __future__ import annotations

import json
from typing import Any

import click

from studkit.cli.options import path_or_url
from studkit.profiles import builtin_profiles, load_profile
from studkit.sources.discover import discover
from studkit.sources.fetch import local_copy
from studkit.sources.rosbag import inspect_bag


@click.command("inspect")
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
def command(inputs: tuple[str, ...], as_json: bool) -> None:
    """Show what a recording holds, without converting it."""
    profiles = [load_profile(n) for n in builtin_profiles()]
    out: list[dict[str, Any]] = []
    for rec in discover([path_or_url(i) for i in inputs]):
        with local_copy(rec) as local:
            s = inspect_bag(local.path, display=rec.display)
        fits = [p.name for p in profiles if s.fits(p)]
        out.append(
            {
                "file": s.path,
                "kind": s.kind,
                "duration_s": round(s.duration, 3),
                "topics": [
                    {"topic": t.topic, "type": t.msgtype, "count": t.count} for t in s.topics
                ],
                "profiles": fits,
            }
        )
    if as_json:
        click.echo(json.dumps(out, indent=2))
        return
    for b in out:
        click.echo(f"{b['file']} ({b['kind']}, {b['duration_s']:.1f} s)")
        for t in b["topics"]:
            click.echo(f"  {t['topic']:<32} {t['type']:<40} {t['count']:>8}")
        fits_text = ", ".join(b["profiles"]) or "none (pass --profile/--sonar-topic/--cmd-topic)"
        click.echo(f"  profile: {fits_text}")
