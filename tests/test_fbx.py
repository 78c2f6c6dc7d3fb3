"""FBX in and out (issue #47), on the shared FBX files from Blender, Maya, 3ds Max and MotionBuilder.

Reading is checked against ufbx's own evaluation of every joint at every frame (a second path
through the library: ``evaluate_transform`` per joint and time, not the bake tweenkit reads), in
a child process, so a crash of ufbx's binding shows as a failure and not as a dead test run.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ASSETS

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.formats import fbx_tree
from tweenkit.formats.fbx import records_of
from tweenkit.formats.fbx_tree import Record

pytest.importorskip("ufbx")

FBX = sorted((ASSETS / "fbx").glob("*.[fF][bB][xX]"))
STATIC = {"ufbx__maya_human_ik_6100_ascii.fbx"}  # its one take keys nothing (the manifest: "bake: 0 nodes")
ANIMATED = [p for p in FBX if p.name not in STATIC]
BLENDER = shutil.which("blender")

# Run in a child: tweenkit's reading of each file against ufbx's evaluate_transform at every frame.
AGREEMENT = """
import json, sys
import numpy as np
import ufbx
from tweenkit import formats
from tweenkit.core import quat

out = {}
for path in sys.argv[1:]:
    doc = formats.load(path)
    formats.load(path)  # twice: a second read must not crash either
    sc = doc.source.scene
    s = ufbx.load_file(path)
    nl = s.nodes
    nodes = [nl[i] for i in range(len(nl))]
    del nl
    by_name = {}
    for n in nodes:
        by_name.setdefault(n.name, n)
    sl = s.anim_stacks
    stacks = {st.name: st for st in [sl[i] for i in range(len(sl))]}  # each list item fetched once
    del sl
    rows = []
    for clip, stack in zip(doc.clips, doc.source.stacks):
        anim = stacks[stack.name].anim
        ref = np.array([[[*(tr := ufbx.evaluate_transform(anim, by_name[n], float(t))).translation,
                          tr.rotation.w, tr.rotation.x, tr.rotation.y, tr.rotation.z]
                         for n in sc.names] for t in clip.frame_times])
        g = clip.skeleton.rest_pose().global_transforms()[1][0] / sc.unit_cm
        height = max(float(np.ptp(g, axis=0).max()), 1e-9)
        rows.append({
            "stack": stack.name, "frames": clip.num_frames,
            "position": float(np.abs(ref[..., :3] - stack.translation).max() / height),
            "degrees": float(np.degrees(quat.angle(ref[..., 3:], stack.rotation)).max()),
        })
        del anim
    out[path] = {"joints": len(sc.names), "stacks": rows}
