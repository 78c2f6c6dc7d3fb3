"""FBX (.fbx): read with ufbx (the ``fbx`` extra), written as binary FBX by :mod:`fbx_tree`.

Reading takes the bone nodes (and any node between two bones) as the skeleton and each
animation stack as a clip: its frames are every frame of the stack plus any key between frames,
each joint's own curve keys its keys. The joints' local transforms are FBX's (pre/post-rotations,
pivots and offsets folded in; :mod:`fbx_scene`); the file's axes and unit become tweenkit's Y-up
centimetres, and whatever a root bone hangs under (an armature's node) its placement. An FBX
file's meshes come along as its ``character`` (:mod:`fbx_character`; FBX 5/6 through
:mod:`fbx_legacy`).

Writing a document read from an FBX 7.x file (binary, or ASCII through :mod:`fbx_ascii`)
rewrites that file as binary FBX 7.4 or later: the completed stacks' translation and rotation
curves of the skeleton are replaced, everything else (meshes, skins, materials, other stacks,
the joints' scale curves) is kept record for record. Any other document (BVH, USD, glTF, an
FBX 5/6 file) becomes a new binary FBX 7.4 file with the skeleton as LimbNodes, one stack per
clip (an FBX 5/6 source's every stack), and the document's character where it has one.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Clip
from tweenkit.core.meta import ClipMeta, KeyMask
from tweenkit.errors import FormatError
from tweenkit.formats import fbx_ascii, fbx_legacy, fbx_tree
from tweenkit.formats.character import carried
from tweenkit.formats.document import Document, pick_animations
from tweenkit.formats.fbx_character import character_records, read_character
from tweenkit.formats.fbx_curves import KTIME, kinds_of, layers_of, objects_and_links, skeleton_channels, text
from tweenkit.formats.fbx_records import Ids, connect, obj, prop
from tweenkit.formats.fbx_scene import SceneData, StackData, read_scene
from tweenkit.formats.fbx_transform import lcl_values, quat_euler
from tweenkit.formats.fbx_tree import Record
from tweenkit.formats.transforms import Placement, clip_from_trs, interp_samples, place_roots, trs_from_clip

READ_OPTIONS = {"animation", "first"}
WRITE_VERSION = 7400
_AXES = {0: (0, 1), 1: (0, -1), 2: (1, 1), 3: (1, -1), 4: (2, 1), 5: (2, -1)}  # ufbx CoordinateAxis -> (axis, sign)


@dataclass
class FbxSource:
    """What writing an FBX back needs: the scene as read, the file's record tree (FBX 7.x
    only), each root joint's placement and the stacks read (their joint scales among them)."""

    path: Path
    scene: SceneData
    tree: list[Record] | None
    placement: dict[int, Placement] = field(default_factory=dict)
    stacks: list[StackData] = field(default_factory=list)


def _axes_matrix(axes: tuple[int, int, int]) -> np.ndarray:
    """The 4x4 rotation taking the file's axes (right, up, front) to tweenkit's X right, Y up, Z front."""
    if any(a not in _AXES for a in axes):  # files that do not say (FBX 5): Y up
        return np.eye(4)
    m = np.zeros((4, 4))
    m[3, 3] = 1.0
    for row, a in enumerate(axes):
        axis, sign = _AXES[a]
        m[row, axis] = sign
    if abs(np.linalg.det(m[:3, :3]) - 1.0) > 1e-6:
        raise FormatError("its axes are left-handed or repeated, which tweenkit cannot read")
    return m


