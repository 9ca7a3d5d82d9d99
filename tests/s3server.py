"""An S3-compatible endpoint on 127.0.0.1 for tests: moto's standalone server.

It stands in for Amazon S3 (or MinIO, Ceph, R2): the real s3fs / botocore clients talk to it over
HTTP, signing requests with made-up credentials that moto accepts. `s3_endpoint` sets the usual
AWS_* variables for the test (so studkit finds the endpoint the way a user's shell would) and
creates one bucket, `studkit-test`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

BUCKET = "studkit-test"


@dataclass(frozen=True)
class S3Endpoint:
    url: str
    bucket: str

    def fs(self) -> Any:
        """A fresh s3fs filesystem on the endpoint (no instance cache: sees the latest objects)."""
        import s3fs

        return s3fs.S3FileSystem(endpoint_url=self.url, skip_instance_cache=True)


@pytest.fixture(scope="session")
def _moto_server() -> Iterator[str]:
    pytest.importorskip("moto.server")
    pytest.importorskip("s3fs")
    from moto.server import ThreadedMotoServer

    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    yield f"http://{host}:{port}"
    server.stop()


def _clear_fsspec_cache() -> None:
    import s3fs

    s3fs.S3FileSystem.clear_instance_cache()


@pytest.fixture
def s3_endpoint(_moto_server: str, monkeypatch: pytest.MonkeyPatch) -> Iterator[S3Endpoint]:
    """The endpoint with AWS_* set for this test and an empty bucket `studkit-test`."""
    monkeypatch.setenv("AWS_ENDPOINT_URL", _moto_server)
    monkeypatch.setenv("AWS_ACCESS_KEY_ID", "testing")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "testing")
    monkeypatch.setenv("AWS_DEFAULT_REGION", "us-east-1")
    monkeypatch.setenv("AWS_EC2_METADATA_DISABLED", "true")
    _clear_fsspec_cache()
    endpoint = S3Endpoint(_moto_server, BUCKET)
    fs = endpoint.fs()
    if fs.exists(BUCKET):
        fs.rm(BUCKET, recursive=True)
    fs.mkdir(BUCKET)
    yield endpoint
    _clear_fsspec_cache()
