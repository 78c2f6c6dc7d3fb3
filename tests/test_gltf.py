"""glTF/GLB: every real file completed, validated by the Khronos validator, compared with its input."""

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import trimesh
from helpers import ASSETS, hierarchy, raw_block, validate

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.formats import ReadOptions, WriteOptions
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete

GLTF_ASSETS = sorted((ASSETS / "gltf").glob("*.gl*"))
KEPT = (
    "meshes",
    "materials",
    "textures",
    "images",
    "samplers",
    "skins",
    "extensionsUsed",
    "extensionsRequired",
    "extras",
    "asset",
    "cameras",
)


def document(path: Path) -> tuple[dict, bytes]:
    """JSON and buffer 0 of a glTF/GLB, read with pygltflib (not tweenkit's reader)."""
    g = pygltflib.GLTF2().load(str(path))
    if path.suffix == ".glb":
        raw = path.read_bytes()
        (n,) = struct.unpack_from("<I", raw, 12)
        doc, data = json.loads(raw[20 : 20 + n]), g.binary_blob()
    else:
        doc = json.loads(path.read_text())
        uri = doc["buffers"][0]["uri"]
        data = g.decode_data_uri(uri) if uri.startswith("data:") else (path.parent / uri).read_bytes()
    return doc, data


def view_bytes(doc: dict, data: bytes, view: int) -> bytes:
    v = doc["bufferViews"][view]
    assert v["buffer"] == 0
    return data[v.get("byteOffset", 0) : v.get("byteOffset", 0) + v["byteLength"]]


def floats(doc: dict, data: bytes, accessor: int) -> np.ndarray:
    """A plain float accessor as (count, width)."""
    a = doc["accessors"][accessor]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a["type"]]
    assert a["componentType"] == 5126 and "sparse" not in a
    v = doc["bufferViews"][a["bufferView"]]
    stride = v.get("byteStride") or 4 * width
    start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    rows = [np.frombuffer(data, np.float32, width, start + i * stride) for i in range(a["count"])]
    return np.array(rows, dtype=np.float64).reshape(a["count"], width)


def key_values(doc: dict, data: bytes, anim: dict, joint_nodes: set[int]) -> dict[tuple[int, str], tuple[np.ndarray, np.ndarray]]:
    """(node, path) -> (key times, values) of an animation's joint channels."""
    out = {}
    for c in anim["channels"]:
        node, target = c["target"].get("node"), c["target"]["path"]
        if node in joint_nodes and target in ("translation", "rotation", "scale"):
            s = anim["samplers"][c["sampler"]]
            values = floats(doc, data, s["output"])
            if s.get("interpolation") == "CUBICSPLINE":
                values = values.reshape(-1, 3, values.shape[1])[:, 1]
            out[(node, target)] = (floats(doc, data, s["input"])[:, 0], values)
    return out


def assert_keys_kept(src: Path, out: Path, anim_pairs: list[tuple[int, int]]) -> None:
    """At every key time of every joint channel of the input, the output has the same value."""
    a_doc, a_data = document(src)
    b_doc, b_data = document(out)
    joints = {j for s in a_doc["skins"] for j in s["joints"]}
    for ia, ib in anim_pairs:
        before = key_values(a_doc, a_data, a_doc["animations"][ia], joints)
        after = key_values(b_doc, b_data, b_doc["animations"][ib], joints)
        for (node, target), (times, values) in before.items():
            if (node, target) not in after:  # unanimated now: holds the node's rest value, which was the key
                continue
            t_out, v_out = after[(node, target)]
            at = np.searchsorted(t_out, times.astype(np.float32))
            assert np.all(t_out[at] == times.astype(np.float32)), (out.name, node, target)
            got = v_out[at]
            if target == "rotation":
                err = np.degrees(
                    quat.angle(got[:, [3, 0, 1, 2]], values[:, [3, 0, 1, 2]] / np.linalg.norm(values, axis=1, keepdims=True))
                )
                assert err.max() < 1e-3, (out.name, node)
            else:
                assert np.abs(got - values).max() <= 1e-5 * max(1.0, np.abs(values).max()), (out.name, node, target)