print(json.dumps(out))
"""


def _child(script: str, *args) -> dict:
    run = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, (run.returncode, run.stderr[-3000:])  # 139 would be ufbx's binding crashing
    return json.loads(run.stdout.strip().splitlines()[-1])


def _close_to_ufbx(result: dict) -> None:
    for path, entry in result.items():
        assert entry["stacks"], path
        for row in entry["stacks"]:
            assert row["position"] < 1e-4 and row["degrees"] < 0.01, (path, row)


def test_every_shared_fbx_reads_as_ufbx_evaluates_it():
    result = _child(AGREEMENT, *ANIMATED)
    assert set(result) == {str(p) for p in ANIMATED}
    _close_to_ufbx(result)
    frames = {Path(p).name: [r["frames"] for r in e["stacks"]] for p, e in result.items()}
    assert frames["ufbx__blender_293_barbarian_7400_binary.fbx"] == [63]  # 63 frames @24 (the manifest)
    assert frames["ufbx__maya_game_sausage_7500_binary_combined.fbx"] == [20, 21, 21]  # three stacks
    assert result[str(ASSETS / "fbx" / "ufbx__maya_human_ik_7400_binary.fbx")]["joints"] == 62  # 30 with PreRotation


def test_a_file_whose_takes_key_nothing_says_so(cli, tmp_path):
    res = cli("convert", ASSETS / "fbx" / "ufbx__maya_human_ik_6100_ascii.fbx", "-o", tmp_path / "x.bvh")
    assert res.exit_code == 1 and "no animation stack moves the skeleton" in res.output
    assert res.output.strip().count("\n") == 0


def test_stacks_are_picked_by_name_or_index(cli, tmp_path):
    path = ASSETS / "fbx" / "ufbx__blender_279_sausage_7400_binary.fbx"
    assert [c.meta.name for c in formats.load(path, animation="Skeleton|Spin").clips] == ["Skeleton|Spin"]
    assert [c.meta.name for c in formats.load(path, animation="2").clips] == ["Skeleton|Wiggle"]
    assert len(formats.load(path, first=True).clips) == 1
    res = cli("convert", path, "-o", tmp_path / "x.bvh", "--animation", "Dance")
    assert res.exit_code == 2 and "Skeleton|Base" in res.output


def test_the_axes_and_unit_become_y_up_centimetres():
    """heaps' 3ds Max biped is Z-up; Blender's barbarian Y-up in metres: both stand up along Y, in cm."""
    for name, head, foot, tall in (
        ("heaps__Model.FBX", "Bip001 Head", "Bip001 L Toe0", (5, 50)),
        ("ufbx__blender_293_barbarian_7400_binary.fbx", "tête", "pied gauche_end", (150, 600)),
    ):
        clip = formats.read(ASSETS / "fbx" / name)
        g = clip.global_transforms()[1][0]
        up = g[clip.skeleton.index(head)] - g[clip.skeleton.index(foot)]
        assert np.argmax(np.abs(up)) == 1 and tall[0] < up[1] < tall[1], (name, up)


def _tree_without_skeleton_curves(path: Path) -> list:
    """The file's records (binary or ASCII) with the AnimationCurveNodes and AnimationCurves (and their
    connections) taken out, and the version the header extension states (an ASCII 7.1 file is written as 7.4)."""
    records = records_of(path.read_bytes())
    header = next(r for r in records if r.name == "FBXHeaderExtension")
    header.children = [c for c in header.children if c.name != "FBXVersion"]
    settings = next(r for r in records if r.name == "GlobalSettings").child("Properties70")
    settings.children = [p for p in settings.children if p.value(0) not in (b"TimeMode", b"CustomFrameRate")]
    objects = next(r for r in records if r.name == "Objects")
    links = next(r for r in records if r.name == "Connections")
    drop = {o.value() for o in objects.children if o.name in ("AnimationCurveNode", "AnimationCurve")}
    kept_objects = [o for o in objects.children if o.value() not in drop]
    kept_links = [c for c in links.children if c.value(1) not in drop and c.value(2) not in drop]
    rest = [r for r in records if r.name not in ("Objects", "Connections")]
    return [(r.name, repr(r.values), repr(r.children)) for r in rest] + [repr(kept_objects), repr(kept_links)]


FBX_7 = [p.name for p in ANIMATED if records_of(p.read_bytes()) is not None]  # binary and ASCII 7.x


def test_ascii_and_binary_7x_files_have_record_trees():
    assert "heaps__Model.FBX" in FBX_7 and len(FBX_7) == 10  # ASCII 7.1 among the nine binary 7.4-7.7 files


@pytest.mark.parametrize("name", FBX_7)
def test_fbx_to_fbx_keeps_the_animation_and_the_rest_of_the_file(cli, tmp_path, name):
    src = ASSETS / "fbx" / name
    out = tmp_path / "out.fbx"
    res = cli("convert", src, "-o", out)
    assert res.exit_code == 0, res.output
    raw = out.read_bytes()
    assert fbx_tree.is_binary(raw) and fbx_tree.version(raw) >= 7400
    assert formats.load(out).source.scene.fps == formats.load(src).source.scene.fps  # a rate left to readers is stated
    _close_to_ufbx(_child(AGREEMENT, out))
    a, b = formats.load(src), formats.load(out)
    for ca, cb in zip(a.clips, b.clips, strict=True):
        assert np.array_equal(ca.frame_times.round(6), cb.frame_times.round(6))
        _same_motion(ca, cb)
    assert _tree_without_skeleton_curves(src) == _tree_without_skeleton_curves(out)  # meshes, skins, materials, the rest


@pytest.mark.parametrize("name", FBX_7)
def test_complete_with_every_frame_a_key_gives_the_same_animation(cli, tmp_path, name):
    """``--method slerp --every 1``: every frame is a key of every joint (keys the user names are every
    joint's, whatever the file's own curve keys), so nothing moves and the file evaluates the same."""
    src = ASSETS / "fbx" / name
    out = tmp_path / "out.fbx"
    res = cli("complete", src, "-o", out, "--method", "slerp", "--every", "1")
    assert res.exit_code == 0, res.output
    _close_to_ufbx(_child(AGREEMENT, out))
    for ca, cb in zip(formats.load(src).clips, formats.load(out).clips, strict=True):
        assert np.array_equal(ca.frame_times.round(6), cb.frame_times.round(6))
        _same_motion(ca, cb)
    assert _tree_without_skeleton_curves(src) == _tree_without_skeleton_curves(out)


def test_a_file_completed_without_key_options_keeps_each_joints_own_curve_keys(cli, tmp_path):
    """Kenney's Maya character keys most joints at 17 of its 21 frames: those are the keys, the rest filled."""
    src = ASSETS / "fbx" / "ufbx__maya_kenney_character_7700_binary.fbx"
    a = formats.read(src)
    mask = a.meta.key_mask.rotation
    assert not mask.all()  # some joints skip some frames
    out, report = tmp_path / "out.fbx", tmp_path / "r.json"
    assert cli("complete", src, "-o", out, "--method", "slerp", "--report", report).exit_code == 0
    b = formats.read(out)
    turn = np.degrees(quat.angle(a.rotations, b.rotations))
    assert turn[mask].max() < 0.01  # its keys exact
    assert json.loads(report.read_text())["clips"][0]["keys"] == a.num_frames  # every frame a key of some joint


