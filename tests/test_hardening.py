"""Bad files and bad options: a clean one-line error and no file left, or a correct output (issue #15's cases)."""

import base64
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ASSETS, TINY

from tweenkit import formats

GLTF = ASSETS / "gltf" / "CesiumMan_embedded.gltf"


def broken_gltf(tmp_path: Path, change) -> Path:
    doc = json.loads(GLTF.read_text())
    change(doc)
    out = tmp_path / "broken.gltf"
    out.write_text(json.dumps(doc))
    return out


def one_error_line(res, code: int, *words: str) -> None:
    assert res.exit_code == code, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and all(w in lines[0] for w in words), res.output


def make_cycle(doc: dict) -> None:
    """The root joint moved under one of its own descendants."""
    root, below = doc["skins"][0]["joints"][0], doc["skins"][0]["joints"][3]
    for n in doc["nodes"]:
        if root in n.get("children", []):
            n["children"].remove(root)
    doc["nodes"][below].setdefault("children", []).append(root)


@pytest.mark.parametrize(
    "change, words",
    [
        (make_cycle, ("cycle",)),
        (
            lambda d: d["nodes"][d["skins"][0]["joints"][5]].setdefault("children", []).append(d["skins"][0]["joints"][9]),
            ("two parents",),
        ),
        (lambda d: d["skins"][0]["joints"].append(len(d["nodes"]) + 7), ("skin joint", "not a node index")),
        (lambda d: d["nodes"][0].__setitem__("children", [10**9]), ("not a node index",)),
    ],
)
def test_broken_gltf_hierarchies(change, words, cli, tmp_path):
    src = broken_gltf(tmp_path, change)
    out = tmp_path / "out.glb"
    one_error_line(cli("complete", src, "-o", out, "--method", "slerp"), 1, *words)
    assert not out.exists()


def test_infinite_bvh_offset_is_refused(cli, tmp_path):
    src = tmp_path / "inf.bvh"
    src.write_text(TINY.replace("OFFSET 0 -1.5e1 0", "OFFSET 0 -1e999 0"))
    one_error_line(cli("complete", src, "-o", tmp_path / "o.bvh", "--every", "1"), 1, "not finite")


@pytest.mark.parametrize(
    "args, words", [(["--fps", "inf"], ("--fps",)), (["--keys", "0,1e26"], ("--keys",)), (["--fps", "nan"], ("--fps",))]
)
def test_bad_numbers_are_usage_errors(args, words, cli, bandai_clips, tmp_path):
    one_error_line(cli("complete", bandai_clips[0], "-o", tmp_path / "o.bvh", "--method", "slerp", *args), 2, *words)


