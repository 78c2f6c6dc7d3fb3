"""USD (UsdSkel) reader and writer, through usd-core: .usda, .usdc and .usdz.

Reading: one Skeleton of the stage (``skeleton=`` picks it; default: the first with an
animation) and the SkelAnimation bound to it, directly or inherited from its SkelRoot. The
animation may list a subset of the joints in its own order (mapped with
``UsdSkel.AnimMapper``); joints it does not animate hold their rest transforms. Every
authored time sample is a frame and a key (``clip.meta.keyed``); sample times may be
fractional. The clip is in tweenkit's frame, Y-up centimetres, whatever the stage's
``upAxis`` and ``metersPerUnit``: roots are turned up and every translation scaled. The
Skeleton's placement in the scene (its prim transforms) is not baked into the clip: the
clip is the skeleton's own space, as UsdSkel defines it.

Writing back into the stage it came from: every layer, prim, variant and value stays as it
was except the animation's time samples (or a new SkelAnimation with ``new_animation``), in
the stage's own axis and units. ``as_layer`` writes a small override layer that sublayers
the original instead. A clip from another format becomes a new stage: SkelRoot, Skeleton
(rest and bind transforms) and SkelAnimation, Y-up, metersPerUnit 0.01.
"""

from __future__ import annotations

import functools
import json
import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Clip
from tweenkit.core.meta import BvhLayout, ClipMeta
from tweenkit.errors import FormatError, UsageError
from tweenkit.formats.character import Character, carried, rigid
from tweenkit.formats.document import Document
from tweenkit.formats.transforms import Placement, clip_from_trs, interp_samples, trs_from_clip
from tweenkit.formats.usd_character import author_character, read_character

READ_OPTIONS = {"skeleton", "world"}
WRITE_OPTIONS = {"new_animation", "as_layer"}
Z_UP_TO_Y_UP = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0])  # -90 degrees about X
BVH_LAYOUT_KEY = "tweenkit:bvh"  # Skeleton customData: the BVH channel layout a clip came with
BVH_ANGLES_ATTR = "tweenkit:bvhEulerAngles"  # Skeleton float3[] samples: the BVH's own angles (float32 quats lose digits)


@dataclass
class UsdSource:
    """What the writer needs to put a completed clip back into the stage it was read from."""

    path: Path
    skeleton: str  # prim path
    animation: str | None  # SkelAnimation prim path
    anim_to_skel: np.ndarray  # (Ja,) skeleton joint index of each animation joint
    up_axis: str
    meters_per_unit: float
    tcps: float
    sample_times: np.ndarray  # (T,) seconds of the source samples
    scales: np.ndarray  # (T, J, 3) every joint's scale at those times (rest scale where not animated)
    animated: dict[str, bool]  # attribute name -> whether it has time samples
    world: bool = False  # read in world space: the Skeleton's placement is folded into the clip


@contextmanager
def usd_diagnostics() -> Iterator[list[str]]:
    """Collect what usd-core prints on stderr (version and asset warnings) instead of showing it.

    The lines are kept in the yielded list; ``TWEENKIT_USD_WARNINGS=1`` lets them through."""
    lines: list[str] = []
    if os.environ.get("TWEENKIT_USD_WARNINGS"):
        yield lines
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines.extend(sink.read().decode("utf-8", "replace").splitlines())


def _open_stage(path: Path):
    from pxr import Tf, Usd

    try:
        with usd_diagnostics():
            stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as e:
        first = str(e).strip().splitlines()[-1] if str(e).strip() else "unreadable"
        raise FormatError(f"not a readable USD stage ({first.strip()})", path) from None
    if stage is None:
        raise FormatError("not a readable USD stage", path)
    return stage


# --- axis and units ---------------------------------------------------------------------


def _stage_frame(up_axis: str) -> Placement:
    """The turn that takes a stage's up axis to tweenkit's Y-up."""
    return Placement(np.array(Z_UP_TO_Y_UP if up_axis.upper() == "Z" else quat.IDENTITY, dtype=np.float64), 1.0, np.zeros(3))