def _same_motion(a, b) -> None:
    ra, pa = a.global_transforms()
    rb, pb = b.global_transforms()
    order = [b.skeleton.names.index(n) for n in a.skeleton.names]
    height = np.ptp(pa[0], axis=0).max()
    assert np.abs(pa - pb[:, order]).max() < 1e-4 * height
    assert np.degrees(quat.angle(ra, rb[:, order])).max() < 0.01


@pytest.mark.parametrize("via", ["bvh", "glb", "usda"])
def test_fbx_to_another_format_and_back(tmp_path, via):
    src = ASSETS / "fbx" / "ufbx__maya_kenney_character_7700_binary.fbx"
    a = formats.read(src)
    formats.save(formats.load(src), tmp_path / f"x.{via}")
    formats.save(formats.load(tmp_path / f"x.{via}"), tmp_path / "back.fbx")
    _same_motion(a, formats.read(tmp_path / "back.fbx"))


@pytest.mark.parametrize(
    "source",
    [
        ASSETS / "bvh" / "cmu_60_01_salsa_sl.bvh",
        ASSETS / "gltf" / "Fox.glb",
        ASSETS / "usd" / "RiggedSimple_usdwg.usdz",
    ],
    ids=lambda p: p.name,
)
def test_other_formats_become_a_new_binary_fbx(tmp_path, source):
    out = tmp_path / "new.fbx"
    formats.save(formats.load(source), out)
    raw = out.read_bytes()
    assert fbx_tree.is_binary(raw) and fbx_tree.version(raw) == 7400
    a, b = formats.load(source), formats.load(out)
    assert len(b.clips) == len(a.clips)  # one stack per clip (Fox: three)
    for ca, cb in zip(a.clips, b.clips, strict=True):
        assert cb.meta.name == (ca.meta.name or source.stem)
        at = np.searchsorted(cb.frame_times.round(6), ca.frame_times.round(6))  # the file adds frames of its grid
        assert np.allclose(cb.frame_times[at], ca.frame_times, atol=1e-6)
        _same_motion(ca, cb.frames(at))
    _close_to_ufbx(_child(AGREEMENT, out))


LEGACY = [
    "ufbx__blender_279_sausage_6100_ascii.fbx",
    "ufbx__max_transformed_skin_6100_binary.fbx",
    "ufbx__max7_skin_5000_binary.fbx",
]


