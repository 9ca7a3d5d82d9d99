"""Options shared by several commands: the profile and the topics it reads."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click

from studkit.profiles import Profile, load_profile

F = Callable[..., Any]


def profile_options(f: F) -> F:
    """--profile, --sonar-topic, --cmd-topic."""
    f = click.option("--cmd-topic", default=None, help="Command topic (default: the profile's).")(f)
    f = click.option("--sonar-topic", default=None, help="Sonar topic (default: the profile's).")(f)
    return click.option(
        "--profile",
        "profile_name",
        default="p3dx",
        show_default=True,
        help="Built-in profile name or a profile .toml file.",
    )(f)


def resolve_profile(name: str, sonar_topic: str | None, cmd_topic: str | None) -> Profile:
    return load_profile(name).with_topics(sonar=sonar_topic, cmd=cmd_topic)
