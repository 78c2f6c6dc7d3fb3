"""Bad glTF files: broken hierarchies and accessors, sidecars: a clean one-line error and no file left, or a correct output."""

import base64
import struct

import pytest
from helpers import ASSETS, gltf_variant, one_error_line

from tweenkit import formats

GLTF = ASSETS / "gltf" / "CesiumMan_embedded.gltf"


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
    src = gltf_variant(tmp_path, change)
    out = tmp_path / "out.glb"
    one_error_line(cli("complete", src, "-o", out, "--method", "slerp"), 1, *words)
    assert not out.exists()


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
    src = gltf_variant(tmp_path, change)
    out = tmp_path / "out.glb"
    one_error_line(cli("complete", src, "-o", out, "--method", "slerp"), 1, str(src), *words)
    assert not out.exists()


def test_a_failed_report_leaves_no_gltf_and_no_sidecar(cli, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = tmp_path / "fox.gltf"
    res = cli("complete", ASSETS / "gltf" / "Fox.glb", "-o", out, "--first", "--report", blocker / "r.json")
    one_error_line(res, 2, "cannot write")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
    assert cli("complete", ASSETS / "gltf" / "Fox.glb", "-o", out, "--first", "--report", tmp_path / "r.json").exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "fox.bin", "fox.gltf", "r.json"]