def _world_placement(prim, codes: list[float]) -> Placement:
    """The Skeleton prim's local-to-world transform at each time code, as a per-frame Placement ((T, 1, ...) arrays)."""
    from pxr import Usd, UsdGeom

    xf = UsdGeom.Xformable(prim)
    matrices = [np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode(c)), dtype=np.float64).T for c in codes]
    for c, m in zip(codes, matrices):
        if not np.all(np.isfinite(m)):
            raise FormatError(
                f"Skeleton {prim.GetPath()}: its local-to-world transform at time {c} is not finite (a prim above it, or its own xformOps, hold NaN or inf)"
            )
    places = [Placement.from_matrix(m) for m in matrices]
    return Placement(
        np.stack([p.rotation for p in places])[:, None],
        np.array([p.scale for p in places])[:, None, None],
        np.stack([p.translation for p in places])[:, None],
    )


def _to_clip_space(rot, pos, parents, up_axis, mpu) -> tuple[np.ndarray, np.ndarray]:
    return _stage_frame(up_axis).fold(rot, pos, np.asarray(parents) < 0, float(mpu) * 100.0)


def _from_clip_space(rot, pos, parents, up_axis, mpu) -> tuple[np.ndarray, np.ndarray]:
    return _stage_frame(up_axis).unfold(rot, pos, np.asarray(parents) < 0, float(mpu) * 100.0)


# --- reading ----------------------------------------------------------------------------


def _quats(array) -> np.ndarray:
    """Vt.QuatfArray -> (N, 4) float64, w first."""
    a = np.array(array, dtype=np.float64).reshape(-1, 4)
    return a[:, [3, 0, 1, 2]]


def _joint_names(skel, joints: list[str]) -> list[str]:
    """Unique names: the Skeleton's jointNames when authored and unique, else leaf names made unique."""
    authored = skel.GetJointNamesAttr().Get()
    if authored is not None and len(authored) == len(joints) and len(set(authored)) == len(joints):
        return [str(n) for n in authored]
    leaves = [j.rsplit("/", 1)[-1] for j in joints]
    return _unique(["_".join(j.split("/")[-2:]) if leaves.count(leaf) > 1 else leaf for j, leaf in zip(joints, leaves)])


def _skeletons(stage) -> list:
    from pxr import Usd, UsdSkel

    return [p for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()) if p.IsA(UsdSkel.Skeleton)]


def _skel_query(prim):
    from pxr import Usd, UsdSkel

    cache = UsdSkel.Cache()
    root = UsdSkel.Root.Find(prim)
    if root:
        cache.Populate(root, Usd.TraverseInstanceProxies())
    return cache.GetSkelQuery(UsdSkel.Skeleton(prim))


def load_usd(path: Path, skeleton: str | None = None, world: bool = False) -> Document:
    """Read one skeleton and its animation from a USD stage (``world``: in world space, the Skeleton's
    placement in the scene baked in; by default in the skeleton's own space). usd-core's warnings
    are kept off stderr (``TWEENKIT_USD_WARNINGS=1`` shows them)."""
    with usd_diagnostics():
        return _load(path, skeleton, world)


def _load(path: Path, skeleton: str | None, world: bool) -> Document:
    from pxr import UsdGeom

    stage = _open_stage(path)
    prims = _skeletons(stage)
    if not prims:
        raise FormatError("no UsdSkel Skeleton in this stage (nothing to animate)", path)
    paths = [str(p.GetPath()) for p in prims]
    if skeleton is not None:
        if skeleton not in paths:
            raise UsageError(f"no Skeleton at {skeleton} (skeletons: {', '.join(paths)})", path)
        prim, how = prims[paths.index(skeleton)], "--skeleton"
    else:
        animated = [p for p in prims if _skel_query(p).GetAnimQuery()]
        prim, how = (animated or prims)[0], "default"
    up, mpu = str(UsdGeom.GetStageUpAxis(stage)), float(UsdGeom.GetStageMetersPerUnit(stage))
    clip, source = _read_skeleton(stage, prim, path, up, mpu, world)
    info = {
        "skeleton": str(prim.GetPath()),
        "skeleton_choice": how,
        "skeletons": paths,
        "space": "world" if world else "skeleton",
    }
    return Document(path, "usd", [clip], source, info, functools.partial(_character, source, clip))