def load_fbx(path: Path, animation: str | None = None, first: bool = False) -> Document:
    """Read the skeleton of an FBX file and its animation stacks, one clip per stack."""
    parsed = _parsed(path.read_bytes())
    tree = parsed[0] if parsed is not None and parsed[1] >= 7100 else None
    scene = read_scene(path, lambda names: pick_animations(names, animation, first, path), tree)
    if not scene.stacks:
        raise FormatError("no animation stack moves the skeleton (nothing to complete)")
    src = FbxSource(path, scene, tree)
    axes = _axes_matrix(scene.axes)
    for j in np.nonzero(scene.parents < 0)[0]:
        src.placement[int(j)] = Placement.from_matrix(axes @ scene.above[int(j)])
    clips = [_clip(src, stack) for stack in scene.stacks]
    src.stacks = list(scene.stacks)
    info = {"animations": [c.meta.name for c in clips], "fbx_version": scene.version, "ascii": scene.ascii}
    to_clip = np.diag([scene.unit_cm, scene.unit_cm, scene.unit_cm, 1.0]) @ axes
    character = _character(parsed, path, scene, clips[0].skeleton, to_clip)
    return Document(path, "fbx", clips, src, info, character)


def _character(parsed, path: Path, scene: SceneData, skeleton, to_clip: np.ndarray):
    """The document's lazy character: the meshes of an FBX 7 tree, or of an FBX 5/6 one in FBX 7's form."""
    if parsed is None:
        return None
    records, version = parsed
    if version >= 7100:
        return functools.partial(read_character, records, path, scene, skeleton, to_clip)
    records, models = fbx_legacy.as_fbx7(records)
    named = dataclasses.replace(
        scene,
        ids=[models.get(n, -1) for n in scene.names],
        mesh_worlds={models[k]: m for k, m in scene.mesh_worlds.items() if k in models},
    )
    return functools.partial(read_character, records, path, named, skeleton, to_clip)


def records_of(raw: bytes) -> list[Record] | None:
    """The file's record tree, binary or ASCII, where it is FBX 7.x (None for FBX 5 and 6)."""
    parsed = _parsed(raw)
    return parsed[0] if parsed is not None and parsed[1] >= 7100 else None


def _parsed(raw: bytes) -> tuple[list[Record], int] | None:
    """(record tree, FBX version) of a binary or ASCII file, None where this reader does not follow
    it (ufbx then reads it, or says what is wrong). A broken binary 7.x file is an error."""
    binary = fbx_tree.is_binary(raw)
    try:
        tree = fbx_tree.parse(raw) if binary else fbx_ascii.parse(raw)
    except fbx_tree.TreeError:
        if binary and fbx_tree.version(raw) >= 7100:
            raise
        return None
    return tree, fbx_tree.version(raw) if binary else fbx_ascii.version(tree)


def _place(src: FbxSource, parents: np.ndarray, undo: bool = False):
    return lambda r, p: place_roots(src.placement, r, p, parents, src.scene.unit_cm, undo)


def _clip(src: FbxSource, stack: StackData) -> Clip:
    sc = src.scene
    skeleton, rot, pos, translated = clip_from_trs(
        _unique(sc.names), sc.parents, stack.rotation, stack.translation, stack.scale, sc.rest, _place(src, sc.parents)
    )
    mask = KeyMask(rotation=stack.own["rotation"], translation=stack.own["translation"])
    meta = ClipMeta(name=stack.name, keyed=True, default_fps=sc.fps, key_mask=mask, up="Y")
    return Clip(skeleton, rot, pos, fps=sc.fps, translated=translated, meta=meta, times=stack.times)


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}.{seen[n] - 1}")
    return out


# --- the joints' FBX curves ---------------------------------------------------------------


def _file_values(src: FbxSource, clip: Clip, scales: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, J, 3) Lcl Translation and (T, J, 3) Lcl Rotation of every joint in the source file's terms."""
    sc = src.scene
    rot, pos = trs_from_clip(clip, scales, _place(src, clip.skeleton.parents, undo=True))
    lcl_t, lcl_r = np.empty_like(pos), np.empty_like(pos)
    for j in range(rot.shape[1]):
        pivots = {k: v[j] for k, v in sc.pivots.items()}
        lcl_t[:, j], lcl_r[:, j] = lcl_values(pos[:, j], rot[:, j], scales[:, j], sc.order[j], sc.pre[j], sc.post[j], pivots)
    return lcl_t, lcl_r


# --- records ------------------------------------------------------------------------------


