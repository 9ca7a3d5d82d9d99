"""Run one picklable function over a list of arguments, in order: locally or on a Ray cluster.

`local` (the default) is a process pool on this machine (`jobs` processes; in this process when
`jobs` is 1 or there is one argument). `ray` submits one Ray task per argument and gathers the
results in argument order. Ray is imported only when asked for (the `ray` extra).

Ray connection (`address`): None starts a private local Ray with `jobs` CPUs and shuts it down
afterwards; `"auto"` joins the running cluster (`RAY_ADDRESS`, or the one `ray start` left on
this machine); `HOST:PORT` (or `ray://HOST:PORT`) joins that one. A Ray already initialised in
this process (a notebook, a test) is reused and left running. An address that does not answer
is refused at once with one line, before `ray.init`, which can otherwise wait a long time.

Failures: an exception the function raises is raised here, as it would be locally (the
original exception, not Ray's wrapper). A task whose worker dies (killed, out of memory, the
node lost) is retried by Ray up to `max_retries` times; when every try failed its slot holds a
:class:`TaskFailure`, so the caller can say which argument it was. Nothing is dropped.
"""

from __future__ import annotations

import logging
import os
import re
import socket
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from typing import Any, TypeVar

from studkit.errors import (
    ExecutorError,
    MissingDependencyError,
    StudkitError,
    UsageError,
    first_line,
)

__all__ = [
    "DEFAULT_MAX_RETRIES",
    "EXECUTORS",
    "RAY_HINT",
    "Executor",
    "TaskFailure",
    "import_ray",
    "run_map",
]

A = TypeVar("A")
R = TypeVar("R")

EXECUTORS = ("local", "ray")
RAY_HINT = "pip install 'studkit[ray]'"
DEFAULT_MAX_RETRIES = 3
"""Ray re-runs a task whose worker died this many times before giving up on it."""
CONNECT_TIMEOUT_S = 3.0
"""How long the reachability check waits for the cluster's TCP port."""
JOIN_RETRIES = 5
"""How many times ray.init asks an address for its cluster before giving up."""
_START_HINT = "start one with `ray start --head` or check --address"
_HOST_PORT = re.compile(r"^(?:ray://)?(\[[0-9A-Fa-f:.]+\]|[^:/\s]+):(\d{1,5})$")


@dataclass(frozen=True)
class TaskFailure:
    """A task the cluster could not run: every one of its `tries` ended with `error`."""

    tries: int
    error: str


@dataclass(frozen=True)
class Executor:
    """Where tasks run: `kind` local or ray; `jobs` processes (local) or CPUs of a Ray that
    studkit starts itself; `address` of a Ray cluster to join (ray only)."""

    kind: str = "local"
    jobs: int = 1
    address: str | None = None
    max_retries: int = DEFAULT_MAX_RETRIES

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            msg = f"unknown executor {self.kind!r}; choose one of {', '.join(EXECUTORS)}"
            raise UsageError(msg)
        if self.jobs < 1:
            msg = "--jobs must be at least 1"
            raise UsageError(msg)
        if self.address is not None and self.kind != "ray":
            msg = "--address names a Ray cluster; it needs --executor ray"
            raise UsageError(msg)
        if self.address is not None and not self.address.strip():
            msg = "--address is empty; pass auto or HOST:PORT"
            raise UsageError(msg)
        if self.max_retries < 0:
            msg = "max_retries must be at least 0"
            raise UsageError(msg)


def run_map(
    fn: Callable[[A], R], args: Sequence[A], executor: Executor | None = None
) -> list[R | TaskFailure]:
    """`[fn(a) for a in args]`, run by `executor`, in the order of `args`."""
    ex = executor or Executor()
    if ex.kind == "ray":
        return _run_ray(fn, args, ex)
    if ex.jobs > 1 and len(args) > 1:
        with ProcessPoolExecutor(max_workers=min(ex.jobs, len(args))) as pool:
            return list(pool.map(fn, args))
    return [fn(a) for a in args]


# --------------------------------------------------------------------------- Ray


def import_ray() -> Any:
    """The `ray` module, or one clear line saying how to install it.

    Joining an address that accepts TCP but is no Ray cluster would make ray.init ask it 20
    times, a second apart; studkit lets it ask 5 times (RAY_NUM_REDIS_GET_RETRIES, read when Ray
    is first imported; a value the user set is kept).
    """
    os.environ.setdefault("RAY_NUM_REDIS_GET_RETRIES", str(JOIN_RETRIES))
    try:
        import ray
    except ImportError as err:
        msg = f"--executor ray needs Ray, which is not installed: {RAY_HINT}"
        raise MissingDependencyError(msg) from err
    return ray


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S, *, via: str = "") -> None:
    """Refuse an address whose TCP port does not accept a connection within `timeout`; `via`
    says where the address came from (for the message)."""
    m = _HOST_PORT.match(address.strip())
    if m is None:
        msg = f"--address {address!r} is not auto or HOST:PORT (e.g. 10.0.0.5:6379)"
        raise UsageError(msg)
    host, port = m[1].strip("[]"), int(m[2])
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as err:
        why = "timed out" if isinstance(err, TimeoutError) else (err.strerror or str(err))
        msg = f"cannot reach a Ray cluster at {address}{via} ({why}); {_START_HINT}"
        raise ExecutorError(msg) from err


