"""USD (UsdSkel): every real stage read, completed, written three ways, validated and compared with its input."""

import hashlib
import json

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from helpers import ASSETS, hierarchy, raw_block
from pxr import Ar, Sdf, Usd, UsdGeom, UsdSkel, UsdValidation  # noqa: E402

from tweenkit import formats  # noqa: E402
from tweenkit.core import quat
from tweenkit.core.keys import KeySpec  # noqa: E402
from tweenkit.formats import WriteOptions  # noqa: E402
from tweenkit.formats.usd import usd_diagnostics  # noqa: E402
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete  # noqa: E402

USD_ASSETS = sorted((ASSETS / "usd").glob("*.usd*"))
NO_SKELETON = ASSETS / "usd" / "CesiumMan.usdz"  # the hobby repository's: a static mesh
SKELETAL = [p for p in USD_ASSETS if p != NO_SKELETON]


def open_stage(path):
    with usd_diagnostics():
        return Usd.Stage.Open(str(path))


def validation_errors(path) -> set[tuple[str, tuple[str, ...]]]:
    """Errors of every registered usd-core validator: (name, prim paths), file names left out."""
    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    found = set()
    for e in context.Validate(open_stage(path)):
        if e.GetType() == UsdValidation.ValidationErrorType.Error:
            sites = tuple(sorted(str(s.GetPrim().GetPath()) for s in e.GetSites() if s.GetPrim()))
            found.add((e.GetName(), sites))
    return found


def skeleton_of(stage, path=None):
    prims = [p for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()) if p.IsA(UsdSkel.Skeleton)]
    prim = stage.GetPrimAtPath(path) if path else prims[0]
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root.Find(prim), Usd.TraverseInstanceProxies())
    return cache.GetSkelQuery(UsdSkel.Skeleton(prim))


def local_transforms(query, code) -> np.ndarray:
    return np.array(query.ComputeJointLocalTransforms(Usd.TimeCode(code)), dtype=np.float64)


def value_of(v) -> str:
    """A comparable form of a value; an asset path by the bytes it resolves to (writing may re-anchor the path)."""
    if isinstance(v, Sdf.AssetPath):
        if not v.resolvedPath:
            return f"unresolved {v.path}"
        asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(v.resolvedPath))
        return "asset " + hashlib.sha1(bytes(asset.GetBuffer())).hexdigest()
    if v is None or isinstance(v, str):
        return repr(v)
    try:
        return np.asarray(v, dtype=np.float64).tolist()  # numbers by value (-0.0 == 0.0)
    except (TypeError, ValueError):
        return repr(v)


def prim_snapshot(stage, skip: set[str]) -> dict[str, dict]:
    """Every prim's type, metadata and attribute values (default and samples), except ``skip``'s."""
    snap = {}
    for prim in stage.TraverseAll():
        path = str(prim.GetPath())
        if path in skip:
            continue
        attrs = {}
        for a in prim.GetAttributes():
            samples = a.GetTimeSamples()
            attrs[a.GetName()] = (value_of(a.Get()), [(t, value_of(a.Get(t))) for t in samples])
        rels = {r.GetName(): [str(t) for t in r.GetTargets()] for r in prim.GetRelationships()}
        snap[path] = {
            "type": prim.GetTypeName(),
            "schemas": list(prim.GetAppliedSchemas()),
            "attrs": attrs,
            "rels": rels,
            "variants": {n: prim.GetVariantSets().GetVariantSet(n).GetVariantNames() for n in prim.GetVariantSets().GetNames()},
        }
    return snap


def test_every_skeleton_is_read():
    for path in SKELETAL:
        doc = formats.load(path)
        clip = doc.clips[0]
        query = skeleton_of(open_stage(path), doc.info["skeleton"])
        assert clip.skeleton.num_joints == len(query.GetJointOrder()), path
        assert len(set(clip.skeleton.names)) == clip.skeleton.num_joints  # unique even where leaf names repeat
        assert clip.meta.keyed and np.all(np.diff(clip.frame_times) > 0)