def _lcl(name: str, v) -> Record:
    """An Lcl Translation / Rotation / Scaling entry of a Model."""
    return prop(name, name, "", "A", *(float(a) for a in v))


def _curve(oid: int, times: np.ndarray, values: np.ndarray) -> Record:
    n = len(times)
    return obj(
        "AnimationCurve",
        oid,
        "",
        "AnimCurve",
        "",
        [
            Record("Default", [("D", float(values[0]))]),
            Record("KeyVer", [("I", 4008)]),
            Record("KeyTime", [("l", _ktime(times))]),
            Record("KeyValueFloat", [("f", values.astype(np.float32))]),
            Record("KeyAttrFlags", [("i", np.array([0x4], dtype=np.int32))]),  # linear between keys
            Record("KeyAttrDataFloat", [("f", np.zeros(4, dtype=np.float32))]),
            Record("KeyAttrRefCount", [("i", np.array([n], dtype=np.int32))]),
        ],
    )


def _ktime(times: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(times, dtype=np.float64) * KTIME).astype(np.int64)


def _curve_node(ids: Ids, layer: int, model: int, target: str, short: str, times: np.ndarray, values: np.ndarray):
    """An AnimationCurveNode of three curves driving ``model``'s ``target`` property: (objects, connections)."""
    node = ids()
    props = Record("Properties70", [], [prop(f"d|{a}", "Number", "", "A", float(values[0, k])) for k, a in enumerate("XYZ")])
    objects = [obj("AnimationCurveNode", node, short, "AnimCurveNode", "", [props])]
    links = [connect("OO", node, layer), connect("OP", node, model, target)]
    for k, a in enumerate("XYZ"):
        c = ids()
        objects.append(_curve(c, times, values[:, k]))
        links.append(connect("OP", c, node, f"d|{a}"))
    return objects, links


# --- writing back into the source file -----------------------------------------------------


def _rewrite(doc: Document, tmp: Path) -> None:
    """The source file's records with the completed stacks' skeleton curves replaced: each written
    channel's curve nodes (and curves) go from every layer of the stack, new ones go in its first."""
    src: FbxSource = doc.source
    records = [Record(r.name, list(r.values), list(r.children)) for r in src.tree]  # the source tree stays as read
    objects, links = objects_and_links(records)
    kinds = kinds_of(objects)
    ids = Ids(max(kinds, default=1) + 1000)
    for clip, stack in zip(doc.clips, src.stacks):
        scales = interp_samples(stack.times, stack.scale, clip.frame_times)
        lcl_t, lcl_r = _file_values(src, clip, scales)
        layers = layers_of(links, kinds, stack.id)
        if not layers:
            raise FormatError(f"stack {stack.name!r} has no animation layer to write into", doc.path)
        moved = _moved(clip, stack)
        channels = skeleton_channels(records, stack.id, src.scene.ids)
        drop = {i for key, nodes in channels.items() if key in moved for ch in nodes for i in (ch.node, *ch.curves)}
        objects.children = [o for o in objects.children if not (o.values and o.values[0][1] in drop)]
        links.children = [c for c in links.children if int(c.value(1)) not in drop and int(c.value(2)) not in drop]
        for j, model in enumerate(src.scene.ids):
            for channel, target, short, values in (
                ("translation", "Lcl Translation", "T", lcl_t),
                ("rotation", "Lcl Rotation", "R", lcl_r),
            ):
                if (j, channel) in moved:
                    o, c = _curve_node(ids, layers[0], model, target, short, clip.frame_times, values[:, j])
                    objects.children += o
                    links.children += c
    _state_version(records)
    _state_rate(records, src.scene.fps)
    tmp.write_bytes(fbx_tree.encode(records, max(src.scene.version, WRITE_VERSION)))


def _state_version(records: list[Record]) -> None:
    """The header extension's FBXVersion raised to what is written (an ASCII 7.1 file is written as binary 7.4)."""
    header = next((r for r in records if r.name == "FBXHeaderExtension"), None)
    found = header.child("FBXVersion") if header is not None else None
    if found is not None and found.values and int(found.value()) < WRITE_VERSION:
        header.children = [Record("FBXVersion", [("I", WRITE_VERSION)]) if c is found else c for c in header.children]


