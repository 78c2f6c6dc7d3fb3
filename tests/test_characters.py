"""Characters across formats (issue #49): skinned meshes, weights and materials from glTF to USD and
back, checked by each format's own skinning: UsdSkel's (``ComputeSkinnedPoints`` on the written
stage) against linear blend skinning computed with numpy from the glTF's own arrays."""

from __future__ import annotations

import json
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import ASSETS

from tweenkit import formats
from tweenkit.formats import gltf, gltf_character
from tweenkit.formats.character import rigid

GLTF = [
    "CesiumMan_embedded.gltf",
    "Fox.glb",
    "BrainStem.glb",
    "Soldier.glb",
    "Xbot.glb",
    "RobotExpressive.glb",
]  # the last: rigid parts under joints
USD = ["CesiumMan_usdwg.usdz", "RiggedFigure_usdwg.usdz", "RiggedSimple_usdwg.usdz"]
ROOT = Path(__file__).resolve().parents[1]
BLENDER = shutil.which("blender")


def gltf_skinned(doc, frame: int) -> list[np.ndarray]:
    """Where the glTF itself puts every mesh of the skin at ``frame`` (cm), from its own arrays:
    skinned ones by sum_k w W_j(t) IBM_j v, W_j(t) the joints' world matrices (the clip's, with the
    rest pose's glTF scales); unskinned ones under a joint by their node's world matrix."""
    src, clip = doc.source, doc.clips[0]
    g_rot, g_pos = clip.global_transforms()
    r_rot, r_pos = clip.skeleton.rest_pose().global_transforms()
    now, rest = rigid(g_rot[frame], g_pos[frame]), rigid(r_rot[0], r_pos[0])
    skin = src.doc["skins"][src.skin]
    ibm = src.accessor(skin["inverseBindMatrices"], ("MAT4",)).reshape(-1, 4, 4).transpose(0, 2, 1)
    at = {n: j for j, n in enumerate(src.joints)}
    cm = np.diag([100.0, 100.0, 100.0, 1.0])

    def moved(node: int) -> np.ndarray:  # a node's world matrix now: its joint's motion since the rest pose
        joint = node
        while joint not in at:
            joint = parent_of[joint]
        return now[at[joint]] @ np.linalg.inv(rest[at[joint]]) @ cm @ gltf._world_matrix(src.doc, node, src.path)

    parent_of = {c: i for i, n in enumerate(src.doc["nodes"]) for c in n.get("children", [])}
    world = np.array([moved(n) for n in skin["joints"]])
    out = []
    for index, node in enumerate(src.doc["nodes"]):
        if "mesh" not in node or node.get("skin") not in (src.skin, None):
            continue
        for prim in src.doc["meshes"][node["mesh"]]["primitives"]:
            attrs, _ = gltf_character._attributes(src, prim)
            v = np.c_[attrs["POSITION"], np.ones(len(attrs["POSITION"]))]
            if node.get("skin") is None:
                out.append((v @ moved(index).T)[:, :3])
                continue
            j, w = np.rint(attrs["JOINTS_0"]).astype(int), attrs["WEIGHTS_0"]
            w = w / w.sum(axis=1, keepdims=True)
            posed = np.einsum("vkij,vj->vki", (world @ ibm)[j], v)[..., :3]
            out.append(np.einsum("vk,vki->vi", w, posed))
    return out


def usd_skinned(path: Path, frame: int) -> tuple[list[np.ndarray], list[tuple[int, int]]]:
    """UsdSkel's skinning of every mesh the stage binds, at the stage's ``frame``-th time code (skeleton
    space, the stage's units), and each mesh's (points, triangles)."""
    from pxr import Usd, UsdGeom, UsdSkel, Vt

    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    root = next(UsdSkel.Root(p) for p in stage.Traverse() if p.IsA(UsdSkel.Root))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    binding = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)[0]
    query = cache.GetSkelQuery(binding.GetSkeleton())
    codes = query.GetAnimQuery().GetJointTransformTimeSamples()
    code = Usd.TimeCode(codes[min(frame, len(codes) - 1)])
    xforms = query.ComputeSkinningTransforms(code)
    out, counts = [], []
    for target in binding.GetSkinningTargets():
        mesh = UsdGeom.Mesh(target.GetPrim())
        points = Vt.Vec3fArray(mesh.GetPointsAttr().Get(code))
        target.ComputeSkinnedPoints(xforms, points, code)
        out.append(np.array(points, dtype=np.float64))
        counts.append((len(points), int(np.sum(np.array(mesh.GetFaceVertexCountsAttr().Get()) - 2))))
    return out, counts