def _auto_address() -> tuple[str, str] | None:
    """The address `ray.init(address="auto")` would join and where it was found, when that can
    be told without joining: RAY_ADDRESS, else the cluster `ray start` recorded on this machine
    (None: none found)."""
    env = os.environ.get("RAY_ADDRESS", "").strip()
    if env and env not in ("auto", "local"):
        return env, " from RAY_ADDRESS"
    try:
        from ray._private.services import canonicalize_bootstrap_address

        found = canonicalize_bootstrap_address("auto")
    except Exception:  # no cluster recorded (or Ray's private helper moved): none found
        return None
    return (str(found), " recorded by `ray start`") if found else None


def _current_address(ray: Any) -> str | None:
    try:
        return str(ray.get_runtime_context().gcs_address)
    except Exception:
        return None


def _resolve(address: str) -> tuple[str, int] | None:
    m = _HOST_PORT.match(address.strip())
    if m is None:
        return None
    host = m[1].strip("[]")
    with suppress(OSError):
        host = socket.gethostbyname(host)
    return host, int(m[2])


def _same_address(address: str, current: str | None) -> bool:
    """Whether `address` names the cluster this process is connected to (`current`). A Ray
    Client address (ray://) or an unknown current address is given the benefit of the doubt."""
    if current is None or address.startswith("ray://"):
        return True
    return _resolve(address) == _resolve(current)


@contextmanager
def ray_session(executor: Executor) -> Iterator[Any]:
    """The `ray` module, initialised as `executor` says; shut down again only if started here."""
    address = executor.address.strip() if executor.address is not None else None
    if address is not None and address != "auto":
        check_reachable(address)
    ray = import_ray()
    if ray.is_initialized():
        current = _current_address(ray)
        if address not in (None, "auto") and not _same_address(address, current):
            msg = (
                f"this process is already connected to the Ray cluster at {current}; "
                f"cannot also join {address} (drop --address or call ray.shutdown() first)"
            )
            raise ExecutorError(msg)
        yield ray
        return
    if address == "auto":
        found = _auto_address()
        if found is None:
            msg = f"--address auto: no running Ray cluster found (RAY_ADDRESS unset); {_START_HINT}"
            raise ExecutorError(msg)
        check_reachable(found[0], via=found[1])
    quiet: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "logging_level": logging.ERROR,
    }
    try:
        if address is None:  # "local": a new private Ray, whatever RAY_ADDRESS says
            ray.init(address="local", num_cpus=executor.jobs, **quiet)
        else:
            ray.init(address=address, **quiet)
    except Exception as err:
        where = address or "a local Ray"
        msg = f"cannot start or join {where} ({first_line(err)}); {_START_HINT}"
        raise ExecutorError(msg) from err
    try:
        yield ray
    finally:
        ray.shutdown()


def _run_ray(fn: Callable[[A], R], args: Sequence[A], executor: Executor) -> list[R | TaskFailure]:
    if not args:
        return []
    with ray_session(executor) as ray:
        remote = ray.remote(fn).options(
            num_cpus=1, max_retries=executor.max_retries, retry_exceptions=False
        )
        refs = [remote.remote(a) for a in args]
        out: list[R | TaskFailure] = []
        try:
            for ref in refs:
                out.append(_gather(ray, ref, executor.max_retries + 1))
        except BaseException:
            _cancel(ray, refs[len(out) :])
            raise
        return out


def _cancel(ray: Any, refs: Sequence[Any]) -> None:
    """Stop the tasks not gathered yet (a reused cluster keeps running)."""
    for ref in refs:
        try:
            ray.cancel(ref, force=True)
        except Exception:  # finished or already gone
            continue


def _gather(ray: Any, ref: Any, tries: int) -> Any:
    """One task's result; its own exception re-raised; a dead worker as a TaskFailure."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:
        cause = err.cause
        if isinstance(cause, StudkitError):
            raise cause from None  # one line, as when run locally
        if isinstance(cause, BaseException):
            raise cause from err  # a bug: the chain keeps the worker's traceback
        return TaskFailure(1, first_line(err))
    except ray.exceptions.RayError as err:
        return TaskFailure(tries, f"{type(err).__name__}: {first_line(err)}")
