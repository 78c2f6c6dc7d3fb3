"""Mutated real files of every format keep the contract: exit 0 with a finite output that reads back,
or exit 1/2 with one ``error:`` line and no file left (issue #15).

Hypothesis draws the mutations (truncation, byte flips, a number replaced by nan/inf/1e309/-1/0/a
huge count/a string/a list, on BVH text, glTF JSON, GLB, USDA, binary FBX 7.4 / 7.5 and ASCII FBX) and the method (slerp, twtr, auto:
TWTR's paths read and retarget more) with a fixed budget, the same in every run, each example within
60 s; ``make fuzz`` runs a longer one (``TWEENKIT_FUZZ_EXAMPLES``).
"""

import os
import re
import tempfile
from datetime import timedelta
from pathlib import Path

import numpy as np
from helpers import ASSETS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tweenkit import formats

FILES = [
    ASSETS / f
    for f in (
        "bvh/xia_neutral_01_000.bvh",
        "bvh/Boxing_Toes_assimp.bvh",
        "gltf/CesiumMan_embedded.gltf",
        "gltf/Fox.glb",
        "usd/pixar_testUsdImagingGLSkeleton_skeleton.usda",
        "usd/blender423_simple-skin-animation-test_assimp.usda",
        "fbx/assimp__huesitos.fbx",
        "fbx/ufbx__maya_slime_7500_binary.fbx",
        "fbx/heaps__Model.FBX",
    )
]
ORIGINALS = {p: p.read_bytes() for p in FILES}
NUMBER = re.compile(rb"-?\d+\.?\d*(?:[eE][-+]?\d+)?")
REPLACEMENTS = [b"nan", b"inf", b"-inf", b"1e309", b"-1", b"0", b"99999999", b'"x"', b"[]", b"2.5"]
EXAMPLES = int(os.environ.get("TWEENKIT_FUZZ_EXAMPLES", "300"))
METHODS = ("slerp", "twtr", "auto")


def _budget(examples: int, deadline: timedelta | None):
    """The same fixed, derandomised budget for every fuzz test (each example within ``deadline``)."""
    return settings(
        max_examples=examples,
        deadline=deadline,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


@st.composite
def mutants(draw) -> tuple:
    path = draw(st.sampled_from(FILES))
    data = ORIGINALS[path]
    how = draw(st.sampled_from(["truncate", "flip", "number"]))
    if how == "truncate":
        data = data[: draw(st.integers(1, len(data) - 1))]
    elif how == "flip":
        b = bytearray(data)
        for i, v in draw(st.lists(st.tuples(st.integers(0, len(b) - 1), st.integers(0, 255)), min_size=1, max_size=8)):
            b[i] = v
        data = bytes(b)
    else:
        numbers = list(NUMBER.finditer(data))
        m = numbers[draw(st.integers(0, len(numbers) - 1))]
        data = data[: m.start()] + draw(st.sampled_from(REPLACEMENTS)) + data[m.end() :]
    return path, how, data, draw(st.sampled_from(METHODS))


@_budget(EXAMPLES, timedelta(seconds=60))
@given(mutant=mutants())
def test_mutated_files_keep_the_contract(mutant, cli, tmp_path):
    path, how, data, method = mutant
    work = Path(tempfile.mkdtemp(dir=tmp_path))  # one folder per example (tmp_path is shared by them)
    src, out = work / f"in{path.suffix}", work / f"out{path.suffix}"
    src.write_bytes(data)
    args = ["--every", "7"] if path.suffix == ".bvh" else []
    res = cli("complete", src, "-o", out, "--method", method, *args)
    assert res.exception is None or isinstance(res.exception, SystemExit), (path.name, how, method, res.exception)
    assert src.read_bytes() == data  # the input is never touched
    if res.exit_code == 0:
        for clip in formats.load(out).clips:  # reads back, finite
            assert np.isfinite(clip.rotations).all() and np.isfinite(clip.positions).all()
    else:
        assert res.exit_code in (1, 2), res.output
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), res.output
        assert sorted(p.name for p in work.iterdir()) == [src.name]  # nothing left behind


PROCESS_EXAMPLES = int(os.environ.get("TWEENKIT_FUZZ_PROCESSES", "24"))


@_budget(PROCESS_EXAMPLES, None)
@given(mutant=mutants())
def test_mutated_files_through_the_console_script_exit_0_1_or_2(mutant, tmp_path):
    """What a CI step sees: the process's own exit code. A thread alive at exit once turned clean
    errors into an abort (exit 134) after the error line; a run may not hang past 60 s either."""
    import subprocess
    import sys

    path, how, data, method = mutant
    work = Path(tempfile.mkdtemp(dir=tmp_path))
    src, out = work / f"in{path.suffix}", work / f"out{path.suffix}"
    src.write_bytes(data)
    args = ["--every", "7"] if path.suffix == ".bvh" else []
    cmd = [sys.executable, "-m", "tweenkit.cli", "complete", str(src), "-o", str(out), "--method", method, *args]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode in (0, 1, 2), (path.name, how, method, res.returncode, res.stderr[-400:])
    assert "Traceback" not in res.stderr and "terminate called" not in res.stderr, res.stderr[-400:]


CHARACTERS = [ASSETS / "gltf" / "CesiumMan_embedded.gltf", ASSETS / "gltf" / "Soldier.glb"]
CROSS = {".gltf": ".usdz", ".glb": ".fbx"}  # each character converted into another format: its meshes read too
CROSS_EXAMPLES = int(os.environ.get("TWEENKIT_FUZZ_CROSS", "40"))


@st.composite
def character_mutants(draw) -> tuple:
    path = draw(st.sampled_from(CHARACTERS))
    data = path.read_bytes()
    numbers = list(NUMBER.finditer(data))
    m = numbers[draw(st.integers(0, len(numbers) - 1))]
    return path, data[: m.start()] + draw(st.sampled_from(REPLACEMENTS)) + data[m.end() :]


@_budget(CROSS_EXAMPLES, timedelta(seconds=60))
@given(mutant=character_mutants())
def test_mutated_characters_converted_to_another_format_keep_the_contract(mutant, cli, tmp_path):
    """A broken mesh, weight or material costs the mesh (a warning), never a traceback or a bad output."""
    path, data = mutant
    work = Path(tempfile.mkdtemp(dir=tmp_path))
    src, out = work / f"in{path.suffix}", work / f"out{CROSS[path.suffix]}"
    src.write_bytes(data)
    res = cli("convert", src, "-o", out, "--first")
    assert res.exception is None or isinstance(res.exception, SystemExit), (path.name, res.exception)
    if res.exit_code == 0:
        written = formats.load(out)
        for clip in written.clips:
            assert np.isfinite(clip.rotations).all() and np.isfinite(clip.positions).all()
        for mesh in written.character().meshes if written.character and written.character() else []:
            assert mesh.problem(written.clips[0].skeleton.num_joints) is None, mesh.name  # no broken mesh written
    else:
        assert res.exit_code in (1, 2), res.output
        assert [ln for ln in res.output.strip().splitlines() if ln.startswith("error: ")] and "Traceback" not in res.output
        assert sorted(p.name for p in work.iterdir()) == [src.name]
