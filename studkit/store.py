"""Where a dataset or a recording lives when it is not a local path: an fsspec URL.

`s3://bucket/stud/1.0.0`, `file:///data/stud/1.0.0`, `hf://datasets/NS/NAME@v1.0.0`, or any other
protocol fsspec knows. This module is the one place that turns a URL into a filesystem and a path
(:func:`locate`) and the object stores' exceptions into one line each (:func:`storage_errors`):
an unreachable endpoint, missing or refused credentials, a missing bucket. fsspec and the
protocol's package (s3fs for s3://, huggingface_hub for hf://) are the `remote` extra.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from studkit.errors import MissingDependencyError, StorageError, StudkitError, first_line

__all__ = ["Location", "is_url", "locate", "shown", "storage_errors"]

READ_CHUNK = 1 << 20
"""Bytes per read when a file is streamed (hashing)."""

_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*)://")
REMOTE_HINT = "pip install 'studkit[remote]'"
_PACKAGES = {"s3": "s3fs", "s3a": "s3fs", "gs": "gcsfs", "gcs": "gcsfs", "az": "adlfs"}

# Names of the exception classes (botocore, aiohttp, huggingface_hub) that say what went wrong;
# matched by name so that none of those packages is imported here.
_NO_CREDENTIALS = {"NoCredentialsError", "PartialCredentialsError", "CredentialRetrievalError"}
_REFUSED = {"InvalidAccessKeyId", "SignatureDoesNotMatch", "AccessDenied", "ExpiredToken"}
_UNREACHABLE = {
    "EndpointConnectionError",
    "ConnectTimeoutError",
    "ClientConnectorError",
    "ServerDisconnectedError",
    "ConnectionError",
    "ConnectionRefusedError",
    "ConnectError",
    "ConnectTimeout",
}
_NO_BUCKET = {"NoSuchBucket"}


def scheme(text: str) -> str | None:
    """The URL scheme of `text` (`s3`, `file`, `hf`), None for a plain path."""
    m = _SCHEME.match(text)
    return m[1].lower() if m else None


def is_url(text: object) -> bool:
    """True for a string with a `scheme://` prefix (a Path object never is one)."""
    return isinstance(text, str) and scheme(text) is not None


@dataclass(frozen=True)
class Location:
    """A folder or file behind an fsspec filesystem: `url` for messages, `path` for `fs`."""

    url: str
    fs: Any
    path: str

    def child(self, rel: str) -> Location:
        """The location `rel` (a /-separated relative path) below this one."""
        rel = rel.strip("/")
        return Location(f"{self.url.rstrip('/')}/{rel}", self.fs, f"{self.path.rstrip('/')}/{rel}")

    @property
    def name(self) -> str:
        """The last segment of the path (`1.0.0` for `s3://bucket/stud/1.0.0`)."""
        return self.path.rstrip("/").rsplit("/", 1)[-1]

    def sibling(self, name: str) -> Location:
        """The location `name` in the same folder as this one."""
        url, path = self.url.rstrip("/"), self.path.rstrip("/")
        return Location(
            f"{url.rsplit('/', 1)[0]}/{name}", self.fs, f"{path.rsplit('/', 1)[0]}/{name}"
        )

    def forget(self) -> None:
        """Drop the filesystem's cached listings of this location, its parents and below, so
        the next call sees what the store holds now (another process may have written)."""
        cache = getattr(self.fs, "dircache", None)
        if cache is None:
            return
        root = self.path.rstrip("/")
        for key in [k for k in list(cache) if k == root or str(k).startswith(root + "/")]:
            cache.pop(key, None)
        parent = root
        while "/" in parent:
            parent = parent.rsplit("/", 1)[0]
            cache.pop(parent, None)

    @property
    def protocols(self) -> tuple[str, ...]:
        """The filesystem's protocol names (`("s3", "s3a")`, `("hf",)`, `("file", "local")`)."""
        protocol = self.fs.protocol
        return (protocol,) if isinstance(protocol, str) else tuple(protocol)

    @property
    def local_path(self) -> Path | None:
        """The local path when the filesystem is the local disk (read those memory-mapped)."""
        protocols = self.protocols
        return Path(self.path) if "file" in protocols or "local" in protocols else None

    def exists(self) -> bool:
        with storage_errors(self.url):
            return bool(self.fs.exists(self.path))

    def is_file(self) -> bool:
        with storage_errors(self.url):
            return bool(self.fs.isfile(self.path))

    def read_bytes(self) -> bytes:
        with storage_errors(self.url):
            return bytes(self.fs.cat_file(self.path))

    def read_text(self) -> str:
        return self.read_bytes().decode("utf-8")

    def size(self) -> int:
        with storage_errors(self.url):
            return int(self.fs.size(self.path))

    def open(self, mode: str = "rb", **kwargs: Any) -> IO[bytes]:
        """A file object; for reading, seekable with ranged reads (what pyarrow needs)."""
        with storage_errors(self.url):
            return self.fs.open(self.path, mode, **kwargs)  # type: ignore[no-any-return]

    def files(self) -> list[str]:
        """Every file below this folder, as /-separated paths relative to it, sorted."""
        return sorted(self.sizes())

    def sizes(self) -> dict[str, int]:
        """{relative path: bytes} of every file below this folder (one listing), sorted."""
        with storage_errors(self.url):
            found = self.fs.find(self.path, detail=True)
        root = self.path.rstrip("/") + "/"
        out = {
            str(p)[len(root) :]: int(info.get("size") or 0)
            for p, info in found.items()
            if str(p).startswith(root) and info.get("type", "file") != "directory"
        }
        return dict(sorted(out.items()))

    def chunks(self, size: int = READ_CHUNK) -> Iterator[bytes]:
        """The file's bytes in pieces of `size`, streamed (for hashing without holding it)."""
        with self.open("rb") as fh:
            while True:
                with storage_errors(self.url):
                    chunk = fh.read(size)
                if not chunk:
                    return
                yield chunk


