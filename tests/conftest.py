"""Shared fixtures: the real data in ../shared, extracted clips, a CLI runner."""
from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
ZIP = SHARED / "data" / "bandai-namco-motion-2.zip"
SPLIT = SHARED / "data" / "bandai-namco-motion-2.split.json"
ASSETS = SHARED / "assets"
BVH_ASSETS = sorted((ASSETS / "bvh").glob("*.bvh"))


def need_shared() -> None:
    if not ZIP.exists():
        pytest.skip("../shared data is not here")


def split_names(part: str) -> list[str]:
    return json.loads(SPLIT.read_text())["clips"][part]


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