def _character(source: UsdSource, clip: Clip):
    """The meshes the Skeleton skins, in the clip's space (:func:`usd_character.read_character`)."""
    from pxr import UsdGeom

    g_rot, g_pos = clip.frames(slice(0, 1)).global_transforms()
    frame0 = rigid(g_rot[0], g_pos[0])
    frame = _stage_frame(source.up_axis)
    to_clip = np.eye(4)
    to_clip[:3, :3] = quat.to_matrix(frame.rotation) * (source.meters_per_unit * 100.0)
    stage = _open_stage(source.path)
    prim = stage.GetPrimAtPath(source.skeleton)
    if source.world:
        to_clip = (
            to_clip
            @ np.array(
                UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(source.sample_times[0] * source.tcps), dtype=np.float64
            ).T
        )
    joints = [str(j) for j in _skel_query(prim).GetJointOrder()]
    return read_character(source.path, source.skeleton, joints, frame0, to_clip, float(source.sample_times[0] * source.tcps))


def _rest_transforms(query, skel, parents: np.ndarray, path: Path):
    """The joints' local rest transforms (Vt.Matrix4dArray): ``restTransforms``, or where those are
    not authored, local transforms made from the world-space ``bindTransforms``."""
    from pxr import Gf, Usd, Vt

    J, where = len(parents), f"Skeleton {skel.GetPath()}"
    rest = skel.GetRestTransformsAttr().Get()
    if rest:
        if len(rest) != J:
            raise FormatError(f"{where}: {len(rest)} restTransforms for {J} joints", path)
        local = query.ComputeJointLocalTransforms(Usd.TimeCode.Default(), True)
    else:
        bind = skel.GetBindTransformsAttr().Get()
        if not bind or len(bind) != J:
            raise FormatError(f"{where} has no restTransforms, and no bindTransforms for its {J} joints to make them from", path)
        local = Vt.Matrix4dArray(
            [bind[j] * (bind[int(parents[j])].GetInverse() if parents[j] >= 0 else Gf.Matrix4d(1.0)) for j in range(J)]
        )
    if not np.all(np.isfinite(np.array(local, dtype=np.float64))):
        raise FormatError(f"{where}: its rest transforms hold values that are not finite numbers", path)
    return local


def _sampled_pose(anim_q, codes: list, n_anim: int, skel_to_anim: np.ndarray, rest: tuple, path: Path) -> tuple:
    """The animation's local translations, rotations (normalized) and scales at ``codes``, on the
    skeleton's joints (``skel_to_anim``: each joint's animation index, -1 where the rest pose holds)."""
    from pxr import Usd

    T, J = len(codes), len(skel_to_anim)
    trans, rots, scales = (np.broadcast_to(r, (T, J, r.shape[-1])).copy() for r in rest)
    mapped = skel_to_anim >= 0
    for i, code in enumerate(codes if n_anim else []):
        t, r, s = anim_q.ComputeJointLocalTransformComponents(Usd.TimeCode(code))
        for name, values in (("translations", t), ("rotations", r)):
            if len(values) != n_anim:
                raise FormatError(
                    f"SkelAnimation {anim_q.GetPrim().GetPath()}: at time {code}, {name} has {len(values)} entries for {n_anim} joints",
                    path,
                )
        trans[i, mapped] = np.array(t, dtype=np.float64)[skel_to_anim[mapped]]
        rots[i, mapped] = _quats(r)[skel_to_anim[mapped]]
        if len(s) == n_anim:
            scales[i, mapped] = np.array(s, dtype=np.float64)[skel_to_anim[mapped]]
    norms = np.linalg.norm(rots, axis=-1)
    if not np.all(np.isfinite(norms)) or np.any(norms < 1e-6):
        raise FormatError(f"SkelAnimation {anim_q.GetPrim().GetPath()}: a rotation is zero or not a number", path)
    return trans, quat.normalize(rots), scales


def _parents(prim, joints: list[str], parents: np.ndarray, path: Path) -> np.ndarray:
    """The topology's parent indices, checked: parents before children, and a root only where the
    joint's path names no parent (UsdSkel makes a joint whose parent path is not a joint a root)."""
    if np.any(parents >= np.arange(len(parents))):
        raise FormatError(f"Skeleton {prim.GetPath()}: a joint is listed before its parent", path)
    listed = set(joints)
    for j in np.flatnonzero(parents < 0):
        above = joints[j].rpartition("/")[0]
        if above and above not in listed:
            raise FormatError(
                f"Skeleton {prim.GetPath()}: joint {joints[j]!r} names the parent {above!r}, which is not one of its joints", path
            )
    return parents


