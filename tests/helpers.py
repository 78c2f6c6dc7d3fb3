"""Helpers shared by the tests: where the real data is, a tiny BVH, and the obvious slow parsers to compare with."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
ZIP = SHARED / "data" / "bandai-namco-motion-2.zip"
SPLIT = SHARED / "data" / "bandai-namco-motion-2.split.json"
ASSETS = SHARED / "assets"
BVH_ASSETS = sorted((ASSETS / "bvh").glob("*.bvh"))


VALIDATOR = ROOT / "node_modules" / "gltf-validator"


def validate(*paths: Path) -> dict[str, set[tuple[str, str]]]:
    """Errors the Khronos glTF-Validator reports per file, as (code, JSON pointer)."""
    if shutil.which("node") is None:
        pytest.skip("node is not installed")
    assert VALIDATOR.exists(), "run `make test` (it installs the npm package gltf-validator)"
    out = subprocess.run(
        ["node", str(ROOT / "tests" / "gltf_validate.mjs"), *map(str, paths)], capture_output=True, text=True, check=True
    )
    issues = json.loads(out.stdout)
    return {Path(f).name: {(i["code"], i["pointer"]) for i in found if i["severity"] == 0} for f, found in issues.items()}


def need_shared() -> None:
    if not ZIP.exists():
        pytest.skip("../shared data is not here")


def split_names(part: str) -> list[str]:
    return json.loads(SPLIT.read_text())["clips"][part]


TINY = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Leg
\t{
\t\tOFFSET 0 -1.5e1 0
\t\tCHANNELS 3 Xrotation Zrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -10 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 10 20 30 5 6 7
1.5e0 2 3 -10 20 190 5 6 7
"""


def raw_block(text: str) -> np.ndarray:
    """The MOTION values as written, parsed the slow, obvious way."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().lower().startswith("frame time")) + 1
    return np.array([[float(v) for v in line.split()] for line in lines[start:] if line.strip()])


def header(text: str) -> list[str]:
    return [" ".join(line.split()) for line in text.split("MOTION")[0].splitlines() if line.strip()]


def hierarchy(bvh_path) -> list:
    """The HIERARCHY section of a BVH file as tokens, numbers as numbers."""

    def token(t: str):
        try:
            return round(float(t), 6)
        except ValueError:
            return t

    return [token(t) for t in bvh_path.read_text().split("MOTION")[0].split()]


def clip_report(report: dict) -> dict:
    """The one clip of a completion's JSON report (docs/report.md), beside the file's own fields."""
    assert report["schema"] == "tweenkit.completion/1" and len(report["clips"]) == 1, report.get("schema")
    return {**{k: v for k, v in report.items() if k != "clips"}, **report["clips"][0]}


def one_error_line(res, code: int, *words: str) -> None:
    """A CLI result that failed with ``code`` and printed one line, ``error: ...``, holding ``words``."""
    assert res.exit_code == code, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and all(w in lines[0] for w in words), res.output


COPIES = 200


def interrupt_a_batch(library: Path, tmp_path: Path, *how: str) -> None:
    """Ctrl-C (SIGINT) a TWTR batch of COPIES clips run ``how`` once its first output appears: exit 130,
    no temporary file left, some outputs and each of them whole (enough copies of the longest clip
    that the run cannot end before the signal comes, on a fast machine too)."""
    import signal
    import sys
    import time

    from tweenkit import batch

    src = tmp_path / "many"
    src.mkdir()
    longest = max(library.glob("*.bvh"), key=lambda f: f.stat().st_size)
    for i in range(COPIES):
        shutil.copy(longest, src / f"clip{i:03d}.bvh")
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("tweenkit")
    proc = subprocess.Popen(
        [exe, "complete", src, "-o", out, "--every", "5", "--method", "twtr", *how],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # Ctrl-C as a terminal delivers it: a suite started in the background (`make test &`) ignores
        # SIGINT, and a child inherits that, so the command would never see the signal.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    while time.time() < deadline and not any(out.glob("clip*.bvh")):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 130, err[-2000:]
    time.sleep(2)  # nothing is written after the command has gone
    assert not [p for p in out.iterdir() if p.name.startswith(".") and p.name != batch.MANIFEST]
    done = sorted(out.glob("clip*.bvh"))
    assert 0 < len(done) < COPIES
    for p in done:
        assert raw_block(p.read_text()).shape == raw_block((src / p.name).read_text()).shape  # whole files only


def gltf_variant(tmp_path: Path, change, name: str = "broken.gltf") -> Path:
    """The shared CesiumMan glTF with ``change(doc)`` applied to its JSON, written to ``tmp_path / name``."""
    doc = json.loads((ASSETS / "gltf" / "CesiumMan_embedded.gltf").read_text())
    change(doc)
    out = tmp_path / name
    out.write_text(json.dumps(doc))
    return out
