"""Mutated real files of every format keep the contract: exit 0 with a finite output that reads back,
or exit 1/2 with one ``error:`` line and no file left (issue #15).

Hypothesis draws the mutations (truncation, byte flips, a number replaced by nan/inf/1e309/-1/0/a
huge count/a string/a list, on BVH text, glTF JSON, GLB and USDA) with a fixed budget, the same in
every run; ``make fuzz`` runs a longer one (``TWEENKIT_FUZZ_EXAMPLES``).
"""

import os
import re
import tempfile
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
    )
]
ORIGINALS = {p: p.read_bytes() for p in FILES}
NUMBER = re.compile(rb"-?\d+\.?\d*(?:[eE][-+]?\d+)?")
REPLACEMENTS = [b"nan", b"inf", b"-inf", b"1e309", b"-1", b"0", b"99999999", b'"x"', b"[]", b"2.5"]
EXAMPLES = int(os.environ.get("TWEENKIT_FUZZ_EXAMPLES", "200"))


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
    return path, how, data


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(mutant=mutants())
def test_mutated_files_keep_the_contract(mutant, cli, tmp_path):
    path, how, data = mutant
    work = Path(tempfile.mkdtemp(dir=tmp_path))  # one folder per example (tmp_path is shared by them)
    src, out = work / f"in{path.suffix}", work / f"out{path.suffix}"
    src.write_bytes(data)
    args = ["--every", "7"] if path.suffix == ".bvh" else []
    res = cli("complete", src, "-o", out, "--method", "slerp", *args)
    assert res.exception is None or isinstance(res.exception, SystemExit), (path.name, how, res.exception)
    assert src.read_bytes() == data  # the input is never touched
    if res.exit_code == 0:
        for clip in formats.load(out).clips:  # reads back, finite
            assert np.isfinite(clip.rotations).all() and np.isfinite(clip.positions).all()
    else:
        assert res.exit_code in (1, 2), res.output
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), res.output
        assert sorted(p.name for p in work.iterdir()) == [src.name]  # nothing left behind