@pytest.mark.parametrize("name", LEGACY)
def test_fbx_5_and_6_files_become_binary_7_4_with_every_stack_and_their_meshes(tmp_path, name):
    """FBX 5 and 6 cannot be written back as they are (output is binary 7.4): the new file holds the
    skeleton, every stack and the skinned meshes, skinned by ufbx where the source's lie."""
    src, out = ASSETS / "fbx" / name, tmp_path / "new.fbx"
    a = formats.load(src)
    formats.save(a, out)
    raw = out.read_bytes()
    assert fbx_tree.is_binary(raw) and fbx_tree.version(raw) == 7400
    b = formats.load(out)
    assert [c.meta.name for c in b.clips] == [c.meta.name for c in a.clips]
    for ca, cb in zip(a.clips, b.clips, strict=True):
        at = np.searchsorted(cb.frame_times.round(6), ca.frame_times.round(6))
        _same_motion(ca, cb.frames(at))
    _close_to_ufbx(_child(AGREEMENT, out))
    from scipy.spatial import cKDTree

    ma, mb = a.character().meshes, b.character().meshes
    assert ma and [len(m.faces) for m in ma] == [len(m.faces) for m in mb]  # the same triangles, corner for corner
    for x, y in zip(ma, mb):
        assert np.abs(x.points[x.faces] - y.points[y.faces]).max() < 1e-4 * np.ptp(x.points, axis=0).max()
    clip = a.clips[0]
    g_rot, g_pos = clip.global_transforms()
    world = np.tile(np.eye(4), (clip.skeleton.num_joints, 1, 1))
    world[:, :3, :3], world[:, :3, 3] = quat.to_matrix(g_rot[-1]), g_pos[-1]
    ours = np.concatenate(a.character().skinned(world))
    theirs = np.concatenate(_skinned_by_ufbx(out, float(clip.frame_times[-1] - clip.frame_times[0])))
    distance, _ = cKDTree(theirs).query(ours)  # ufbx skins the written file where tweenkit skins the source
    assert distance.max() < 1e-3 * np.ptp(ours, axis=0).max()


def test_a_rebuilt_fbx_6_file_keeps_the_stacks_not_completed(cli, tmp_path):
    src, out = ASSETS / "fbx" / "ufbx__blender_279_sausage_6100_ascii.fbx", tmp_path / "out.fbx"
    res = cli("complete", src, "-o", out, "--animation", "Spin", "--every", "5", "--method", "slerp")
    assert res.exit_code == 0, res.output
    a, b = formats.load(src), formats.load(out)
    assert [c.meta.name for c in b.clips] == ["Default Take", "Base", "Spin", "Wiggle"]
    for ca, cb in zip(a.clips, b.clips, strict=True):
        at = np.searchsorted(cb.frame_times.round(6), ca.frame_times.round(6))
        if ca.meta.name != "Spin":
            _same_motion(ca, cb.frames(at))  # as they were
    spin = a.clips[2]
    done = b.clips[2].frames(np.searchsorted(b.clips[2].frame_times.round(6), spin.frame_times.round(6)))
    keys = np.arange(0, spin.num_frames, 5)
    _same_motion(spin.frames(keys), done.frames(keys))  # the completed stack's keys exact


def _blender_import(path: Path) -> dict:
    script = Path(__file__).parent / "blender" / "import_fbx.py"
    run = subprocess.run(
        [BLENDER, "-b", "--factory-startup", "--python", script, "--", path], capture_output=True, text=True, timeout=300
    )
    line = next((ln for ln in run.stdout.splitlines() if ln.startswith("TWEENKIT ")), None)
    assert run.returncode == 0 and line, run.stdout[-2000:] + run.stderr[-2000:]
    return json.loads(line[len("TWEENKIT ") :])


@pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (Debian: apt-get install blender)")
def test_blender_imports_every_fbx_tweenkit_writes(tmp_path):
    cases = {
        "from_bvh.fbx": ASSETS / "bvh" / "cmu_08_01_trimmed_ganimator.bvh",
        "rewritten_kenney.fbx": ASSETS / "fbx" / "ufbx__maya_kenney_character_7700_binary.fbx",
        "rewritten_huesitos.fbx": ASSETS / "fbx" / "assimp__huesitos.fbx",
        "rewritten_ascii_heaps.fbx": ASSETS / "fbx" / "heaps__Model.FBX",
        "from_fbx6_ascii_sausage.fbx": ASSETS / "fbx" / "ufbx__blender_279_sausage_6100_ascii.fbx",
        "from_fbx6_max_skin.fbx": ASSETS / "fbx" / "ufbx__max_transformed_skin_6100_binary.fbx",
        "from_fbx5_max7_skin.fbx": ASSETS / "fbx" / "ufbx__max7_skin_5000_binary.fbx",
    }
    for out_name, source in cases.items():
        out = tmp_path / out_name
        doc = formats.load(source)
        formats.save(doc, out)
        clip = formats.read(out)
        seen = _blender_import(out)
        root = clip.skeleton.names[0]  # Blender may turn a root bone under a null into the armature
        bones = [n + (name == root) for n, name in zip(seen["bones"], seen["armatures"])]
        assert clip.skeleton.num_joints in bones, (out_name, seen)
        assert seen["meshes"] == (len(doc.character().meshes) if doc.character else 0), (out_name, seen)
        frames = [round(end - start) + 1 for start, end in seen["actions"].values()]
        assert clip.num_frames in frames, (out_name, clip.num_frames, seen)


