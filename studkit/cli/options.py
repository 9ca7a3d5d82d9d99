"""Options shared by several commands: the profile and the topics it reads, and INPUT arguments
that may be local paths or URLs."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import click

from studkit.profiles import Profile, load_profile
from studkit.sources.discover import RecordingInput, discover
from studkit.sources.fetch import local_copy
from studkit.sources.registry import PROFILE_CHOOSERS, default_profile
from studkit.store import is_url

F = Callable[..., Any]


PROFILE_HELP = "Built-in profile name or a profile .toml file."
AUTO_PROFILE_HELP = (
    f"{PROFILE_HELP[:-1]} (default: scitos-g5-24, -4 or -2 for UCI .data files by their column "
    "count, the simulated profile for simulator logs, p3dx for everything else)."
)


def _profile_options(default: str | None) -> Callable[[F], F]:
    def decorate(f: F) -> F:
        f = click.option(
            "--cmd-topic", default=None, help="Command topic (default: the profile's)."
        )(f)
        f = click.option(
            "--sonar-topic", default=None, help="Sonar topic (default: the profile's)."
        )(f)
        return click.option(
            "--profile",
            "profile_name",
            default=default,
            show_default=default is not None,
            help=PROFILE_HELP if default is not None else AUTO_PROFILE_HELP,
        )(f)

    return decorate


profile_options = _profile_options("p3dx")
"""--profile (default p3dx), --sonar-topic, --cmd-topic."""

auto_profile_options = _profile_options(None)
"""--profile (default: chosen from the inputs), --sonar-topic, --cmd-topic."""


def resolve_profile(name: str, sonar_topic: str | None, cmd_topic: str | None) -> Profile:
    return load_profile(name).with_topics(sonar=sonar_topic, cmd=cmd_topic)


def path_or_url(text: str) -> Path | str:
    """A URL unchanged, anything else as a local Path (click.Path would fold a URL's `//`)."""
    return text if is_url(text) else Path(text)


def auto_profile(inputs: list[Path | str]) -> str:
    """The profile the inputs need. Only UCI files and simulator logs are looked into (their
    column count, their header); one of those behind a URL is fetched for that."""
    recordings = discover(inputs)
    with ExitStack() as stack:
        readable: list[RecordingInput] = [
            stack.enter_context(local_copy(r)) if r.reader in PROFILE_CHOOSERS else r
            for r in recordings
        ]
        return default_profile(readable)