def _state_rate(records: list[Record], fps: float) -> None:
    """A file that leaves its frame rate to the reader (TimeMode 0, which the FBX SDK and ufbx read as
    30 fps and Blender as 25) states the rate it was read at."""
    settings = next((r for r in records if r.name == "GlobalSettings"), None)
    props = settings.child("Properties70") if settings is not None else None
    if props is None:
        return
    mode = next((p for p in props.children if p.values and text(p.value(0)) == "TimeMode"), None)
    if mode is not None and int(mode.values[-1][1]) != 0:
        return
    keep = [p for p in props.children if not (p.values and text(p.value(0)) in ("TimeMode", "CustomFrameRate"))]
    custom = [prop("TimeMode", "enum", "", "", 14), prop("CustomFrameRate", "double", "Number", "", float(fps))]
    stated = Record(props.name, props.values, keep + custom)
    settings.children = [stated if c is props else c for c in settings.children]  # a new list: the source tree stays


def _moved(clip: Clip, stack: StackData) -> set[tuple[int, str]]:
    """(joint, channel) pairs to write: those the stack keyed, and any the result moves off its rest."""
    sk = clip.skeleton
    turned = np.degrees(quat.angle(clip.rotations, sk.rest_rotations[None])).max(axis=0) > 1e-4
    shifted = np.abs(clip.positions - sk.offsets[None]).max(axis=(0, 2)) > 1e-4
    rotation = ~stack.own["rotation"].all(axis=0) | turned
    translation = ~stack.own["translation"].all(axis=0) | shifted
    return {(int(j), "rotation") for j in np.nonzero(rotation)[0]} | {(int(j), "translation") for j in np.nonzero(translation)[0]}


# --- a new file from any clip ---------------------------------------------------------------


def _create(doc: Document, tmp: Path, final: Path) -> None:
    """A new binary FBX 7.4 file: the skeleton as LimbNodes, one stack per clip, and the document's
    skinned meshes where it has them (:mod:`fbx_character`)."""
    ids = Ids(1_000_000)
    clips = _every_stack(doc)
    sk = clips[0].skeleton
    J = sk.num_joints
    models = [ids() for _ in range(J)]
    objects: list[Record] = []
    links: list[Record] = []
    rest_euler = quat_euler(sk.rest_rotations, "XYZ")
    for j in range(J):
        attr = ids()
        objects.append(
            obj("NodeAttribute", attr, sk.names[j], "NodeAttribute", "LimbNode", [Record("TypeFlags", [("S", "Skeleton")])])
        )
        props = Record(
            "Properties70",
            [],
            [_lcl("Lcl Translation", sk.offsets[j]), _lcl("Lcl Rotation", rest_euler[j]), _lcl("Lcl Scaling", (1.0, 1.0, 1.0))],
        )
        objects.append(obj("Model", models[j], sk.names[j], "Model", "LimbNode", [Record("Version", [("I", 232)]), props]))
        links.append(connect("OO", attr, models[j]))
        links.append(connect("OO", models[j], models[sk.parents[j]] if sk.parents[j] >= 0 else 0))
    for clip in clips:
        if clip.skeleton.names != sk.names:
            raise FormatError("the clips of one FBX file must share a skeleton", doc.path)
        times = clip.frame_times
        start, stop = int(_ktime(times[:1])[0]), int(_ktime(times[-1:])[0])
        stack, layer = ids(), ids()
        span = [
            prop("LocalStart", "KTime", "Time", "", ("L", start)),
            prop("LocalStop", "KTime", "Time", "", ("L", stop)),
            prop("ReferenceStart", "KTime", "Time", "", ("L", start)),
            prop("ReferenceStop", "KTime", "Time", "", ("L", stop)),
        ]
        name = clip.meta.name or (Path(doc.path).stem if doc.path else "Take 001")
        objects.append(obj("AnimationStack", stack, name, "AnimStack", "", [Record("Properties70", [], span)]))
        objects.append(obj("AnimationLayer", layer, "BaseLayer", "AnimLayer", "", []))
        links.append(connect("OO", layer, stack))
        euler = quat_euler(clip.rotations, "XYZ")
        for j in range(J):
            o, c = _curve_node(ids, layer, models[j], "Lcl Rotation", "R", times, euler[:, j])
            objects += o
            links += c
            if clip.translated[j]:
                o, c = _curve_node(ids, layer, models[j], "Lcl Translation", "T", times, clip.positions[:, j])
                objects += o
                links += c
    character = carried(doc, final)
    if character is not None and character.meshes:
        o, c = character_records(character, models, ids)
        objects += o
        links += c
    tmp.write_bytes(fbx_tree.encode(_document(objects, links, clips[0].fps), WRITE_VERSION))