def shown(where: Path | Location) -> str:
    """A local path or a Location as text for messages: the path, or the URL."""
    return where.url if isinstance(where, Location) else str(where)


def locate(url: str, **storage_options: Any) -> Location:
    """The filesystem and path of an fsspec URL; a missing protocol package is one clear line.

    Credentials and endpoints come from the protocol's usual configuration (for s3://:
    AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY / AWS_ENDPOINT_URL or ~/.aws; for hf://:
    $HF_ENDPOINT and $HF_TOKEN, read when called); `storage_options` are passed to the
    filesystem as they are.
    """
    try:
        import fsspec.core
    except ImportError as err:
        msg = f"{url}: reading or writing URLs needs fsspec, which is not installed: {REMOTE_HINT}"
        raise MissingDependencyError(msg) from err
    proto = scheme(url) or "file"
    if proto == "hf":
        storage_options = {**_hub_options(), **storage_options}
    try:
        fs, path = fsspec.core.url_to_fs(url, **storage_options)
    except ImportError as err:
        package = _PACKAGES.get(proto, f"the fsspec implementation for {proto}://")
        msg = f"{url}: {proto}:// URLs need {package}, which is not installed: {REMOTE_HINT}"
        raise MissingDependencyError(msg) from err
    except ValueError as err:
        if "Protocol not known" in str(err):
            msg = f"{url}: unknown URL scheme {proto}://; use a local path, s3://, file:// or hf://"
            raise StorageError(msg) from err
        raise StorageError(f"{url}: not a usable URL ({err})") from err
    return Location(url.rstrip("/"), fs, str(path).rstrip("/") or str(path))


def _hub_options() -> dict[str, Any]:
    """The Hub endpoint and token as studkit reads them ($HF_ENDPOINT, $HF_TOKEN), at call time:
    huggingface_hub reads $HF_ENDPOINT once, when it is imported."""
    from studkit.constants import hub_endpoint, hub_token

    options: dict[str, Any] = {"endpoint": hub_endpoint()}
    token = hub_token()
    if token is not None:
        options["token"] = token
    return options


def _chain(err: BaseException) -> Iterator[BaseException]:
    seen: set[int] = set()
    cur: BaseException | None = err
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        yield cur
        cur = cur.__cause__ or cur.__context__


def _code(err: BaseException) -> str:
    response = getattr(err, "response", None)
    if isinstance(response, dict):
        return str(response.get("Error", {}).get("Code", ""))
    return ""


def describe(err: BaseException, url: str) -> str | None:
    """One line for a storage failure, or None when `err` is not one studkit recognises."""
    names = {type(e).__name__ for e in _chain(err)} | {_code(e) for e in _chain(err)}
    text = " ".join(str(e) for e in _chain(err))
    if names & _NO_CREDENTIALS:
        return (
            f"{url}: no credentials for the object store; set AWS_ACCESS_KEY_ID and "
            "AWS_SECRET_ACCESS_KEY (or AWS_PROFILE) and try again"
        )
    if names & _REFUSED or any(code in text for code in _REFUSED):
        return f"{url}: the object store refused the credentials ({first_line(err)})"
    if names & _UNREACHABLE or "Could not connect" in text:
        hint = "HF_ENDPOINT" if scheme(url) == "hf" else "AWS_ENDPOINT_URL for S3-compatible stores"
        return (
            f"{url}: cannot reach the storage endpoint ({first_line(err)}); check the address "
            f"({hint}) and that it is running"
        )
    if names & _NO_BUCKET or "NoSuchBucket" in text:
        return f"{url}: no such bucket; create it or check the URL"
    return None


@contextmanager
def storage_errors(url: str) -> Iterator[None]:
    """Turn the object stores' connection and credential errors into one StorageError line."""
    try:
        yield
    except StudkitError:
        raise
    except Exception as err:
        line = describe(err, url)
        if line is None:
            raise
        raise StorageError(line) from err
