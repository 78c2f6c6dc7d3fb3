"""Shared fixtures: the real data in ../shared, extracted clips, a CLI runner."""
from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from helpers import ZIP, need_shared, split_names


@pytest.fixture(scope="session")
def bandai_dir(tmp_path_factory) -> Path:
    """A few real Bandai-Namco clips (test split, varied content) extracted as files."""
    need_shared()
    out = tmp_path_factory.mktemp("bandai")
    names = split_names("test")[::40][:7]
    with zipfile.ZipFile(ZIP) as z:
        for n in names:
            (out / f"{n}.bvh").write_bytes(z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{n}.bvh"))
    return out


@pytest.fixture(scope="session")
def bandai_clips(bandai_dir) -> list[Path]:
    return sorted(bandai_dir.glob("*.bvh"))


@pytest.fixture
def cli():
    from typer.testing import CliRunner

    from tweenkit.cli import app

    runner = CliRunner()

    def invoke(*args: str):
        return runner.invoke(app, [str(a) for a in args])

    return invoke