def _frames(n: int) -> list[int]:
    return sorted({0, n // 4, n // 2, n - 1})


@pytest.mark.parametrize("name", GLTF)
def test_gltf_to_usdz_keeps_the_skinned_meshes_and_textures(tmp_path, name):
    doc = formats.load(ASSETS / "gltf" / name, first=True)
    out = tmp_path / "character.usdz"
    formats.save(doc, out)
    n = doc.clips[0].num_frames
    for frame in _frames(n):
        want = gltf_skinned(doc, frame)
        got, counts = usd_skinned(out, frame)
        height = np.ptp(np.concatenate(want), axis=0).max()
        assert len(got) == len(want)
        for a, b in zip(want, got):
            assert a.shape == b.shape and np.abs(a - b).max() < 1e-3 * height, (name, frame, np.abs(a - b).max() / height)
    source = doc.character()
    assert [c for c in counts] == [(len(m.points), len(m.faces)) for m in source.meshes]  # vertex and face counts
    packaged = {Path(n).name for n in zipfile.ZipFile(out).namelist()}
    textures = {t.name for m in source.materials for t in m.textures.values()}
    assert textures <= packaged, (textures, packaged)  # every texture present


def _usd_validation_errors(path: Path) -> list[str]:
    from pxr import Usd, UsdValidation

    registry = UsdValidation.ValidationRegistry()
    names = [m.name for m in registry.GetAllValidatorMetadata() if not m.name.startswith("usdPhysics")]
    context = UsdValidation.ValidationContext(registry.GetOrLoadValidatorsByName(names))
    return [e.GetMessage() for e in context.Validate(Usd.Stage.Open(str(path))) if "Error" in str(e.GetType())]


def test_the_usdz_outputs_pass_usd_cores_validators(tmp_path):
    for name in ("CesiumMan_embedded.gltf", "Soldier.glb"):
        out = tmp_path / f"{name}.usdz"
        formats.save(formats.load(ASSETS / "gltf" / name, first=True), out)
        assert _usd_validation_errors(out) == [], name


def _validate_gltf(paths: list[Path]) -> dict:
    run = subprocess.run(
        ["node", ROOT / "tests" / "gltf_validate.mjs", *map(str, paths)], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout)


@pytest.mark.parametrize("name", USD)
def test_usd_to_glb_keeps_the_skinned_meshes_and_materials(tmp_path, name):
    source = ASSETS / "usd" / name
    out = tmp_path / "character.glb"
    formats.save(formats.load(source), out)
    back = formats.load(out)
    usd_doc = formats.load(source)
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(source))
    assert UsdGeom.GetStageUpAxis(stage) == "Y"  # so skeleton space is the clip's, in the stage's units
    to_cm = UsdGeom.GetStageMetersPerUnit(stage) * 100.0
    for frame in _frames(back.clips[0].num_frames):
        want, _ = usd_skinned(source, frame)
        got = gltf_skinned(back, frame)
        height = np.ptp(np.concatenate(want), axis=0).max() * to_cm
        for a, b in zip(want, got):
            assert np.abs(a * to_cm - b).max() < 1e-3 * height, (name, frame)
    character = usd_doc.character()
    mesh = back.source.doc["meshes"]
    assert [back.source.doc["accessors"][m["primitives"][0]["attributes"]["POSITION"]]["count"] for m in mesh] == [
        len(m.points) for m in character.meshes
    ]
    assert len(back.source.doc.get("images", [])) == sum(len(m.textures) for m in character.materials)
    issues = _validate_gltf([out])[str(out)]
    assert [i for i in issues if i["severity"] == 0] == [], issues


def test_complete_glb_to_usdz_with_twtr_the_mesh_follows_the_completed_animation(cli, tmp_path):
    """three.js's Soldier (a Mixamo rig): completed into USDZ and into GLB with the same keys; the
    USD's skinned mesh at the generated frames is the GLB completion's, skinned by glTF's rules."""
    source = ASSETS / "gltf" / "Soldier.glb"
    usdz, glb = tmp_path / "walk.usdz", tmp_path / "walk.glb"
    for out in (usdz, glb):
        res = cli("complete", source, "-o", out, "--method", "twtr", "--every", "6", "--animation", "Walk")
        assert res.exit_code == 0, res.output
    done = formats.load(glb, animation="Walk")
    frames = [f for f in range(done.clips[0].num_frames) if f % 6][:6]  # generated frames
    for frame in frames:
        want = gltf_skinned(done, frame)
        got, _ = usd_skinned(usdz, frame)
        height = np.ptp(np.concatenate(want), axis=0).max()
        for a, b in zip(want, got):
            assert np.abs(a - b).max() < 1e-3 * height, frame


def test_a_file_written_back_into_its_own_format_keeps_its_meshes(tmp_path):
    out = tmp_path / "cm.glb"
    formats.save(formats.load(ASSETS / "gltf" / "CesiumMan_embedded.gltf"), out)
    src = formats.load(ASSETS / "gltf" / "CesiumMan_embedded.gltf").source.doc
    assert formats.load(out).source.doc["meshes"] == src["meshes"]


@pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (Debian: apt-get install blender python3-numpy)")
def test_blender_imports_the_glb_outputs_with_the_mesh_skinned_to_the_armature(tmp_path):
    out = tmp_path / "cm.glb"
    formats.save(formats.load(ASSETS / "usd" / "CesiumMan_usdwg.usdz"), out)
    script = ROOT / "tests" / "blender" / "import_skinned.py"
    run = subprocess.run(
        [BLENDER, "-b", "--factory-startup", "--python", script, "--", out], capture_output=True, text=True, timeout=300
    )
    line = next((ln for ln in run.stdout.splitlines() if ln.startswith("TWEENKIT ")), None)
    assert line, run.stdout[-2000:] + run.stderr[-2000:]
    objects = json.loads(line[len("TWEENKIT ") :])
    meshes = [o for o in objects if o["type"] == "MESH"]
    assert meshes and all(o["armature"] and o["groups"] > 0 for o in meshes), objects


BPY = ROOT / ".venv-bpy" / "bin" / "python"  # Blender 4.2 LTS as a Python module (make test builds it)


@pytest.mark.skipif(not BPY.exists(), reason="no .venv-bpy (Blender's bpy from PyPI: make test installs it)")
@pytest.mark.parametrize(
    "source, out_name",
    [("gltf/Soldier.glb", "soldier.usdz"), ("gltf/CesiumMan_embedded.gltf", "cm.usdz"), ("usd/CesiumMan_usdwg.usdz", "cm.glb")],
)
def test_blenders_usd_and_gltf_importers_see_the_mesh_skinned_to_the_armature(tmp_path, source, out_name):
    """Debian's Blender 3.4 is built without USD; Blender 4.2's own USD importer (bpy) reads the USDZ."""
    out = tmp_path / out_name
    doc = formats.load(ASSETS / source, first=True) if source.startswith("gltf") else formats.load(ASSETS / source)
    formats.save(doc, out)
    run = subprocess.run(
        [BPY, ROOT / "tests" / "blender" / "import_skinned.py", out], capture_output=True, text=True, timeout=300
    )
    line = next((ln for ln in run.stdout.splitlines() if ln.startswith("TWEENKIT ")), None)
    assert line, run.stdout[-2000:] + run.stderr[-2000:]
    objects = json.loads(line[len("TWEENKIT ") :])
    armatures = [o for o in objects if o["type"] == "ARMATURE"]
    meshes = [o for o in objects if o["type"] == "MESH"]
    assert len(armatures) == 1 and armatures[0]["bones"] == doc.clips[0].skeleton.num_joints, objects
    skinned = [m for m in meshes if m["armature"] == [armatures[0]["name"]] and m["groups"] > 0]
    assert len(skinned) == len(doc.character().meshes), objects  # (glTF's importer adds an Icosphere for bone shapes)


def test_a_mesh_apart_from_the_skeleton_keeps_its_placement_both_ways(tmp_path):
    """A glTF with a static copy of CesiumMan's mesh 1 m to the side (no skin, not under a joint):
    into USD it stands there, unbound; back into glTF it is a node with no skin, at the same place."""
    doc = json.loads((ASSETS / "gltf" / "CesiumMan_embedded.gltf").read_text())
    prim = json.loads(json.dumps(doc["meshes"][0]["primitives"][0]))
    for name in ("JOINTS_0", "WEIGHTS_0"):
        prim["attributes"].pop(name)
    doc["meshes"].append({"name": "Statue", "primitives": [prim]})
    doc["nodes"].append({"name": "Statue", "mesh": len(doc["meshes"]) - 1, "translation": [1.0, 0.0, 0.0]})
    doc["scenes"][doc.get("scene", 0)]["nodes"].append(len(doc["nodes"]) - 1)
    source = tmp_path / "statue.gltf"
    source.write_text(json.dumps(doc))
    read = formats.load(source)
    where = (read.source.accessor(prim["attributes"]["POSITION"]) + [1.0, 0.0, 0.0]) * 100.0  # cm
    usda, back = tmp_path / "statue.usda", tmp_path / "statue.glb"
    formats.save(read, usda)
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(usda))
    statue = stage.GetPrimAtPath("/Character/Statue")
    assert not statue.HasAPI(UsdSkel.BindingAPI)
    assert np.abs(np.array(UsdGeom.Mesh(statue).GetPointsAttr().Get()) - where).max() < 1e-3
    formats.save(formats.load(usda), back)
    out = formats.load(back).source
    node = next(n for n in out.doc["nodes"] if n.get("name") == "Statue")
    assert "skin" not in node
    assert (
        np.abs(out.accessor(out.doc["meshes"][node["mesh"]]["primitives"][0]["attributes"]["POSITION"]) * 100.0 - where).max()
        < 1e-3
    )