def test_outputs_that_cannot_be_written(cli, bandai_clips, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    one_error_line(
        cli("complete", bandai_clips[0], "-o", blocker / "o.bvh", "--every", "5", "--method", "slerp"), 2, "cannot write"
    )
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who may write anywhere")
        one_error_line(
            cli("complete", bandai_clips[0], "-o", locked / "o.bvh", "--every", "5", "--method", "slerp"), 2, "cannot write"
        )
    finally:
        os.chmod(locked, 0o700)


def test_a_report_that_cannot_be_written_stops_the_run_before_the_output(cli, bandai_clips, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = tmp_path / "o.bvh"
    one_error_line(
        cli("complete", bandai_clips[0], "-o", out, "--every", "5", "--method", "slerp", "--report", blocker / "r.json"),
        2,
        "cannot write",
    )
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_a_gltf_outputs_sidecar_counts_as_an_existing_output(cli, tmp_path):
    out = tmp_path / "cesium.gltf"
    (tmp_path / "cesium.bin").write_bytes(b"somebody's buffer")
    one_error_line(cli("convert", ASSETS / "gltf" / "Fox.glb", "-o", out, "--first"), 2, "cesium.bin exists")
    assert (tmp_path / "cesium.bin").read_bytes() == b"somebody's buffer" and not out.exists()
    assert cli("convert", ASSETS / "gltf" / "Fox.glb", "-o", out, "--first", "--force").exit_code == 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


def test_a_keyed_gltf_completed_without_options_reads_back_and_converts(cli, tmp_path):
    """Fox's Survey and Walk keys lie on a 24 fps grid: the output keeps that grid (30 fps plus the 24 fps
    keys was unevenly spaced). Its Run has a key off that grid (a 0.2 s step), which stays a frame of its own."""
    out = tmp_path / "fox.glb"
    assert cli("complete", ASSETS / "gltf" / "Fox.glb", "-o", out).exit_code == 0
    clips = {c.meta.name: c for c in formats.load(out).clips}
    assert clips["Survey"].evenly_spaced() and clips["Walk"].evenly_spaced() and abs(clips["Walk"].fps - 24) < 0.01
    res = cli("convert", out, "-o", tmp_path / "fox.bvh", "--animation", "Walk")
    assert res.exit_code == 0, res.output


def test_the_console_scripts_usage_errors_are_one_line(tmp_path):
    exe = Path(sys.executable).with_name("tweenkit")
    for args in (["complete", "x.bvh", "--no-such-option"], ["complete"], ["no-such-command"]):
        run = subprocess.run([exe, *args], capture_output=True, text=True)
        assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1 and run.stderr.startswith("error: "), run.stderr


def test_a_joint_chain_thousands_deep(cli, tmp_path):
    depth = 3000
    lines = [
        "HIERARCHY",
        "ROOT j0",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for j in range(1, depth):
        lines += [f"JOINT j{j}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * depth
    row = " ".join(["0"] * (6 + 3 * (depth - 1)))
    lines += ["MOTION", "Frames: 3", "Frame Time: 0.0333333", row, row, row]
    src = tmp_path / "deep.bvh"
    src.write_text("\n".join(lines) + "\n")
    res = cli("complete", src, "-o", tmp_path / "deep_out.bvh", "--every", "2", "--method", "slerp")
    assert res.exit_code == 0, res.output
    assert formats.read(tmp_path / "deep_out.bvh").skeleton.num_joints == depth


def test_a_stage_with_zero_time_codes_per_second(cli, tmp_path):
    text = (ASSETS / "usd" / "pixar_testUsdImagingGLSkeleton_skeleton.usda").read_text()
    src = tmp_path / "zero.usda"
    src.write_text(text.replace("#usda 1.0\n(", "#usda 1.0\n(\n    timeCodesPerSecond = 0", 1))
    one_error_line(cli("complete", src, "-o", tmp_path / "o.usda", "--method", "slerp"), 1, "timeCodesPerSecond")


def channel_accessor(doc: dict, path: str) -> dict:
    """The output accessor of the first animation's second ``path`` channel."""
    anim = doc["animations"][0]
    channel = [c for c in anim["channels"] if c["target"]["path"] == path][1]
    return doc["accessors"][anim["samplers"][channel["sampler"]]["output"]]


def set_first_value(doc: dict, path: str, value: float) -> None:
    """Overwrite the first float of a ``path`` channel's output in the document's data-URI buffer."""
    acc = channel_accessor(doc, path)
    view = doc["bufferViews"][acc["bufferView"]]
    buffer = doc["buffers"][view["buffer"]]
    head, data = buffer["uri"].split(",", 1)
    raw = bytearray(base64.b64decode(data))
    at = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    raw[at : at + 4] = struct.pack("<f", value)
    buffer["uri"] = head + "," + base64.b64encode(bytes(raw)).decode()


def joint_node(doc: dict) -> dict:
    return doc["nodes"][doc["skins"][0]["joints"][1]]


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda d: channel_accessor(d, "scale").__setitem__("type", "MAT4"), ("is MAT4 where VEC3 is needed",)),
        (lambda d: channel_accessor(d, "scale").__setitem__("type", "VEC4"), ("is VEC4 where VEC3 is needed",)),
        (lambda d: channel_accessor(d, "rotation").__setitem__("type", "VEC3"), ("is VEC3 where VEC4 is needed",)),
        (lambda d: channel_accessor(d, "rotation").__setitem__("byteOffset", -16), ("byteOffset is -16",)),
        (
            lambda d: d["bufferViews"][channel_accessor(d, "rotation")["bufferView"]].__setitem__("byteOffset", -16),
            ("buffer view", "byteOffset is -16"),
        ),
        (lambda d: channel_accessor(d, "rotation").__setitem__("count", "49"), ("count is '49'",)),
        (lambda d: channel_accessor(d, "rotation").__setitem__("count", [49]), ("count is [49]",)),
        (lambda d: joint_node(d).__setitem__("translation", [0, 1]), ("'translation' is not a list of 3 numbers",)),
        (lambda d: joint_node(d).__setitem__("rotation", [0, 0, 1]), ("'rotation' is not a list of 4 numbers",)),
        (lambda d: joint_node(d).__setitem__("scale", [1, 1, 1, 1]), ("'scale' is not a list of 3 numbers",)),
        (lambda d: joint_node(d).__setitem__("translation", ["a", 0, 0]), ("'translation' is not a list of 3 numbers",)),
        (
            lambda d: joint_node(d).__setitem__("translation", [0, float("inf"), 0]),
            ("'translation' holds a number that is not finite",),
        ),
        (lambda d: set_first_value(d, "translation", float("inf")), ("translations", "not finite")),
        (lambda d: set_first_value(d, "translation", 3e38), ("translations", "32-bit floats")),
        (lambda d: set_first_value(d, "scale", float("inf")), ("scales are zero or not finite",)),
        (lambda d: set_first_value(d, "rotation", float("nan")), ("rotation", "not a number")),
    ],
)
def test_malformed_gltf_accessors_and_nodes(change, words, cli, tmp_path):
    src = broken_gltf(tmp_path, change)
    out = tmp_path / "out.glb"
    one_error_line(cli("complete", src, "-o", out, "--method", "slerp"), 1, str(src), *words)
    assert not out.exists()


def test_a_bvh_joint_with_four_rotation_channels(cli, tmp_path):
    src = tmp_path / "four.bvh"
    src.write_text(
        TINY.replace("CHANNELS 3 Xrotation Zrotation Yrotation", "CHANNELS 4 Xrotation Zrotation Yrotation Xrotation").replace(
            "5 6 7\n", "5 6 7 8\n"
        )
    )
    one_error_line(cli("complete", src, "-o", tmp_path / "o.bvh", "--every", "1"), 1, str(src), "'Leg' lists a channel twice")


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("Frame Time: 0.0333333", "Frame Time: 1e309", ("line 18", "Frame Time 1e309", "not a plausible rate")),
        (
            "Frame Time: 0.0333333",
            "Frame Time: 1e-300",
            ("line 18", "not a plausible rate"),
        ),  # 1e300 fps: the report's jerk overflowed
        (
            "OFFSET 0 -10 0",
            "OFFSET -1e309 0.000015 -0.001136",
            ("line 12", "'-1e309' is not finite"),
        ),  # an End Site's: it was written back as -inf
        ("OFFSET 0 -1.5e1 0", "OFFSET 0 nan 0", ("line 8", "'nan' is not finite")),
        ("1.5e0 2 3 -10 20 190 5 6 7", "1.5e0 2 3 -10 20 1e309 5 6 7", ("frame 1", "'1e309' is not finite")),
        ("1.5e0 2 3 -10 20 190 5 6 7", "1.5e0 2 3 -10 20 1e300 5 6 7", ("frame 1", "'1e300'", "beyond any pose's values")),
    ],
)
def test_bvh_numbers_that_are_not_finite_or_plausible(old, new, words, cli, tmp_path):
    src = tmp_path / "bad.bvh"
    src.write_text(TINY.replace(old, new))
    out = tmp_path / "o.bvh"
    one_error_line(cli("complete", src, "-o", out, "--every", "1"), 1, str(src), *words)
    assert not out.exists()


