"""Shared fixtures: a session-wide corpus of generated recordings and its conversion."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from groundtruth import CORPUS_BLOCK_SIZE, Corpus, build_corpus
from s3server import _moto_server, s3_endpoint  # noqa: F401  (fixtures for every module)

from studkit.convert import ConvertOptions, ConvertResult, convert
from studkit.profiles import Profile, load_profile
from studkit.splits import SplitSettings


@pytest.fixture(scope="session")
def p3dx() -> Profile:
    return load_profile("p3dx")


@pytest.fixture(scope="session")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Corpus:
    """Nine recordings: ROS1, ROS2 mcap and sqlite3 folders, bare .db3 and .mcap, TwistStamped,
    PointCloud2, each with every defect planted."""
    return build_corpus(tmp_path_factory.mktemp("corpus"))


@pytest.fixture(scope="session")
def converted(
    corpus: Corpus, p3dx: Profile, tmp_path_factory: pytest.TempPathFactory
) -> ConvertResult:
    """The corpus converted once with the default options and --block-size 60."""
    out = tmp_path_factory.mktemp("converted") / "ds"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", "1700000000")
        options = ConvertOptions(profile=p3dx, split=SplitSettings(block_size=CORPUS_BLOCK_SIZE))
        return convert([corpus.root], out, options)


@pytest.fixture
def studkit_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """$STUDKIT_HOME pointed at an empty folder of this test."""
    home = tmp_path / "home"
    monkeypatch.setenv("STUDKIT_HOME", str(home))
    monkeypatch.delenv("STUDKIT_DEBUG", raising=False)
    yield home