@pytest.mark.parametrize("path", SKELETAL, ids=lambda p: p.name)
def test_complete_writes_valid_faithful_stages(path, tmp_path):
    source = open_stage(path)
    query_in = skeleton_of(source)
    anim_in = query_in.GetAnimQuery()
    codes = list(anim_in.GetJointTransformTimeSamples())
    input_errors = validation_errors(path)
    anim_path = str(anim_in.GetPrim().GetPath())
    before = prim_snapshot(source, {anim_path})
    for ext in ("usda", "usdc", "usdz"):
        out = tmp_path / f"{path.stem}.{ext}"
        result = complete(path, out, CompletionOptions(method="slerp"))
        assert validation_errors(out) <= input_errors, ext
        stage = open_stage(out)
        assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.GetStageUpAxis(source)
        assert UsdGeom.GetStageMetersPerUnit(stage) == UsdGeom.GetStageMetersPerUnit(source)
        assert prim_snapshot(stage, {anim_path}) == before, ext  # untouched prims are identical
        query_out = skeleton_of(stage, result.report.source["skeleton"])
        samples_out = query_out.GetAnimQuery().GetJointTransformTimeSamples()
        assert set(codes) <= set(samples_out)
        for code in codes:  # at every key time the joint transforms equal the input's
            a, b = local_transforms(query_in, code), local_transforms(query_out, code)
            assert np.abs(a - b).max() <= 1e-5 * max(1.0, np.abs(a).max()), (ext, code)
        steps = np.diff(samples_out)
        assert np.allclose(steps, steps[0])  # evenly sampled at the stage's rate


def test_rigged_figure_two_samples_become_a_smooth_dense_clip(tmp_path):
    path = ASSETS / "usd" / "RiggedFigure_usdwg.usdz"
    out = tmp_path / "figure.usda"

    rep = complete(path, out, CompletionOptions(method="slerp")).report.clips[0]
    assert rep.keys == 2 and rep.frames == 31  # t = 0 and 30 at 24 codes/s: every code
    clip = formats.read(out)
    step = np.degrees(quat.angle(clip.rotations[1:], clip.rotations[:-1]))  # (30, J)
    moving = step.max(axis=0) > 1e-3
    assert moving.any()
    # SLERP between two keys turns each joint at a constant rate: a smooth, even clip.
    assert np.allclose(step[:, moving], step[:1, moving], atol=1e-3)


def test_bvh_to_usd_is_valid_and_round_trips(bandai_clips, tmp_path):
    for src in bandai_clips:
        for ext in ("usda", "usdz"):
            usd, back = tmp_path / f"{src.stem}.{ext}", tmp_path / f"{src.stem}.{ext}.bvh"
            formats.save(formats.load(src), usd)
            assert validation_errors(usd) == set(), ext  # a stage made from scratch has no error at all
            stage = open_stage(usd)
            assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
            assert stage.GetTimeCodesPerSecond() == pytest.approx(formats.read(src).fps)
            kinds = {p.GetTypeName() for p in stage.Traverse()}
            assert {"SkelRoot", "Skeleton", "SkelAnimation"} <= kinds
            formats.save(formats.load(usd), back)
            a, b = raw_block(src.read_text()), raw_block(back.read_text())
            assert a.shape == b.shape and np.abs(a - b).max() <= 1e-4, (src.name, ext)
            assert hierarchy(src) == hierarchy(back)  # names, offsets, channel layout, Euler orders


def test_usd_to_bvh_to_usd_keeps_cesium_man(tmp_path):
    path = ASSETS / "usd" / "CesiumMan_usdwg.usdz"
    bvh, usd = tmp_path / "man.bvh", tmp_path / "man.usda"
    formats.save(formats.load(path), bvh)
    formats.save(formats.load(bvh), usd)
    a_stage, b_stage = open_stage(path), open_stage(usd)
    qa, qb = skeleton_of(a_stage), skeleton_of(b_stage)
    units = UsdGeom.GetStageMetersPerUnit(a_stage) / UsdGeom.GetStageMetersPerUnit(b_stage)
    codes_a = qa.GetAnimQuery().GetJointTransformTimeSamples()
    codes_b = qb.GetAnimQuery().GetJointTransformTimeSamples()
    assert len(codes_a) == len(codes_b)
    for ca, cb in zip(codes_a, codes_b):
        ta = UsdSkel.DecomposeTransforms(qa.ComputeJointLocalTransforms(Usd.TimeCode(ca)))
        tb = UsdSkel.DecomposeTransforms(qb.ComputeJointLocalTransforms(Usd.TimeCode(cb)))
        assert np.abs(np.array(ta[0]) * units - np.array(tb[0])).max() <= 1e-5 * units  # translations, in the same unit
        ra, rb = np.array(ta[1])[:, [3, 0, 1, 2]], np.array(tb[1])[:, [3, 0, 1, 2]]
        assert quat.angle(ra, rb).max() <= 1e-5  # rotations