def _read_skeleton(stage, prim, path: Path, up: str, mpu: float, world: bool) -> tuple[Clip, UsdSource]:
    from pxr import UsdSkel, Vt

    query = _skel_query(prim)
    if not query:
        raise FormatError(f"Skeleton {prim.GetPath()} is not valid (check its joints and transforms)", path)
    skel = UsdSkel.Skeleton(prim)
    joints = [str(j) for j in query.GetJointOrder()]
    parents = _parents(prim, joints, np.array(query.GetTopology().GetParentIndices(), dtype=np.int64), path)
    J = len(joints)
    rest_xf = _rest_transforms(query, skel, parents, path)
    rest = UsdSkel.DecomposeTransforms(rest_xf)
    if not rest:
        raise FormatError(f"Skeleton {prim.GetPath()}: rest transforms cannot be decomposed", path)
    rest_t = np.array(rest_xf, dtype=np.float64).reshape(J, 4, 4)[:, 3, :3]  # double, as authored
    rest_r = _quats(rest[1])
    rest_s = np.array(rest[2], dtype=np.float64)
    tcps = float(stage.GetTimeCodesPerSecond())
    if not 0 < tcps < float("inf"):
        raise FormatError(f"timeCodesPerSecond is {tcps:g}: time codes cannot be turned into seconds", path)

    anim_q = query.GetAnimQuery()
    targets = UsdSkel.BindingAPI(prim).GetAnimationSourceRel().GetTargets()
    if targets and not anim_q:
        raise FormatError(
            f"Skeleton {prim.GetPath()}: skel:animationSource points to {targets[0]}, which is not a SkelAnimation", path
        )
    anim_order = [str(j) for j in anim_q.GetJointOrder()] if anim_q else []
    mapper = UsdSkel.AnimMapper(Vt.TokenArray(anim_order), Vt.TokenArray(joints))
    skel_to_anim = np.array(mapper.Remap(Vt.IntArray(list(range(len(anim_order)))), Vt.IntArray([-1] * J)), dtype=np.int64)
    anim_to_skel = np.full(len(anim_order), -1, dtype=np.int64)
    anim_to_skel[skel_to_anim[skel_to_anim >= 0]] = np.nonzero(skel_to_anim >= 0)[0]
    codes = list(anim_q.GetJointTransformTimeSamples()) if anim_q else []
    if not codes:
        codes = [stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else 0.0]
    T = len(codes)
    trans, rots, scales = _sampled_pose(anim_q, codes, len(anim_order), skel_to_anim, (rest_t, rest_r, rest_s), path)

    # The placement of the frames and of the rest pose.
    places = {T: _world_placement(prim, codes), 1: _world_placement(prim, codes[:1])} if world else {}

    def to_clip(r, p):
        if places:
            r, p = places[r.shape[0]].fold(r, p, parents < 0, 1.0)
        return _to_clip_space(r, p, parents, up, mpu)

    sk, rot_c, pos_c, translated = clip_from_trs(
        _joint_names(skel, joints), parents, rots, trans, scales, (rest_t, rest_r, rest_s), to_clip
    )
    times = np.asarray(codes, dtype=np.float64) / tcps
    anim_prim = anim_q.GetPrim() if anim_q else None
    meta = ClipMeta(
        name=anim_prim.GetName() if anim_prim else prim.GetName(),
        keyed=True,
        default_fps=tcps,
        bvh=_read_bvh_layout(prim, codes, J),
        up="Y",
    )
    clip = Clip(sk, rot_c, pos_c, fps=tcps, translated=translated, meta=meta, times=times)
    animated = {}
    if anim_prim:
        anim = UsdSkel.Animation(anim_prim)
        attrs = {"translations": anim.GetTranslationsAttr(), "rotations": anim.GetRotationsAttr(), "scales": anim.GetScalesAttr()}
        animated = {name: attr.GetNumTimeSamples() > 0 for name, attr in attrs.items()}
    source = UsdSource(
        path=path,
        skeleton=str(prim.GetPath()),
        animation=str(anim_prim.GetPath()) if anim_prim else None,
        anim_to_skel=anim_to_skel,
        up_axis=up,
        meters_per_unit=mpu,
        tcps=tcps,
        sample_times=times,
        scales=scales,
        animated=animated,
        world=world,
    )
    return clip, source


# --- writing ----------------------------------------------------------------------------


def _codes(times: np.ndarray, tcps: float) -> list[float]:
    """Time codes of clip times; whole codes where the product is within rounding of one, else 9 decimals."""
    codes = times * tcps
    whole = np.round(codes)
    return [float(w) if abs(c - w) < 1e-6 else round(float(c), 9) for c, w in zip(codes, whole)]