def _every_stack(doc: Document) -> list[Clip]:
    """The clips a new file holds: an FBX 5/6 source's every stack (the file is rebuilt, so stacks
    left out by ``--animation`` are read again), the completed ones in place of their originals."""
    src = doc.source
    if doc.format != "fbx" or not isinstance(src, FbxSource) or src.scene.every_stack or not src.path.is_file():
        return doc.clips
    every = load_fbx(src.path).clips
    if every[0].skeleton.names != doc.clips[0].skeleton.names:  # retargeted: another skeleton
        return doc.clips
    done = {c.meta.name: c for c in doc.clips}
    return [done.pop(c.meta.name, c) for c in every] + list(done.values())


def _document(objects: list[Record], links: list[Record], fps: float) -> list[Record]:
    header = Record(
        "FBXHeaderExtension",
        [],
        [
            Record("FBXHeaderVersion", [("I", 1003)]),
            Record("FBXVersion", [("I", WRITE_VERSION)]),
            Record("Creator", [("S", "tweenkit")]),
        ],
    )
    settings = Record(
        "GlobalSettings",
        [],
        [
            Record("Version", [("I", 1000)]),
            Record(
                "Properties70",
                [],
                [
                    prop("UpAxis", "int", "Integer", "", 1),
                    prop("UpAxisSign", "int", "Integer", "", 1),
                    prop("FrontAxis", "int", "Integer", "", 2),
                    prop("FrontAxisSign", "int", "Integer", "", 1),
                    prop("CoordAxis", "int", "Integer", "", 0),
                    prop("CoordAxisSign", "int", "Integer", "", 1),
                    prop("UnitScaleFactor", "double", "Number", "", 1.0),
                    prop("OriginalUnitScaleFactor", "double", "Number", "", 1.0),
                    prop("TimeMode", "enum", "", "", 14),  # custom frame rate
                    prop("CustomFrameRate", "double", "Number", "", float(fps)),
                ],
            ),
        ],
    )
    counts: dict[str, int] = {}
    for o in objects:
        counts[o.name] = counts.get(o.name, 0) + 1
    definitions = Record(
        "Definitions",
        [],
        [Record("Version", [("I", 100)]), Record("Count", [("I", sum(counts.values()))])]
        + [Record("ObjectType", [("S", k)], [Record("Count", [("I", v)])]) for k, v in counts.items()],
    )
    return [
        header,
        Record("FileId", [("R", b"\x28\xb3\x2a\xeb\xb6\x24\xcc\xc2\xbf\xc8\xb0\x2a\xa9\x2b\xfc\xf1")]),
        Record("CreationTime", [("S", "1970-01-01 10:00:00:000")]),
        Record("Creator", [("S", "tweenkit")]),
        settings,
        definitions,
        Record("Objects", [], objects),
        Record("Connections", [], links),
    ]


def save_fbx(doc: Document, path: Path, final: Path) -> None:
    """Registry writer: back into the source file when it is FBX 7.x (binary or ASCII), else a new file."""
    if doc.format == "fbx" and doc.source.tree is not None:
        _rewrite(doc, path)
    else:
        _create(doc, path, final)


readers = {"fbx": load_fbx}
writers = {"fbx": save_fbx}