@pytest.fixture(scope="module")
def completed(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("gltf")
    done = {}
    for src in GLTF_ASSETS:
        target = out / src.name
        complete(src, target, CompletionOptions(method="slerp"))
        done[src.name] = target
    return done


def test_every_file_completes_and_validates(completed):
    inputs = validate(*GLTF_ASSETS)
    outputs = validate(*completed.values())
    for name in completed:
        assert outputs[name] <= inputs[name], (name, outputs[name] - inputs[name])
    for path in completed.values():  # trimesh, an independent reader, loads every output
        scene = trimesh.load(path, force="scene")
        assert len(scene.geometry) > 0 or "BrainStem" in path.name


def test_untouched_parts_are_byte_identical(completed):
    for src in GLTF_ASSETS:
        out = completed[src.name]
        a_doc, a_data = document(src)
        b_doc, b_data = document(out)
        for key in KEPT:
            assert a_doc.get(key) == b_doc.get(key), (src.name, key)
        assert a_doc["nodes"] == b_doc["nodes"]  # rest poses unchanged
        used = {
            acc
            for m in a_doc.get("meshes", [])
            for p in m["primitives"]
            for acc in [*p["attributes"].values(), p.get("indices")]
            if acc is not None
        }
        used |= {s["inverseBindMatrices"] for s in a_doc.get("skins", []) if "inverseBindMatrices" in s}
        views = {a_doc["accessors"][i]["bufferView"] for i in used if "bufferView" in a_doc["accessors"][i]}
        views |= {img["bufferView"] for img in a_doc.get("images", []) if "bufferView" in img}
        for m in a_doc.get("meshes", []):  # Draco: compressed views carried over as they were
            for p in m["primitives"]:
                draco = p.get("extensions", {}).get("KHR_draco_mesh_compression")
                if draco:
                    views.add(draco["bufferView"])
        for v in views:
            assert a_doc["bufferViews"][v] == b_doc["bufferViews"][v]
            assert view_bytes(a_doc, a_data, v) == view_bytes(b_doc, b_data, v), (src.name, v)
        assert_keys_kept(src, out, [(i, i) for i in range(len(a_doc["animations"]))])


def test_robot_expressive_clips_skins_and_morph_weights(completed):
    a_doc, _ = document(ASSETS / "gltf" / "RobotExpressive.glb")
    b_doc, _ = document(completed["RobotExpressive.glb"])
    assert len(b_doc["animations"]) == 14 and len(b_doc["skins"]) == 2
    assert [a["name"] for a in a_doc["animations"]] == [a["name"] for a in b_doc["animations"]]
    for a, b in zip(a_doc["animations"], b_doc["animations"]):
        weights_a = [
            (c["target"]["node"], a["samplers"][c["sampler"]]) for c in a["channels"] if c["target"]["path"] == "weights"
        ]
        weights_b = [
            (c["target"]["node"], b["samplers"][c["sampler"]]) for c in b["channels"] if c["target"]["path"] == "weights"
        ]
        assert weights_a and weights_a == weights_b  # the same samplers, the same accessors


def test_keep_original_and_one_animation(tmp_path):
    src = ASSETS / "gltf" / "Fox.glb"
    out = tmp_path / "fox.glb"
    rep = complete(src, out, read_options=ReadOptions(animation="Walk"), write_options=WriteOptions(keep_original=True)).report
    assert rep.source["animations"] == ["Walk"]
    a_doc, _ = document(src)
    b_doc, _ = document(out)
    assert [a["name"] for a in b_doc["animations"]] == ["Survey", "Walk", "Run", "Walk-tweened"]
    assert b_doc["animations"][:3] == a_doc["animations"]  # every source animation as it was
    assert_keys_kept(src, out, [(1, 3)])
    assert validate(out)["fox.glb"] == set()


def test_gltf_with_external_bin_gives_gltf_with_bin(tmp_path):
    glb = ASSETS / "gltf" / "Fox.glb"
    a_doc, data = document(glb)
    folder = tmp_path / "in"
    folder.mkdir()
    a_doc["buffers"][0]["uri"] = "fox data.bin"
    (folder / "fox data.bin").write_bytes(data)
    (folder / "fox.gltf").write_text(json.dumps(a_doc))
    out = tmp_path / "out" / "fox_done.gltf"
    complete(folder / "fox.gltf", out, read_options=ReadOptions(first=True))
    b_doc = json.loads(out.read_text())
    assert b_doc["buffers"][0]["uri"] == "fox_done.bin" and (out.parent / "fox_done.bin").exists()
    assert validate(out)["fox_done.gltf"] == set()
    assert_keys_kept(folder / "fox.gltf", out, [(0, 0)])


def test_bvh_to_gltf_valid_and_round_trips(bandai_clips, tmp_path):
    made = []
    for src in bandai_clips:
        for ext in ("glb", "gltf"):
            out, back = tmp_path / f"{src.stem}.{ext}", tmp_path / f"{src.stem}.{ext}.bvh"
            formats.save(formats.load(src), out)
            made.append(out)
            formats.save(formats.load(out), back)
            a, b = raw_block(src.read_text()), raw_block(back.read_text())
            assert a.shape == b.shape and np.abs(a - b).max() <= 1e-4, (src.name, ext)
            assert hierarchy(src) == hierarchy(back)
    for name, errors in validate(*made).items():
        assert errors == set(), name  # made from scratch: zero errors
    for path in made:
        scene = trimesh.load(path, force="scene")  # bone geometry, visible in any viewer
        assert sum(len(g.vertices) for g in scene.geometry.values()) > 0
        doc, _ = document(path)
        assert len(doc["skins"]) == 1 and len(doc["animations"]) == 1


def test_draco_brainstem_needs_no_decoder(completed, tmp_path):
    """The compressed meshes are carried as they were: same extension objects, same bytes, no decoder loaded."""
    a_doc, a_data = document(ASSETS / "gltf" / "BrainStem.glb")
    b_doc, b_data = document(completed["BrainStem.glb"])
    assert "KHR_draco_mesh_compression" in b_doc["extensionsRequired"]
    draco = [p["extensions"]["KHR_draco_mesh_compression"] for m in a_doc["meshes"] for p in m["primitives"]]
    assert draco and draco == [p["extensions"]["KHR_draco_mesh_compression"] for m in b_doc["meshes"] for p in m["primitives"]]
    for d in draco:
        assert view_bytes(a_doc, a_data, d["bufferView"]) == view_bytes(b_doc, b_data, d["bufferView"])
    # nothing decoded them: written back into GLB, in a fresh process, no Draco decoder is loaded
    script = (
        "import sys; from tweenkit import formats; "
        f"formats.save(formats.load({str(ASSETS / 'gltf' / 'BrainStem.glb')!r}), {str(tmp_path / 'b.glb')!r}); "
        "print([m for m in sys.modules if 'draco' in m.lower()])"
    )
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and run.stdout.strip() == "[]", (run.stdout, run.stderr[-1000:])


def broken_files(tmp_path: Path) -> dict[str, Path]:
    fox = ASSETS / "gltf" / "Fox.glb"
    doc, data = document(fox)
    files = {}
    no_anim = dict(doc)
    no_anim.pop("animations")
    files["no animation"] = _glb(tmp_path / "static.glb", no_anim, data)
    files["truncated"] = tmp_path / "truncated.glb"
    files["truncated"].write_bytes(fox.read_bytes()[: fox.stat().st_size // 2])
    past = json.loads(json.dumps(doc))
    past["accessors"][past["animations"][0]["samplers"][0]["output"]]["count"] *= 50
    files["past buffer"] = _glb(tmp_path / "past.glb", past, data)
    for label, value in (("zero", 0.0), ("nan", float("nan"))):
        bad = bytearray(data)
        rot = next(
            s for a in doc["animations"] for c, s in zip(a["channels"], a["samplers"]) if c["target"]["path"] == "rotation"
        )
        acc = doc["accessors"][rot["output"]]
        view = doc["bufferViews"][acc["bufferView"]]
        at = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        bad[at : at + 16] = struct.pack("<4f", *([value] * 4))
        files[f"{label} rotation"] = _glb(tmp_path / f"{label}.glb", doc, bytes(bad))
    return files


def _glb(path: Path, doc: dict, data: bytes) -> Path:
    from tweenkit.formats.gltf import _write_glb

    _write_glb(doc, data, path)
    return path


def test_bad_files_are_one_line_errors(cli, tmp_path):
    for label, path in broken_files(tmp_path).items():
        out = tmp_path / "out" / f"{path.stem}.glb"
        res = cli("complete", path, "-o", out)
        lines = [ln for ln in res.output.splitlines() if ln.strip()]
        assert res.exit_code == 1 and len(lines) == 1 and path.name in lines[0], (label, res.output)
        assert not out.exists() and (not out.parent.exists() or not list(out.parent.iterdir())), label


def test_slightly_non_unit_rotations_are_normalised(tmp_path):
    fox = ASSETS / "gltf" / "Fox.glb"
    doc, data = document(fox)
    bad = bytearray(data)
    anim = doc["animations"][0]
    rot = next(s for c, s in zip(anim["channels"], anim["samplers"]) if c["target"]["path"] == "rotation")
    values = floats(doc, data, rot["output"])
    acc = doc["accessors"][rot["output"]]
    at = doc["bufferViews"][acc["bufferView"]].get("byteOffset", 0) + acc.get("byteOffset", 0)
    bad[at : at + values.nbytes // 2] = (values * 1.001).astype(np.float32).tobytes()
    src = _glb(tmp_path / "fox.glb", doc, bytes(bad))
    clip = formats.read(src)
    assert np.allclose(np.linalg.norm(clip.rotations, axis=-1), 1.0)


def test_second_skin(tmp_path):
    src = ASSETS / "gltf" / "RobotExpressive.glb"
    out = tmp_path / "robot.glb"
    rep = complete(src, out, read_options=ReadOptions(skin=1, animation="Wave")).report
    assert rep.source["skin"] == 1 and rep.source["skins"] == 2
    a_doc, _ = document(src)
    assert_keys_kept(src, out, [(a_doc["animations"].index(next(a for a in a_doc["animations"] if a["name"] == "Wave")),) * 2])


@pytest.mark.parametrize(
    "src,via",
    [
        ("gltf/Xbot.glb", "usda"),
        ("gltf/CesiumMan_embedded.gltf", "bvh"),
        ("usd/CesiumMan_usdwg.usdz", "glb"),
        ("bvh/bvhpython_test_mocapbank.bvh", "gltf"),
    ],
)
def test_convert_between_formats(cli, src, via, tmp_path):
    """convert keeps every frame: the joints' world positions match, whatever the format pair."""
    src = ASSETS / src
    out = tmp_path / f"out.{via}"
    res = cli("convert", src, "-o", out, "--json")
    assert res.exit_code == 0, res.output
    a, b = formats.read(src), formats.read(out)
    assert a.skeleton.num_joints == b.skeleton.num_joints and a.num_frames == b.num_frames
    pa, pb = a.global_transforms()[1], b.global_transforms()[1]
    size = np.ptp(pa[0], axis=0).max()
    assert np.abs(pa - pb).max() < 1e-4 * size  # the same pose in the same place, frame for frame


def test_complete_any_pair(cli, bandai_clips, tmp_path):
    src = bandai_clips[0]
    for ext in ("usdz", "glb"):
        out = tmp_path / f"done.{ext}"
        res = cli("complete", src, "-o", out, "--every", "10")
        assert res.exit_code == 0, res.output
        done = formats.read(out)
        a = formats.read(src)
        keys = np.arange(0, a.num_frames, 10)
        assert done.num_frames == a.num_frames
        assert np.degrees(quat.angle(done.rotations[keys], a.rotations[keys])).max() < 1e-3


def test_a_joint_keyed_less_often_is_interpolated_on_its_own_keys(bandai_clips, tmp_path):
    """One joint keyed at 2 times (STEP, as a blocking pass exports), the others at every frame."""
    made = tmp_path / "made.glb"
    formats.save(formats.load(bandai_clips[0]), made)
    doc, data = document(made)
    anim = doc["animations"][0]
    channel = next(c for c in anim["channels"] if c["target"]["path"] == "rotation" and c["target"]["node"] == 5)
    sampler = anim["samplers"][channel["sampler"]]
    times = floats(doc, data, sampler["input"])[:, 0]
    values = floats(doc, data, sampler["output"])
    ends = [0, len(times) // 2]
    blob = bytearray(data)
    for array, kind in ((times[ends].reshape(-1, 1), "SCALAR"), (values[ends], "VEC4")):
        raw = array.astype(np.float32).tobytes()
        doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(raw)})
        blob.extend(raw)
        acc = {"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5126, "count": 2, "type": kind}
        if kind == "SCALAR":
            acc.update(min=[float(array.min())], max=[float(array.max())])
        doc["accessors"].append(acc)
    sampler.update(input=len(doc["accessors"]) - 2, output=len(doc["accessors"]) - 1, interpolation="STEP")
    doc["buffers"][0]["byteLength"] = len(blob)
    src = _glb(tmp_path / "step.glb", doc, bytes(blob))
    out = tmp_path / "step_done.glb"
    complete(src, out)
    clip = formats.read(out)
    j = formats.read(src).skeleton.names.index(doc["nodes"][5]["name"])
    t0, t1 = times[ends]
    inside = (clip.frame_times > t0 + 1e-6) & (clip.frame_times < t1 - 1e-6)
    q0, q1 = values[ends][:, [3, 0, 1, 2]]
    a = (clip.frame_times[inside] - t0) / (t1 - t0)
    expected = quat.slerp(np.repeat(q0[None], inside.sum(), 0), np.repeat(q1[None], inside.sum(), 0), a)
    assert np.degrees(quat.angle(clip.rotations[inside, j], expected)).max() < 1e-3  # SLERP between its own two keys
    assert_keys_kept(src, out, [(0, 0)])


def test_a_bvh_written_as_gltf_names_its_animation_after_the_file(cli, tmp_path):
    """Blender shows the action as NAME_Hips: the clip's name, not a generic 'animation'."""
    import pygltflib

    src = ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"
    out = tmp_path / "walk.glb"
    res = cli("convert", src, "-o", out)
    assert res.exit_code == 0, res.output
    assert [a.name for a in pygltflib.GLTF2().load(str(out)).animations] == ["ganimator_Joe_Walk-In-Circle"]