def _author_animation(
    anim,
    clip: Clip,
    to_skel: np.ndarray,
    up: str,
    mpu: float,
    codes: list[float],
    scales: np.ndarray,
    animated: dict[str, bool],
    place: Placement | None = None,
) -> None:
    """Write the clip's joints ``to_skel`` as time samples on the SkelAnimation ``anim``.

    scales : (T, J, 3) every joint's scale at the clip's frames; ``place``: the world placement a
    clip read in world space carries, taken out again."""
    from pxr import Sdf, Usd, Vt

    parents = clip.skeleton.parents

    def from_clip(r, p):
        r, p = _from_clip_space(r, p, parents, up, mpu)
        return place.unfold(r, p, parents < 0, 1.0) if place is not None else (r, p)

    rot, pos = trs_from_clip(clip, scales, from_clip)
    rot, pos, scales = rot[:, to_skel], pos[:, to_skel], scales[:, to_skel]
    attrs = {
        "translations": anim.CreateTranslationsAttr(),
        "rotations": anim.CreateRotationsAttr(),
        "scales": anim.CreateScalesAttr(),
    }
    values = {
        "translations": lambda i: Vt.Vec3fArray.FromNumpy(pos[i].astype(np.float32)),
        "rotations": lambda i: Vt.QuatfArray.FromNumpy(rot[i][:, [1, 2, 3, 0]].astype(np.float32)),
        "scales": lambda i: Vt.Vec3hArray.FromNumpy(scales[i].astype(np.float16)),
    }
    with Sdf.ChangeBlock():
        for name, value in values.items():
            attr = attrs[name]
            if not animated.get(name, True):
                continue
            attr.Clear()
            for i, code in enumerate(codes):
                attr.Set(value(i), Usd.TimeCode(code))


def _anchor_asset_paths(layer, source_layer, folder: Path) -> None:
    """Keep the copy's asset paths pointing where the source's did, from the copy's ``folder``.

    Paths that resolve to nothing are left as they are (the input's own problem, kept, not made worse)."""
    from pxr import UsdUtils

    def fix(asset: str) -> str:
        if not asset or asset.startswith(("/", "@")) or "://" in asset or ":" in asset.split("/")[0]:
            return asset
        absolute = source_layer.ComputeAbsolutePath(asset)
        if "[" in absolute:  # inside a package (.usdz): keep the package-relative form
            return absolute
        if not os.path.exists(absolute):
            return asset
        return os.path.relpath(absolute, folder)

    UsdUtils.ModifyAssetPaths(layer, fix)


def _copy_stage_metadata(layer, source_layer) -> None:
    for key in (
        "timeCodesPerSecond",
        "framesPerSecond",
        "startTimeCode",
        "endTimeCode",
        "upAxis",
        "metersPerUnit",
        "defaultPrim",
    ):
        if source_layer.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, source_layer.pseudoRoot.GetInfo(key))


def _rewrite(source: UsdSource, clip: Clip, tmp: Path, final: Path, new_animation: str | None, as_layer: bool) -> None:
    from pxr import Sdf, Usd, UsdSkel, Vt

    src_stage = _open_stage(source.path)
    src_layer = src_stage.GetRootLayer()
    if clip.skeleton.num_joints != len(_skel_query(src_stage.GetPrimAtPath(source.skeleton)).GetJointOrder()):
        raise FormatError("the clip's skeleton is not the source stage's (joint counts differ)", final)
    package = final.suffix.lower() == ".usdz"
    if as_layer and package:
        raise UsageError("--as-layer writes an override layer: give a .usda or .usdc output", final)
    with tempfile.TemporaryDirectory(dir=final.parent, prefix=f".{final.name}.") as work:
        layer_path = Path(work) / (final.stem + ".usdc") if package else tmp
        layer = Sdf.Layer.CreateNew(str(layer_path))
        if as_layer:
            layer.subLayerPaths.append(os.path.relpath(source.path.resolve(), final.parent.resolve()))
            _copy_stage_metadata(layer, src_layer)
        else:
            layer.TransferContent(src_layer)
            _anchor_asset_paths(layer, src_layer, layer_path.parent.resolve())
        stage = Usd.Stage.Open(layer)
        skel_prim = stage.GetPrimAtPath(source.skeleton)
        to_skel, animated = source.anim_to_skel, dict(source.animated)
        if new_animation or source.animation is None:
            name = new_animation or "Animation"
            anim_path = skel_prim.GetPath().AppendChild(name)
            if stage.GetPrimAtPath(anim_path):
                raise UsageError(f"a prim {anim_path} exists already: pick another --new-animation name", final)
            anim = UsdSkel.Animation.Define(stage, anim_path)
            if source.animation is None:
                to_skel = np.arange(clip.skeleton.num_joints)
            joints = list(_skel_query(skel_prim).GetJointOrder())
            anim.CreateJointsAttr(Vt.TokenArray([joints[j] for j in to_skel]))
            animated = {"translations": True, "rotations": True, "scales": True}
            UsdSkel.BindingAPI.Apply(skel_prim).CreateAnimationSourceRel().SetTargets([anim_path])
        else:
            anim = UsdSkel.Animation(stage.GetPrimAtPath(source.animation))
        codes = _codes(clip.frame_times, source.tcps)
        scales = interp_samples(source.sample_times, source.scales, clip.frame_times)
        place = _world_placement(skel_prim, codes) if source.world else None
        _author_animation(anim, clip, to_skel, source.up_axis, source.meters_per_unit, codes, scales, animated, place)
        _extend_time_range(stage, codes)
        layer.Save()
        if package:
            _package(layer_path, tmp)


