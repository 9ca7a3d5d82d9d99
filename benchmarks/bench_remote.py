"""Benchmark reading a dataset from an object store against reading the same dataset locally.

Builds the paper-sized dataset of bench_load.py (45,078 instances), uploads it to an
S3-compatible endpoint on 127.0.0.1 (moto's standalone server, the stand-in the tests use, so
the network is loopback and the server is Python: the figures bound studkit's own overhead, not
a real store's bandwidth), and measures, side by side with the local folder:

- opening the train split (dataset.json + checksums.sha256 for the remote one);
- open + one in-order pass of `batches(256)` in the 1-D and 3-D views, the first pass of a
  fresh open, which decodes every shard (remote: each shard fetched whole, hashed and verified,
  then decoded);
- a `take` of 256 consecutive instances at a random place, from a fresh open (remote: the
  footer and the one or two row groups holding them, by ranged reads) — with the bytes and
  requests it fetched, against the bytes of the split's shards.

    python benchmarks/bench_remote.py [--instances 45078] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from bench_load import build
from machine import cpu_model

from studkit.loader import StudDataset, load

BUCKET = "studkit-bench"
BATCH = 256


class Traffic:
    """Every S3 GetObject the s3fs client makes: count and bytes (a spy on its one entry point)."""

    def __init__(self) -> None:
        self.requests = 0
        self.bytes = 0

    @contextmanager
    def watching(self) -> Iterator[Traffic]:
        import s3fs

        original = s3fs.S3FileSystem._call_s3

        async def spy(fs: Any, method: str, *args: Any, **kwargs: Any) -> Any:
            out = await original(fs, method, *args, **kwargs)
            if method == "get_object":
                self.requests += 1
                self.bytes += int(out.get("ContentLength", 0))
            return out

        s3fs.S3FileSystem._call_s3 = spy
        try:
            yield self
        finally:
            s3fs.S3FileSystem._call_s3 = original


@contextmanager
def endpoint() -> Iterator[str]:
    """A moto S3 server on 127.0.0.1 with AWS_* set for this process and one bucket."""
    from moto.server import ThreadedMotoServer

    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    url = f"http://{host}:{port}"
    os.environ.update(
        AWS_ENDPOINT_URL=url,
        AWS_ACCESS_KEY_ID="bench",
        AWS_SECRET_ACCESS_KEY="bench",
        AWS_DEFAULT_REGION="us-east-1",
        AWS_EC2_METADATA_DISABLED="true",
    )
    try:
        yield url
    finally:
        server.stop()


def timed(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """Median seconds of `repeat` calls of `fn`, and the last call's result."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def full_pass(source: str, view: str) -> int:
    ds = load(source, view=view, split="train")
    return sum(len(x) for x, _ in ds.batches(BATCH))


def random_take(source: str, picks: np.ndarray[Any, Any]) -> StudDataset:
    ds = load(source, view="1d", split="train")
    ds.take(picks)
    return ds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--instances", type=int, default=45_078)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    import s3fs

    with tempfile.TemporaryDirectory() as tmp, endpoint():
        root = Path(tmp) / "ds"
        meta = build(root, args.instances)
        fs = s3fs.S3FileSystem()
        fs.mkdir(BUCKET)
        fs.put(str(root), f"{BUCKET}/stud/1.0.0", recursive=True)
        remote = f"s3://{BUCKET}/stud/1.0.0"
        local = str(root)
        train = meta["splits"]["train"]
        shard_bytes = sum(int(s["bytes"]) for s in train["shards"])
        n = int(train["rows"])
        start = int(np.random.default_rng(0).integers(0, n - BATCH))
        picks = np.arange(start, start + BATCH)
        print(f"machine: {cpu_model()}, {os.cpu_count()} cores; median of {args.repeat}")
        print(
            f"train split: {n} instances in {len(train['shards'])} shards, "
            f"{shard_bytes / 1e6:.1f} MB; S3 = moto on 127.0.0.1\n"
        )
        print(f"{'':34s} {'local':>12s} {'s3://':>12s} {'s3 / local':>10s}")
        rows: list[tuple[str, float, float, str]] = []
        t_local, _ = timed(lambda: load(local, view="1d", split="train"), args.repeat)
        t_remote, _ = timed(lambda: load(remote, view="1d", split="train"), args.repeat)
        rows.append(("open train split", t_local, t_remote, "s"))
        for view in ("1d", "3d"):
            t_local, count = timed(partial(full_pass, local, view), args.repeat)
            traffic = Traffic()
            with traffic.watching():
                t_remote, count_remote = timed(partial(full_pass, remote, view), args.repeat)
            assert count == count_remote == n
            rows.append((f"first pass {view}, inst/s", n / t_local, n / t_remote, "inst/s"))
            per_pass = traffic.bytes / args.repeat
            print(f"  first pass {view}: {per_pass / 1e6:.1f} MB fetched per pass")
        t_local, _ = timed(lambda: random_take(local, picks), args.repeat)
        traffic = Traffic()
        with traffic.watching():
            t_remote, _ = timed(lambda: random_take(remote, picks), args.repeat)
        rows.append((f"open + take {BATCH} consecutive", t_local, t_remote, "s"))
        print(
            f"  take {BATCH} consecutive from a fresh open: "
            f"{traffic.bytes / args.repeat / 1e6:.2f} MB in {traffic.requests / args.repeat:.0f} "
            f"requests ({traffic.bytes / args.repeat / shard_bytes:.1%} of the split's shards)\n"
        )
        for label, a, b, unit in rows:
            ratio = b / a if a else float("nan")
            fmt = "{:>12,.0f}" if unit == "inst/s" else "{:>12.3f}"
            print(f"{label:34s} {fmt.format(a)} {fmt.format(b)} {ratio:>10.2f}")


if __name__ == "__main__":
    main()