def test_a_usd_rate_past_any_motions_is_refused(cli, tmp_path):
    text = (ASSETS / "usd" / "pixar_testUsdImagingGLSkeleton_skeleton.usda").read_text()
    src = tmp_path / "fast.usda"
    src.write_text(text.replace("#usda 1.0\n(", "#usda 1.0\n(\n    timeCodesPerSecond = 1e300", 1))
    one_error_line(
        cli("complete", src, "-o", tmp_path / "o.usda", "--method", "slerp"), 1, str(src), "frames per second", "not plausible"
    )


ARM = ASSETS / "usd" / "pixar_skinnedArm.usda"  # Shoulder/Elbow/Hand, the Elbow animated


def usd_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = ARM.read_text()
    assert old in text
    out = tmp_path / "arm.usda"
    out.write_text(text.replace(old, new, 1))
    return out


REST = """        uniform matrix4d[] restTransforms = [
            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)),
            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,2,1)),
            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,2,1))
        ]"""


@pytest.mark.parametrize(
    "old, new, words",
    [
        (REST, REST.replace("(0,0,2,1))\n        ]", "(0,inf,2,1))\n        ]"), ("rest transforms", "not finite")),
        (
            REST,
            REST.replace(",\n            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,2,1))\n        ]", "\n        ]"),
            ("2 restTransforms for 3 joints",),
        ),
        ("half3[] scales = [(1,1,1)]", "half3[] scales = [(70000,1,1)]", ("'Elbow'", "scales are zero or not finite")),
        ("float3[] translations = [(0,0,2)]", "float3[] translations = [(0,inf,2)]", ("translations", "not finite")),
        (
            "rel skel:animationSource = </Model/Skel/Anim>",
            "rel skel:animationSource = </Model/Skel/Nowhere>",
            ("animationSource points to /Model/Skel/Nowhere",),
        ),
        (
            'uniform token[] joints = ["Shoulder/Elbow"]',
            'uniform token[] joints = ["Shoulder/Elbow", "Shoulder/Elbow/Hand"]',
            ("1 rotations for 2 joints",),
        ),
    ],
)
def test_malformed_usd_skeletons(old, new, words, cli, tmp_path):
    src = usd_variant(tmp_path, old, new)
    out = tmp_path / "out.usda"
    one_error_line(cli("complete", src, "-o", out, "--method", "slerp", "--every", "1"), 1, str(src), *words)
    assert not out.exists()