def _extend_time_range(stage, codes: list[float]) -> None:
    if not codes:
        return
    if not stage.HasAuthoredTimeCodeRange() or stage.GetStartTimeCode() > codes[0]:
        stage.SetStartTimeCode(codes[0])
    if not stage.HasAuthoredTimeCodeRange() or stage.GetEndTimeCode() < codes[-1]:
        stage.SetEndTimeCode(codes[-1])


def _package(layer_path: Path, usdz: Path) -> None:
    from pxr import Sdf, UsdUtils

    usdz.unlink(missing_ok=True)
    with usd_diagnostics():
        packaged = UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer_path)), str(usdz))
    if packaged:
        return
    # usd-core reports failure when a dependency does not resolve, yet writes the package; an
    # input's missing texture is the input's problem, so only a missing package is an error here.
    with usd_diagnostics():
        unresolved = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(layer_path)))[2]
    if not usdz.exists() or not unresolved:
        raise FormatError("usd-core could not package the .usdz", usdz)


def _matrix(rotation: np.ndarray, translation: np.ndarray):
    """Gf.Matrix4d of a rotation (w first) then translation."""
    from pxr import Gf

    m = Gf.Matrix4d(1.0)
    m.SetTransform(Gf.Rotation(Gf.Quatd(*[float(x) for x in rotation])), Gf.Vec3d(*[float(x) for x in translation]))
    return m


def _create(clip: Clip, tmp: Path, final: Path, character: Character | None = None) -> None:
    """A new stage: SkelRoot /Character, its Skeleton and SkelAnimation (Y-up, cm), and the
    ``character``'s skinned meshes and materials bound to the Skeleton where there is one (its
    textures packaged into a .usdz, else in a ``NAME_textures`` folder beside the layer)."""
    from pxr import Gf, Tf, Usd, UsdGeom, UsdSkel, Vt

    package = final.suffix.lower() == ".usdz"
    sk = clip.skeleton
    with tempfile.TemporaryDirectory(dir=final.parent, prefix=f".{final.name}.") as work:
        layer_path = Path(work) / (final.stem + ".usdc") if package else tmp
        stage = Usd.Stage.CreateNew(str(layer_path))
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 0.01)
        fps = 1.0 / clip.frame_step() if clip.evenly_spaced() and clip.num_frames > 1 else clip.fps
        stage.SetTimeCodesPerSecond(fps)
        stage.SetFramesPerSecond(fps)
        codes = _codes(clip.frame_times - clip.frame_times[0], fps)
        stage.SetStartTimeCode(codes[0])
        stage.SetEndTimeCode(codes[-1])
        root = UsdSkel.Root.Define(stage, "/Character")
        stage.SetDefaultPrim(root.GetPrim())
        skel = UsdSkel.Skeleton.Define(stage, "/Character/Skeleton")
        ids = _unique([Tf.MakeValidIdentifier(n) for n in sk.names])
        paths: list[str] = []
        for j, p in enumerate(sk.parents):
            paths.append(ids[j] if p < 0 else f"{paths[p]}/{ids[j]}")
        skel.CreateJointsAttr(Vt.TokenArray(paths))
        skel.CreateJointNamesAttr(Vt.TokenArray(sk.names))
        rest = sk.rest_pose()
        g_rot, g_pos = rest.global_transforms()
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_matrix(r, t) for r, t in zip(rest.rotations[0], rest.positions[0])]))
        if character is not None:  # the bind pose the meshes were bound in (row vectors, as Gf keeps them)
            skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(m.T.tolist()) for m in character.bind]))
        else:
            skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_matrix(r, t) for r, t in zip(g_rot[0], g_pos[0])]))
        if clip.meta.bvh:
            _author_bvh_layout(skel.GetPrim(), clip, codes)
        anim = UsdSkel.Animation.Define(stage, "/Character/Skeleton/Animation")
        anim.CreateJointsAttr(Vt.TokenArray(paths))
        binding = UsdSkel.BindingAPI.Apply(skel.GetPrim())
        binding.CreateAnimationSourceRel().SetTargets([anim.GetPath()])
        ones = np.ones((clip.num_frames, sk.num_joints, 3))
        _author_animation(
            anim,
            clip,
            np.arange(sk.num_joints),
            "Y",
            0.01,
            codes,
            ones,
            {"translations": True, "rotations": True, "scales": True},
        )
        if character is not None:
            folder = f"{final.stem}_textures"
            author_character(
                stage, character, "/Character", skel.GetPath(), (Path(work) if package else final.parent) / folder, f"./{folder}"
            )
        stage.GetRootLayer().Save()
        if package:
            _package(layer_path, tmp)