def test_no_skeleton_is_a_one_line_error(cli, tmp_path):
    out = tmp_path / "x.usda"
    res = cli("complete", NO_SKELETON, "-o", out)
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "CesiumMan.usdz" in lines[0] and "no UsdSkel Skeleton" in lines[0]
    assert not out.exists() and not list(tmp_path.iterdir())


def skel_space_height(path) -> float:
    """Tallest joint in UsdSkel's own skeleton-space transforms, in cm along the stage's up axis."""
    stage = open_stage(path)
    query = skeleton_of(stage)
    code = query.GetAnimQuery().GetJointTransformTimeSamples()[0]
    xf = np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(code)))[:, 3, :3]
    axis = 2 if UsdGeom.GetStageUpAxis(stage) == "Z" else 1
    return float(xf[:, axis].max() * UsdGeom.GetStageMetersPerUnit(stage) * 100)


@pytest.mark.parametrize(
    "name",
    [
        "pixar_testUsdImagingGLSkeleton_skeleton.usda",
        "blender423_simple-skin-animation-test_assimp.usda",
        "RiggedSimple_usdwg.usdz",
    ],
)
def test_axis_and_units_to_bvh_and_back(name, tmp_path):
    path = ASSETS / "usd" / name
    bvh = tmp_path / "x.bvh"
    formats.save(formats.load(path), bvh)
    clip = formats.read(bvh)
    heights = clip.global_transforms()[1][0, :, 1]
    assert heights.max() == pytest.approx(skel_space_height(path), rel=1e-4)  # Y-up centimetres, true heights
    # Completed back into USD: the stage's own axis and units, joint transforms as they were at the keys.
    out = tmp_path / "x.usdc"
    complete(path, out)
    a, b = open_stage(path), open_stage(out)
    assert UsdGeom.GetStageUpAxis(a) == UsdGeom.GetStageUpAxis(b)
    assert UsdGeom.GetStageMetersPerUnit(a) == UsdGeom.GetStageMetersPerUnit(b)
    qa, qb = skeleton_of(a), skeleton_of(b)
    for code in qa.GetAnimQuery().GetJointTransformTimeSamples():
        ma, mb = local_transforms(qa, code), local_transforms(qb, code)
        assert np.abs(ma - mb).max() <= 1e-5 * max(1.0, np.abs(ma).max())


def test_several_skeletons_choice_is_reported(tmp_path, cli):
    # A stage with two characters: the default and --skeleton are both reported.
    lbs = (ASSETS / "usd" / "pixar_testUsdSkelBakeSkinning_lbs.usda").resolve()
    src = tmp_path / "two.usda"
    src.write_text("#usda 1.0\n" + "".join(f'def "{n}" (references = @{lbs}@</Root>) {{}}\n' for n in ("A", "B")))
    assert formats.load(src).info["skeletons"] == ["/A/Skeleton", "/B/Skeleton"]
    out = tmp_path / "two_out.usda"
    res = cli("complete", src, "-o", out, "--json")
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    assert report["source"]["skeleton_choice"] == "default"
    chosen = report["source"]["skeletons"][1]
    res = cli("complete", src, "-o", out, "--force", "--json", "--skeleton", chosen)
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["source"] == {**report["source"], "skeleton": chosen, "skeleton_choice": "--skeleton"}
    res = cli("complete", src, "-o", out, "--force", "--skeleton", "/Nope")
    assert res.exit_code == 2 and "/Nope" in res.output


def test_as_layer_and_new_animation(tmp_path):
    path = ASSETS / "usd" / "RiggedFigure_usdwg.usdz"
    layer = tmp_path / "over.usda"
    complete(path, layer, write_options=WriteOptions(as_layer=True))
    text = layer.read_text()
    assert "subLayers" in text and "Mesh" not in text  # a small override layer
    stage = open_stage(layer)
    assert len(skeleton_of(stage).GetAnimQuery().GetJointTransformTimeSamples()) == 31
    assert validation_errors(layer) <= validation_errors(path)
    new = tmp_path / "new.usda"
    complete(path, new, write_options=WriteOptions(new_animation="Tweened"))
    stage = open_stage(new)
    query = skeleton_of(stage)
    assert query.GetAnimQuery().GetPrim().GetName() == "Tweened"
    old = UsdSkel.Animation(stage.GetPrimAtPath("/RiggedFigure/Animations/skelAnim_0"))
    assert old.GetRotationsAttr().GetNumTimeSamples() == 2  # the source animation is left as it was


