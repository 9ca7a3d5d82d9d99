"""One HfApi per call site, repo ids checked, and the client's errors as one line each."""

from __future__ import annotations

import importlib
import re
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from studkit.constants import hub_endpoint
from studkit.errors import HubError, MissingDependencyError, PublishError, StudkitError, first_line

REPO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,95}/[A-Za-z0-9][A-Za-z0-9._-]{0,95}$")
HUB_HINT = "pip install 'huggingface-hub>=2.7' (or studkit's 'hub' extra)"


def parse_repo_id(text: str) -> str:
    """`NS/NAME` checked for shape (an `hf://` prefix is dropped)."""
    repo_id = text.removeprefix("hf://").strip("/")
    if not REPO_ID.match(repo_id) or ".." in repo_id or repo_id.endswith(".git"):
        msg = f"repo id {text!r} is not NAMESPACE/NAME (letters, digits, '.', '_', '-')"
        raise PublishError(msg)
    return repo_id


def hf() -> Any:
    """The `huggingface_hub` module, or a clear error naming the package to install."""
    try:
        import huggingface_hub
    except ImportError as err:
        msg = f"publishing and Hub downloads need huggingface_hub: {HUB_HINT}"
        raise MissingDependencyError(msg) from err
    return huggingface_hub


def api(endpoint: str | None = None, token: str | None = None) -> Any:
    """An `HfApi` for the endpoint (default `$HF_ENDPOINT` or the Hub)."""
    return hf().HfApi(endpoint=endpoint or hub_endpoint(), token=token)


def _status(err: Exception) -> int | None:
    response = getattr(err, "response", None)
    return getattr(response, "status_code", None)


@contextmanager
def hub_errors(repo_id: str, endpoint: str, revision: str | None = None) -> Iterator[None]:
    """Turn the client's exceptions into HubError with one line that says what to do."""
    errors = hf().errors
    try:
        yield
    except errors.RevisionNotFoundError as err:
        msg = f"{repo_id}: no revision {revision!r} at {endpoint}"
        raise HubError(msg) from err
    except errors.RepositoryNotFoundError as err:
        msg = f"{repo_id}: no such dataset repository at {endpoint} (or the token cannot see it)"
        raise HubError(msg) from err
    except errors.HfHubHTTPError as err:
        code = _status(err)
        if code == 401:
            msg = f"{endpoint} refused the token (401): set HF_TOKEN to a valid token"
        elif code == 403:
            msg = f"{endpoint}: the token may not write to {repo_id} (403)"
        else:
            msg = f"{repo_id}: the Hub answered {code}: {first_line(err)}"
        raise HubError(msg) from err
    except errors.OfflineModeIsEnabled as err:
        msg = f"{repo_id}: HF_HUB_OFFLINE is set, so it cannot be downloaded; unset it"
        raise HubError(msg) from err
    except Exception as err:
        if isinstance(err, StudkitError) or not isinstance(err, (OSError, *_transport_error())):
            raise
        msg = f"cannot reach {endpoint} ({type(err).__name__}); check the network or --endpoint"
        raise HubError(msg) from err


def _transport_error() -> tuple[type[BaseException], ...]:
    """The HTTP library's connection errors (httpx2 for huggingface_hub 2.x, httpx for 1.x)."""
    found: list[type[BaseException]] = []
    for name in ("httpx2", "httpx"):
        try:
            found.append(importlib.import_module(name).TransportError)
        except (ImportError, AttributeError):
            continue
    return tuple(found)