def test_complete_twtr_on_a_mixamo_rigged_fbx(cli, tmp_path):
    """A Mixamo character (three.js's Soldier, Mixamo's rig and names) as FBX: TWTR maps it by name."""
    rig = tmp_path / "soldier.fbx"
    assert cli("convert", ASSETS / "gltf" / "Soldier.glb", "-o", rig).exit_code == 0
    out, report = tmp_path / "done.fbx", tmp_path / "report.json"
    res = cli("complete", rig, "-o", out, "--method", "twtr", "--every", "10", "--animation", "Walk", "--report", report)
    assert res.exit_code == 0, res.output
    clip = json.loads(report.read_text())["clips"][0]
    assert clip["method"] == "twtr" and clip["retarget"]["map"] == "mixamo"
    assert clip["checks"]["keyframe_error_deg"] < 1e-3 and np.isfinite(clip["l2p"])
    a = formats.read(rig, animation="Walk")
    b = formats.read(out, animation="Walk")  # the file's other stacks are kept as they were
    keys = np.arange(0, a.num_frames, 10)
    ra, pa = a.frames(keys).global_transforms()
    rb, pb = b.frames(keys).global_transforms()
    assert np.abs(pa - pb).max() < 1e-3 and np.degrees(quat.angle(ra, rb)).max() < 0.01  # keys exact
    assert np.degrees(quat.angle(a.rotations, b.rotations)).max() > 0.1  # and the in-betweens are new


def test_reading_fbx_without_the_extra_names_it(monkeypatch, cli, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ufbx" else real(name, *a))
    res = cli("convert", ASSETS / "fbx" / "assimp__huesitos.fbx", "-o", tmp_path / "h.bvh")
    assert res.exit_code == 2 and "pip install 'tweenkit[fbx]'" in res.output
    assert res.output.strip().count("\n") == 0 and not (tmp_path / "h.bvh").exists()


@pytest.mark.parametrize("cut", [0.05, 0.5, 0.97])
def test_a_cut_short_fbx_is_one_line_and_no_output(cli, tmp_path, cut):
    raw = (ASSETS / "fbx" / "ufbx__maya_slime_7500_binary.fbx").read_bytes()
    bad = tmp_path / "cut.fbx"
    bad.write_bytes(raw[: int(len(raw) * cut)])
    res = cli("complete", bad, "-o", tmp_path / "out.fbx", "--every", "5")
    assert res.exit_code == 1 and str(bad) in res.output, res.output
    assert res.output.strip().count("\n") == 0 and "Traceback" not in res.output
    assert not (tmp_path / "out.fbx").exists()


def test_not_fbx_at_all(cli, tmp_path):
    bad = tmp_path / "text.fbx"
    bad.write_text("hello, this is not an FBX file\n")
    res = cli("convert", bad, "-o", tmp_path / "out.bvh")
    assert res.exit_code == 1 and res.output.strip().splitlines() == [
        f"error: {bad}: cannot be read as FBX (UnknownError: Not an FBX file)"
    ]
    assert not (tmp_path / "out.bvh").exists()


def test_check_retarget_and_a_batch_of_fbx_files(cli, tmp_path):
    rig = tmp_path / "soldier.fbx"
    assert cli("convert", ASSETS / "gltf" / "Soldier.glb", "-o", rig).exit_code == 0
    assert cli("check", rig).exit_code == 0
    res = cli("retarget", rig, "-o", tmp_path / "lafan.bvh", "--animation", "Run")
    assert res.exit_code == 0 and formats.read(tmp_path / "lafan.bvh").skeleton.num_joints == 22, res.output
    folder = tmp_path / "in"
    folder.mkdir()
    for name in ("assimp__huesitos.fbx", "ufbx__maya_slime_7500_binary.fbx"):
        (folder / name).write_bytes((ASSETS / "fbx" / name).read_bytes())
    res = cli("convert", folder, "-o", tmp_path / "glb", "--to", "glb")
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "glb").glob("*.glb")) == [
        "assimp__huesitos.glb",
        "ufbx__maya_slime_7500_binary.glb",
    ]
    res = cli("complete", folder, "-o", tmp_path / "done", "--every", "5")
    assert res.exit_code == 0 and len(list((tmp_path / "done").glob("*.fbx"))) == 2, res.output


