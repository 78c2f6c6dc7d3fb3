"""The installed package is what users run: a built wheel, installed outside the source tree."""

import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest
from helpers import ASSETS, ROOT, need_shared

TRAIN_ONLY = {
    "torch",
    "torchgen",
    "functorch",
    "safetensors",
    "onnx",
    "onnxscript",
    "onnx_ir",
}  # tweenkit[train]: torch and what exports
DASK_ONLY = {"dask", "distributed"}  # tweenkit[dask]
FBX_ONLY = {"ufbx"}  # tweenkit[fbx]


@pytest.mark.slow
def test_wheel_installed_elsewhere_completes_a_mixamo_clip_with_twtr(tmp_path):
    need_shared()
    dist = tmp_path / "dist"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", dist, ROOT],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    wheel = next(dist.glob("tweenkit-*.whl"))
    # A fresh environment that sees this one's dependencies (usd-core, onnxruntime, ...) but neither
    # its editable tweenkit nor the training extra (torch, safetensors, onnx, onnxscript), the dask extra (dask, distributed) and the fbx extra (ufbx): a .pth
    # names a folder of links to everything else in this site-packages.
    env_dir = tmp_path / "env"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    site = Path(
        subprocess.run(
            [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    deps = tmp_path / "deps"
    deps.mkdir()
    for entry in Path(sysconfig.get_paths()["purelib"]).iterdir():
        package = entry.name.lower().split("-")[0].removesuffix(".py")
        if package not in TRAIN_ONLY | DASK_ONLY | FBX_ONLY and not entry.name.endswith(".pth") and "tweenkit" not in package:
            (deps / entry.name).symlink_to(entry)
    (site / "deps.pth").write_text(f"{deps}\n")
    install = subprocess.run(
        [python, "-m", "pip", "install", "--no-deps", "-q", wheel], capture_output=True, text=True, timeout=300
    )
    assert install.returncode == 0, install.stderr[-2000:]

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = elsewhere / "joe_twtr.bvh"
    clean_env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "TWEENKIT_MAPS")}
    run = subprocess.run(
        [
            env_dir / "bin" / "tweenkit",
            "complete",
            ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh",
            "-o",
            out,
            "--method",
            "twtr",
            "--every",
            "20",
            "--json",
        ],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env=clean_env,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert out.stat().st_size > 10000
    where = subprocess.run(
        [python, "-c", "import tweenkit, tweenkit.retarget_maps as m; print(tweenkit.__file__); print(m.__file__)"],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env=clean_env,
        check=True,
    ).stdout.split()
    assert all(str(site) in w for w in where), where  # the wheel's files, not the source tree's
    assert '"method": "twtr"' in run.stdout
    page = elsewhere / "joe.html"
    view = subprocess.run(
        [env_dir / "bin" / "tweenkit", "view", ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh", "-o", page],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env=clean_env,
        timeout=300,
    )
    assert view.returncode == 0, view.stderr[-2000:]
    assert "WebGLRenderer" in page.read_text() or "webgl" in page.read_text()  # the bundled three.js, from the wheel
    no_torch = subprocess.run(
        [python, "-c", "import importlib.util as u; print(u.find_spec('torch'))"],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env=clean_env,
        check=True,
    ).stdout
    assert no_torch.strip() == "None"  # what ran above ran without torch
    train = subprocess.run(
        [env_dir / "bin" / "tweenkit", "train", "--data", elsewhere, "-o", elsewhere / "run"],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env=clean_env,
        timeout=300,
    )
    assert train.returncode == 2 and "pip install 'tweenkit[train]'" in train.stderr, train.stderr
    dask = subprocess.run(
        [env_dir / "bin" / "tweenkit", "complete", elsewhere, "-o", elsewhere / "out", "--every", "10", "--scheduler", "local:2"],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env=clean_env,
        timeout=300,
    )
    assert dask.returncode == 2 and dask.stderr.strip().splitlines() == [
        "error: --scheduler needs distributed, which is not installed: pip install 'tweenkit[dask]'"
    ], dask.stderr
    fbx = subprocess.run(
        [env_dir / "bin" / "tweenkit", "convert", ASSETS / "fbx" / "assimp__huesitos.fbx", "-o", elsewhere / "h.bvh"],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env=clean_env,
        timeout=300,
    )
    no_ufbx = subprocess.run(
        [python, "-c", "import importlib.util as u; print(u.find_spec('ufbx'))"], capture_output=True, text=True, env=clean_env
    ).stdout
    assert no_ufbx.strip() == "None"  # the plain install has no FBX dependency
    assert fbx.returncode == 2 and "pip install 'tweenkit[fbx]'" in fbx.stderr, fbx.stderr
    assert fbx.stderr.strip().count("\n") == 0 and not (elsewhere / "h.bvh").exists()


def test_the_makefile_installs_torch_from_the_cpu_index():
    """``make demo`` on an ordinary Linux machine: a plain ``pip install torch==2.13.0`` takes the
    multi-gigabyte CUDA build; the Makefile names PyTorch's CPU index beside PyPI."""
    lines = [ln for ln in (ROOT / "Makefile").read_text().splitlines() if "pip install" in ln and "torch==" in ln]
    assert lines
    index = next(ln.split("?=")[1].strip() for ln in (ROOT / "Makefile").read_text().splitlines() if ln.startswith("TORCH_INDEX"))
    assert index.endswith("/whl/cpu")
    assert all("--extra-index-url $(TORCH_INDEX)" in ln or "--index-url $(TORCH_INDEX)" in ln for ln in lines), lines
