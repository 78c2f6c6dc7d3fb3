"""Shared fixtures: the real data in ../shared, extracted clips, a CLI runner."""

from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path

import pytest
from helpers import ASSETS, ZIP, need_shared, split_names


@pytest.fixture(scope="session", autouse=True)
def _own_cache(tmp_path_factory):
    """The LaFAN1 conversions the tests make (and the commands they run make) go to a folder of
    their own, not into the user's ``~/.cache/tweenkit``."""
    before = os.environ.get("TWEENKIT_CACHE")
    os.environ["TWEENKIT_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if before is None:
        del os.environ["TWEENKIT_CACHE"]
    else:
        os.environ["TWEENKIT_CACHE"] = before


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


def make_library(clips: list[Path], parent: Path) -> Path:
    """An asset library under ``parent``: real clips in a tree, a USDZ figure, and three broken files."""
    root = parent / "library"
    (root / "walks").mkdir(parents=True)
    (root / "broken").mkdir()
    for i, src in enumerate(clips[:4]):
        shutil.copy(src, root / ("walks" if i % 2 else ".") / src.name)
    shutil.copy(ASSETS / "usd" / "RiggedFigure_usdwg.usdz", root / "figure.usdz")
    text = clips[4].read_text()
    (root / "broken" / "truncated.bvh").write_text(text[: len(text) // 3])
    (root / "broken" / "not_a_glb.glb").write_text("this is not a binary glTF file")
    lines = text.splitlines()
    lines[-1] = " ".join(["1e309"] + lines[-1].split()[1:])  # overflows to infinity
    (root / "broken" / "infinite.bvh").write_text("\n".join(lines) + "\n")
    return root


@pytest.fixture
def library(bandai_clips, tmp_path) -> Path:
    return make_library(bandai_clips, tmp_path)


@pytest.fixture(scope="session")
def lafan_walk():
    """80 frames of a real Bandai-Namco walk on LaFAN1 (rotations, root path), and keys every 8 frames."""
    import numpy as np

    from tweenkit import formats
    from tweenkit.retarget import retargeter_for

    need_shared()
    with zipfile.ZipFile(ZIP) as z:
        name = next(n for n in z.namelist() if "walk_" in n and n.endswith(".bvh"))
        clip = formats.bvh.parse_bvh(z.read(name).decode(), name)
    lafan = retargeter_for(clip).to_lafan1(clip).frames(slice(0, 81))
    return lafan.rotations, lafan.positions[:, 0], np.arange(0, 81, 8)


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

    for path in (
        [output] if output.is_file() else [p for p in output.rglob("*") if p.suffix.lower().lstrip(".") in formats.READERS]
    ):
        for clip in formats.load(path).clips:
            assert np.isfinite(clip.rotations).all() and np.isfinite(clip.positions).all(), path


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium, or a skip where none is installed (CI sets TWEENKIT_REQUIRE_BROWSER=1: a failure there)."""
    from browser import ARGS, CHROMIUM

    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    if sync_playwright is None or not Path(CHROMIUM).exists():
        if os.environ.get("TWEENKIT_REQUIRE_BROWSER") == "1":
            pytest.fail("browser tests need playwright and Debian's chromium (apt install chromium)")
        pytest.skip("no chromium here (apt install chromium) or no playwright")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()