def test_twtr_on_a_usd_character(tmp_path):
    """TWTR retargets a USD rig (the Khronos figure map), fills, and comes back onto the stage."""
    path = ASSETS / "usd" / "CesiumMan_usdwg.usdz"
    out = tmp_path / "man.usdc"
    rep = complete(path, out, CompletionOptions(KeySpec(every=6), "twtr")).report.clips[0]
    assert rep.method == "twtr" and rep.checks["keyframe_error_deg"] < 1e-9
    assert validation_errors(out) <= validation_errors(path)
    sa, sb = open_stage(path), open_stage(out)  # the stages must outlive their queries
    qa, qb = skeleton_of(sa), skeleton_of(sb)
    codes = qa.GetAnimQuery().GetJointTransformTimeSamples()
    keys = KeySpec(every=6).resolve(len(codes))
    assert qb.GetAnimQuery().GetJointTransformTimeSamples() == codes  # a dense clip: every sample filled
    for code in np.asarray(codes)[keys]:
        a, b = local_transforms(qa, code), local_transforms(qb, code)
        assert np.abs(a - b).max() <= 1e-5 * max(1.0, np.abs(a).max())


FRACTIONAL = """#usda 1.0
(
    defaultPrim = "Skel"
    metersPerUnit = 0.01
    timeCodesPerSecond = 24
    upAxis = "Y"
)

def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"])
{
    uniform token[] joints = ["A", "A/B"]
    uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,10,0,1))]
    uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,10,0,1))]
    rel skel:animationSource = </Skel/Anim>

    def SkelAnimation "Anim"
    {
        uniform token[] joints = ["A/B"]
        quatf[] rotations.timeSamples = { 1.5: [(1, 0, 0, 0)], 4.25: [(0.70710677, 0.70710677, 0, 0)] }
        float3[] translations = [(0, 10, 0)]
    }
}
"""


def test_fractional_sample_times_and_a_skeleton_without_skelroot(tmp_path):
    src = tmp_path / "frac.usda"
    src.write_text(FRACTIONAL)
    out = tmp_path / "frac_out.usda"
    complete(src, out)
    stage = open_stage(out)
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Skel/Anim"))
    codes = anim.GetRotationsAttr().GetTimeSamples()
    assert codes == [1.5, 2.5, 3.5, 4.25]  # the grid at the stage's rate, and the off-grid key as itself
    last = np.array(anim.GetRotationsAttr().Get(4.25))[0]
    assert np.allclose(last, [0.70710677, 0, 0, 0.70710677], atol=1e-7)  # (x, y, z, w): the key, exactly
    assert anim.GetTranslationsAttr().GetNumTimeSamples() == 0  # a default-only attribute stays one


def test_world_space_reading_bakes_the_placement_in_and_writing_takes_it_out(tmp_path):
    from tweenkit.formats import ReadOptions

    src = ASSETS / "usd" / "CesiumMan_usdwg.usdz"  # its Skeleton sits under a Z_UP xform in a Y-up stage
    own, world = formats.read(src), formats.read(src, ReadOptions(world=True))
    _, p_own = own.global_transforms()
    _, p_world = world.global_transforms()
    assert np.ptp(p_own[0], axis=0).argmax() == 2 and np.ptp(p_world[0], axis=0).argmax() == 1  # lying down, then standing
    assert np.allclose(np.sort(np.ptp(p_own[0], axis=0)), np.sort(np.ptp(p_world[0], axis=0)), atol=1e-3)
    out = tmp_path / "world.usda"
    rep = complete(src, out, CompletionOptions(KeySpec(every=4), "slerp"), read_options=ReadOptions(world=True)).report
    assert rep.source["space"] == "world"
    back = formats.read(out)  # the stage keeps the skeleton-space animation
    keys = np.searchsorted(back.frame_times, own.frame_times[::4] - 1e-6)
    assert np.degrees(quat.angle(back.rotations[keys], own.rotations[::4])).max() < 1e-4
    assert np.abs(back.positions[keys] - own.positions[::4]).max() < 1e-4