def test_a_usd_skeleton_without_rest_transforms_rests_in_its_bind_pose(cli, tmp_path):
    src = usd_variant(tmp_path, REST, "")
    out = tmp_path / "out.usda"
    assert cli("complete", src, "-o", out, "--method", "slerp", "--fps", "24").exit_code == 0
    with_rest, without = formats.read(ARM), formats.read(src)
    assert np.allclose(with_rest.skeleton.offsets, without.skeleton.offsets)
    assert np.allclose(with_rest.positions, without.positions) and np.allclose(with_rest.rotations, without.rotations)
    assert formats.read(out).num_frames > without.num_frames


def test_a_usd_skeleton_with_a_joint_its_animation_leaves_out(cli, tmp_path):
    src = usd_variant(
        tmp_path,
        'uniform token[] joints = ["Shoulder", "Shoulder/Elbow", "Shoulder/Elbow/Hand"]',
        'uniform token[] joints = ["Shoulder", "Shoulder/Elbow", "Shoulder/Elbow/Hand", "Shoulder/Elbow/Hand/Tip"]',
    )
    text = src.read_text()
    text = text.replace(
        "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,4,1)) \n",
        "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,4,1)),\n((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,5,1))\n",
    )
    text = text.replace("(0,0,2,1))\n        ]", "(0,0,2,1)),\n            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,1,1))\n        ]")
    src.write_text(text)
    out = tmp_path / "out.usda"
    assert cli("complete", src, "-o", out, "--method", "slerp", "--fps", "24").exit_code == 0
    done = formats.read(out)
    assert done.skeleton.num_joints == 4 and np.allclose(done.positions[:, 3], [0, 0, 1])  # the Tip stays at rest


def test_a_failed_report_leaves_no_gltf_and_no_sidecar(cli, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = tmp_path / "fox.gltf"
    res = cli("complete", ASSETS / "gltf" / "Fox.glb", "-o", out, "--first", "--report", blocker / "r.json")
    one_error_line(res, 2, "cannot write")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
    assert cli("complete", ASSETS / "gltf" / "Fox.glb", "-o", out, "--first", "--report", tmp_path / "r.json").exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "fox.bin", "fox.gltf", "r.json"]