def _skinned_by_ufbx(path: Path, seconds: float) -> list[np.ndarray]:
    run = subprocess.run(
        [sys.executable, Path(__file__).parent / "fbx_skinning.py", path, str(seconds)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return [np.array(points) for points in json.loads(run.stdout)]


@pytest.mark.parametrize("source", ["gltf/CesiumMan_embedded.gltf", "gltf/Soldier.glb", "usd/RiggedFigure_usdwg.usdz"])
def test_a_character_converted_to_fbx_keeps_its_skinned_meshes(tmp_path, source):
    """glTF or USD to a new FBX: Geometry, Skin and Clusters, skinned by ufbx as the input's own
    skinning puts the points (the Character's, which tests/test_characters.py checks against each format's)."""
    doc = formats.load(ASSETS / source, first=True) if source.startswith("gltf") else formats.load(ASSETS / source)
    out = tmp_path / "character.fbx"
    formats.save(doc, out)
    character, clip = doc.character(), doc.clips[0]
    g_rot, g_pos = clip.global_transforms()
    for frame in sorted({0, clip.num_frames // 2, clip.num_frames - 1}):
        world = np.tile(np.eye(4), (clip.skeleton.num_joints, 1, 1))
        world[:, :3, :3], world[:, :3, 3] = quat.to_matrix(g_rot[frame]), g_pos[frame]
        want = [points for points, mesh in zip(character.skinned(world), character.meshes) if not mesh.static]
        got = _skinned_by_ufbx(out, float(clip.frame_times[frame] - clip.frame_times[0]))
        height = np.ptp(np.concatenate(want), axis=0).max()
        assert [a.shape for a in want] == [b.shape for b in got]
        assert max(np.abs(a - b).max() for a, b in zip(want, got)) < 1e-3 * height, frame
    objects = next(r for r in fbx_tree.parse(out.read_bytes()) if r.name == "Objects")
    embedded = {bytes(v.child("Content").value()) for v in objects.children if v.name == "Video"}
    wanted = {t.data for m in character.materials for slot, t in m.textures.items() if slot != "metallic_roughness"}
    assert embedded == wanted  # every colour, normal and emissive image, embedded byte for byte


@pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (Debian: apt-get install blender python3-numpy)")
def test_blender_imports_a_converted_character_skinned_to_its_armature(tmp_path):
    out = tmp_path / "soldier.fbx"
    doc = formats.load(ASSETS / "gltf" / "Soldier.glb", first=True)
    formats.save(doc, out)
    script = Path(__file__).parent / "blender" / "import_skinned.py"
    run = subprocess.run(
        [BLENDER, "-b", "--factory-startup", "--python", script, "--", out], capture_output=True, text=True, timeout=300
    )
    line = next((ln for ln in run.stdout.splitlines() if ln.startswith("TWEENKIT ")), None)
    assert line, run.stdout[-2000:] + run.stderr[-2000:]
    meshes = [o for o in json.loads(line[len("TWEENKIT ") :]) if o["type"] == "MESH"]
    assert len(meshes) == len(doc.character().meshes) and all(m["armature"] and m["groups"] > 0 for m in meshes), meshes
    images = json.loads(
        next(ln for ln in run.stdout.splitlines() if ln.startswith("TWEENKIT-IMAGES "))[len("TWEENKIT-IMAGES ") :]
    )
    names = {t.name for m in doc.character().materials for slot, t in m.textures.items() if slot == "base_color"}
    assert names <= {i["name"] for i in images if i["packed"] and min(i["size"]) > 0}, images  # the textures came in


@pytest.mark.parametrize(
    "name",
    [
        "ufbx__maya_kenney_character_7700_binary.fbx",
        "assimp__huesitos.fbx",
        "assimp__animation_with_skeleton.fbx",
        "ufbx__blender_279_sausage_7400_binary.fbx",
        "ufbx__maya_game_sausage_7500_binary_combined.fbx",
        "heaps__Model.FBX",  # ASCII 7.1
        "ufbx__blender_279_sausage_6100_ascii.fbx",  # FBX 6: objects known by name, geometry inside the Model
        "ufbx__max_transformed_skin_6100_binary.fbx",  # FBX 6 binary, a mesh with a geometric transform
        "ufbx__max7_skin_5000_binary.fbx",  # FBX 5: top-level Models, the skin as Links inside the mesh
    ],
)
def test_an_fbx_characters_meshes_are_read_as_ufbx_skins_them(name):
    """The skinned meshes of an FBX 5, 6 or 7 file, binary or ASCII (Geometry, Skin, Clusters), posed by the
    clip's joints, lie where ufbx's own skinning of the file puts them (in the clip's axes and cm)."""
    from scipy.spatial import cKDTree

    from tweenkit.formats.fbx import _axes_matrix

    source = ASSETS / "fbx" / name
    doc = formats.load(source, first=True)
    character, clip, scene = doc.character(), doc.clips[0], doc.source.scene
    g_rot, g_pos = clip.global_transforms()
    for frame in sorted({0, clip.num_frames // 2, clip.num_frames - 1}):
        world = np.tile(np.eye(4), (clip.skeleton.num_joints, 1, 1))
        world[:, :3, :3], world[:, :3, 3] = quat.to_matrix(g_rot[frame]), g_pos[frame]
        ours = np.concatenate([p for p, m in zip(character.skinned(world), character.meshes) if not m.static])
        theirs = np.concatenate(_skinned_by_ufbx(source, float(clip.frame_times[frame])))
        theirs = theirs @ _axes_matrix(scene.axes)[:3, :3].T * scene.unit_cm
        distance, _ = cKDTree(theirs).query(ours)  # ours has a vertex per polygon corner: each lies on one of theirs
        assert distance.max() < 1e-3 * np.ptp(ours, axis=0).max(), (name, frame)


def test_an_fbx_character_converts_to_glb_and_usdz_with_its_meshes(tmp_path):
    source = ASSETS / "fbx" / "assimp__huesitos.fbx"
    doc = formats.load(source)
    for ext in ("glb", "usdz"):
        out = tmp_path / f"huesitos.{ext}"
        formats.save(doc, out)
        back = formats.load(out).character()
        assert back is not None and [len(m.points) for m in back.meshes] == [len(m.points) for m in doc.character().meshes], ext


ASCII_SAMPLE = b"""; FBX 7.4.0 project file
FBXHeaderExtension:  {
    FBXVersion: 7400
}
GlobalSettings:  {
    Properties70:  {
        P: "UnitScaleFactor", "double", "Number", "",1
        P: "TimeMode", "enum", "", "",6
        P: "TimeSpanStop", "KTime", "Time", "",46186158000
    }
}
Objects:  {
    Model: 2035615390, "Model::Hips", "LimbNode" {
        Shading: Y
        Post-Extrapolation:  {
            Type: C
        }
    }
    AnimationCurve: 7, "AnimCurve::", "" {
        Default: 0
        KeyTime: *2 {
            a: 0,46186158000
        }
        KeyValueFloat: *2 {
            a: 1,
            2.5
        }
    }
}
Connections:  {
    C: "OO",2035615390,0
}
"""


def test_an_ascii_fbx_is_typed_as_the_binary_file_holds_it():
    """Numbers take the type a binary FBX gives them from where they stand, not from how they are printed."""
    from tweenkit.formats import fbx_ascii

    records = fbx_ascii.parse(ASCII_SAMPLE)
    settings = next(r for r in records if r.name == "GlobalSettings").child("Properties70").children
    assert [p.values[4] for p in settings] == [("D", 1.0), ("I", 6), ("L", 46186158000)]
    model, curve = next(r for r in records if r.name == "Objects").children
    assert model.values == [("L", 2035615390), ("S", b"Hips\x00\x01Model"), ("S", b"LimbNode")]
    assert model.child("Shading").values == [("C", ord("Y"))] and model.child("Post-Extrapolation").child("Type").values == [
        ("C", ord("C"))
    ]
    assert curve.child("Default").values == [("D", 0.0)]
    assert curve.child("KeyTime").values[0][0] == "l" and curve.child("KeyValueFloat").values[0][0] == "f"
    assert list(curve.child("KeyValueFloat").value()) == [1.0, 2.5]  # an array may go on past a line end
    assert next(r for r in records if r.name == "Connections").child("C").values == [("S", b"OO"), ("L", 2035615390), ("L", 0)]
    assert repr(fbx_tree.parse(fbx_tree.encode(records, 7400))) == repr(records)  # encodes as binary, value for value


@pytest.mark.parametrize(
    ("broken", "why"),
    [
        (ASCII_SAMPLE.replace(b"*2 {", b"*3 {", 1), "holds 2 values, not the 3 it states"),
        (ASCII_SAMPLE.replace(b"    }\n}\nConnections", b"Connections"), "never closed"),
    ],
)
def test_an_ascii_fbx_this_reader_cannot_follow_is_left_to_ufbx(broken, why):
    """An array that holds fewer values than it states, or a brace never closed: no tree (the file is then
    ufbx's to read or refuse, and written as a new file), never a crash."""
    from tweenkit.formats import fbx_ascii

    with pytest.raises(fbx_tree.TreeError, match=why):
        fbx_ascii.parse(broken)
    assert records_of(broken) is None


FBX6_SAMPLE = b"""; FBX 6.1.0 project file
FBXHeaderExtension:  {
	FBXVersion: 6100
}
Objects:  {
	Model: "Model::Skin", "Mesh" {
		Vertices: 0,0,0,1,0,0,
		1,1,0
		PolygonVertexIndex: 0,1
		,-3
		CameraIndexName:
		Shading: W
	}
}
Takes:  {
	Take: "Spin" {
		Model: "Model::Skin" {
			Key: 
				0,87.4,L,
				1924423250,78.8,U,s,0,0
			Color: 1,0,0
		}
	}
}
"""


def test_an_ascii_fbx_6_file_reads_its_lists_across_lines():
    """FBX 6 writes arrays as plain lists that go on after a comma at a line's end or at the next
    line's start, an empty value before the next record, and a take's keys as numbers and flags."""
    from tweenkit.formats import fbx_ascii

    records = fbx_ascii.parse(FBX6_SAMPLE)
    assert fbx_ascii.version(records) == 6100
    mesh = next(r for r in records if r.name == "Objects").child("Model")
    assert mesh.values == [("S", b"Skin\x00\x01Model"), ("S", b"Mesh")]
    assert mesh.child("Vertices").values[0][0] == "d" and list(mesh.child("Vertices").value()) == [0, 0, 0, 1, 0, 0, 1, 1, 0]
    assert mesh.child("PolygonVertexIndex").values[0][0] == "i" and list(mesh.child("PolygonVertexIndex").value()) == [0, 1, -3]
    assert mesh.child("CameraIndexName").values == [] and mesh.child("Shading").values == [("C", ord("W"))]
    key = next(r for r in records if r.name == "Takes").child("Take").child("Model").child("Key")
    assert key.values[:4] == [("L", 0), ("D", 87.4), ("C", ord("L")), ("L", 1924423250)]
    assert [v for _, v in key.values[4:]] == [78.8, ord("U"), ord("s"), 0, 0]


def test_fbx_6_objects_get_ids_of_their_own_whatever_their_order():
    """Meshes first (each gets a Geometry besides its Model): no id is given twice."""
    from tweenkit.formats import fbx_legacy

    def model(name: bytes, kind: bytes, *children) -> Record:
        return Record("Model", [("S", name + b"\x00\x01Model"), ("S", kind)], list(children))

    vertices = Record("Vertices", [("D", 0.0)] * 9)
    polygons = Record("PolygonVertexIndex", [("I", 0), ("I", 1), ("I", -3)])
    meshes = [model(b"m%d" % k, b"Mesh", vertices, polygons) for k in range(4)]
    bones = [model(b"b%d" % k, b"Limb") for k in range(2)]
    links = [Record("Connect", [("S", b"OO"), ("S", b"b1\x00\x01Model"), ("S", b"b0\x00\x01Model")])]
    (objects, connections), models = fbx_legacy.as_fbx7([Record("Objects", [], meshes + bones), Record("Connections", [], links)])
    ids = [o.value() for o in objects.children]
    assert len(ids) == len(set(ids)) == 4 * 2 + 2 and 0 not in ids
    assert models == {"m0": ids[1], "m1": ids[3], "m2": ids[5], "m3": ids[7], "b0": ids[8], "b1": ids[9]}
    geometry_of = {c.value(2): c.value(1) for c in connections.children if c.value(1) in ids[0:8:2]}
    assert geometry_of == {ids[k + 1]: ids[k] for k in range(0, 8, 2)}  # each Geometry to its own Model
    assert ("L", models["b0"]) in connections.children[-1].values  # names became ids
