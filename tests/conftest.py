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
        args = [str(a) for a in args]
        result = runner.invoke(app, args)
        command = next((a for a in args if not a.startswith("-")), None)
        if result.exit_code == 0 and command in ("complete", "convert") and "-o" in args:
            read_back(Path(args[args.index("-o") + 1]))
        return result

    return invoke


def read_back(output: Path) -> None:
    """Every file a test's complete or convert wrote reads back with tweenkit, every value finite."""
    import numpy as np

    from tweenkit import formats

    for path in [output] if output.is_file() else [p for p in output.rglob("*") if p.suffix.lower().lstrip(".") in formats.READERS]:
        for clip in formats.load(path).clips:
            assert np.isfinite(clip.rotations).all() and np.isfinite(clip.positions).all(), path