def _read_bvh_layout(prim, codes: list[float], joints: int) -> BvhLayout | None:
    """The BVH layout and angles a Skeleton carries (written by :func:`_author_bvh_layout`), if any."""
    from pxr import Usd

    layout = prim.GetCustomDataByKey(BVH_LAYOUT_KEY)
    if not isinstance(layout, str):
        return None
    attr = prim.GetAttribute(BVH_ANGLES_ATTR)
    angles = None
    if attr and attr.GetNumTimeSamples():
        euler = [np.array(attr.Get(Usd.TimeCode(c)), dtype=np.float64) for c in codes]
        if all(e.shape == (joints, 3) for e in euler):
            angles = np.stack(euler)
    try:
        return BvhLayout.from_json(json.loads(layout), joints, angles)
    except ValueError:
        return None


def _author_bvh_layout(prim, clip: Clip, codes: list[float]) -> None:
    """Keep a BVH clip's channel layout and angles on the Skeleton, so USD -> BVH gives the file back."""
    from pxr import Sdf, Usd, Vt

    bvh = clip.meta.bvh
    prim.SetCustomDataByKey(BVH_LAYOUT_KEY, json.dumps(bvh.to_json()))
    euler = bvh.reference(clip.num_frames, clip.skeleton.num_joints)
    if euler is None:
        return
    attr = prim.CreateAttribute(BVH_ANGLES_ATTR, Sdf.ValueTypeNames.Float3Array, custom=True)
    for code, e in zip(codes, np.asarray(euler)):
        attr.Set(Vt.Vec3fArray.FromNumpy(e.astype(np.float32)), Usd.TimeCode(code))


def _unique(ids: list[str]) -> list[str]:
    """The names with repeats numbered: a, a_1, a_2."""
    seen: dict[str, int] = {}
    out = []
    for i in ids:
        n = seen.get(i, 0)
        seen[i] = n + 1
        out.append(i if n == 0 else f"{i}_{n}")
    return out


def save_usd(doc: Document, path: Path, final: Path, new_animation: str | None = None, as_layer: bool = False) -> None:
    """Registry writer: back into the source stage when the document came from USD, else a new stage."""
    clip = doc.single(final)
    if doc.format != "usd" and (new_animation or as_layer):
        raise UsageError("--new-animation and --as-layer need a USD input to add to", final)
    with usd_diagnostics():
        if doc.format == "usd":
            _rewrite(doc.source, clip, path, final, new_animation, as_layer)
        else:
            _create(clip, path, final, carried(doc, final))
        _open_stage(path)  # what is published must read back: usd-core writes some values (a NaN) it cannot parse


readers = {ext: load_usd for ext in ("usd", "usda", "usdc", "usdz")}
writers = {ext: save_usd for ext in ("usd", "usda", "usdc", "usdz")}
