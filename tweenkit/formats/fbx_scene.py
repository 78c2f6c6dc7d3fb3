"""What tweenkit takes from an FBX scene, read by ufbx (the ``fbx`` extra) into plain numpy data.

ufbx reads binary and ASCII FBX of every version and evaluates the transforms as the format
defines them (pre/post-rotation, pivots, offsets, rotation order). Its Python binding (0.0.5)
miscounts references when the same wrapper is handed out twice by a list (iterating a list,
or indexing one element again): freeing them later crashes the process. Everything here
therefore indexes each list once, keeps no wrapper past :func:`read_scene`, and hands back
numbers only. ``tests/test_fbx.py`` reads every shared FBX file in a child process to catch
a crash.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tweenkit.core import quat
from tweenkit.core.timeline import segments
from tweenkit.errors import FormatError, require_extra
from tweenkit.formats.fbx_curves import skeleton_channels
from tweenkit.formats.fbx_transform import PIVOTS, local_transform

CHANNELS = ("translation", "rotation", "scale")
LCL = {"translation": "Lcl Translation", "rotation": "Lcl Rotation", "scale": "Lcl Scaling"}
SAME_TIME = 1e-3  # key times closer than this many frames are one frame (KTime rounding, float seconds)
ORDERS = ("XYZ", "XZY", "YZX", "YXZ", "ZXY", "ZYX")  # ufbx.RotationOrder 0-5


@dataclass
class StackData:
    """One animation stack: key times and the joints' local TRS at them."""

    name: str
    id: int  # the AnimationStack's FBX object id
    begin: float
    end: float
    times: np.ndarray  # (T,) seconds, the union of the joints' own key times
    translation: np.ndarray  # (T, J, 3)
    rotation: np.ndarray  # (T, J, 4) w first
    scale: np.ndarray  # (T, J, 3)
    own: dict[str, np.ndarray]  # channel -> (T, J) bool: the joint's own key at that time


@dataclass
class SceneData:
    """The skeleton of an FBX scene and its stacks, in the file's own axes and units."""

    version: int
    ascii: bool
    fps: float
    unit_cm: float  # centimetres per file unit
    axes: tuple[int, int, int]  # ufbx CoordinateAxis of right, up, front
    names: list[str]
    parents: np.ndarray  # (J,)
    ids: list[int]  # each joint's FBX object id
    rest: tuple[np.ndarray, np.ndarray, np.ndarray]  # (J, 3), (J, 4), (J, 3) local TRS
    above: list[np.ndarray]  # per joint, the 4x4 world matrix of what a root joint hangs under
    world: np.ndarray  # (J, 4, 4) each joint's world matrix at rest (the file's space)
    mesh_worlds: dict[int | str, np.ndarray]  # each mesh Model's FBX id (FBX 5/6: name) -> its geometry's world at rest
    pre: np.ndarray  # (J, 3) PreRotation degrees (XYZ)
    post: np.ndarray  # (J, 3) PostRotation degrees
    pivots: dict[str, np.ndarray]  # PIVOTS name -> (J, 3)
    lcl: dict[str, np.ndarray]  # channel -> (J, 3) the static Lcl Translation / Rotation (degrees) / Scaling
    order: list[str]  # each joint's rotation order, FBX naming ("XYZ": X first)
    stacks: list[StackData] = field(default_factory=list)
    every_stack: bool = True  # whether every stack of the file was asked for (none left out by a filter)


def read_scene(path: Path, stack_filter=None, records: list | None = None) -> SceneData:
    """Read ``path`` with ufbx; ``stack_filter(names) -> indices`` picks the stacks to bake;
    ``records``: the file's record tree (FBX 7.x, binary or ASCII), whose curves are read as arrays."""
    require_extra("ufbx", "fbx", "reading FBX")
    import ufbx

    try:
        scene = ufbx.load_file(str(path), retain_dom=True)
    except ufbx.UfbxError as e:
        raise FormatError(f"cannot be read as FBX ({type(e).__name__}: {e})") from None
    nl = scene.nodes
    nodes = [nl[i] for i in range(len(nl))]
    del nl
    index = {n.typed_id: i for i, n in enumerate(nodes)}
    parent_of = {}
    for i, n in enumerate(nodes):
        p = n.parent
        parent_of[i] = None if p is None else index[p.typed_id]
        del p
    kinds = [int(n.attrib_type) for n in nodes]  # an enum, not a wrapper: no reference counted
    bones = {i for i, k in enumerate(kinds) if k == int(ufbx.ElementType.BONE)}
    if not bones:
        raise FormatError("no skeleton in this file (no bone nodes)")
    joints = _skeleton(bones, parent_of)
    where = {n: j for j, n in enumerate(joints)}
    parents = np.array([where.get(parent_of[n], -1) for n in joints], dtype=np.int64)
    # FBX applies pre- and post-rotations only where RotationActive is set (ufbx does the same)
    active = np.array([[_int(nodes[n], "RotationActive", 0)] for n in joints], dtype=np.float64)
    settings = scene.settings
    axes = settings.axes
    data = SceneData(
        version=int(scene.metadata.version),
        ascii=bool(scene.metadata.ascii),
        fps=float(settings.frames_per_second) or 30.0,
        unit_cm=float(settings.unit_meters) * 100.0 or 1.0,
        axes=(int(axes.right), int(axes.up), int(axes.front)),
        names=[nodes[n].name for n in joints],
        parents=parents,
        ids=[_object_id(nodes[n]) for n in joints],
        rest=_transforms([nodes[n].local_transform for n in joints]),
        above=[_matrix(nodes[parent_of[n]].node_to_world) if parent_of[n] is not None else np.eye(4) for n in joints],
        world=np.array([_matrix(nodes[n].node_to_world) for n in joints]).reshape(-1, 4, 4),
        mesh_worlds={_mesh_key(n): _matrix(n.geometry_to_world) for n, k in zip(nodes, kinds) if k == int(ufbx.ElementType.MESH)},
        pre=np.array([_vec3(nodes[n], "PreRotation") for n in joints]) * active,
        post=np.array([_vec3(nodes[n], "PostRotation") for n in joints]) * active,
        pivots={k: np.array([_vec3(nodes[n], k) for n in joints]) for k in PIVOTS},
        lcl={c: np.array([_vec3(nodes[n], p) for n in joints]) for c, p in LCL.items()},
        order=[ORDERS[int(nodes[n].rotation_order)] if int(nodes[n].rotation_order) < 6 else "XYZ" for n in joints],
    )
    sl = scene.anim_stacks
    stacks = [sl[i] for i in range(len(sl))]
    del sl
    chosen = stack_filter([s.name for s in stacks]) if stack_filter else range(len(stacks))
    data.every_stack = len(set(chosen)) == len(stacks)
    for k in chosen:
        stack = stacks[k]
        channels = skeleton_channels(records, _object_id(stack), data.ids) if records is not None else None
        baked = _bake(ufbx, scene, stack, nodes, joints, data, channels)
        if baked is not None:
            data.stacks.append(baked)
    del stacks, nodes, scene
    return data


def _skeleton(bones: set[int], parent_of: dict[int, int | None]) -> list[int]:
    """The bone nodes and any node between two of them, depth first (parents before children)."""
    keep = set(bones)
    for b in bones:
        chain, p = [], parent_of[b]
        while p is not None and p not in bones:
            chain.append(p)
            p = parent_of[p]
        if p is not None:  # a non-bone node between two bones stays in the hierarchy
            keep.update(chain)
    children: dict[int | None, list[int]] = {}
    for n in sorted(keep):
        children.setdefault(parent_of[n] if parent_of[n] in keep else None, []).append(n)
    order, todo = [], list(reversed(children.get(None, [])))
    while todo:  # depth first, siblings in the file's order
        n = todo.pop()
        order.append(n)
        todo.extend(reversed(children.get(n, [])))
    return order


def _mesh_key(node) -> int | str:
    """A mesh node's FBX id, or its name in FBX 5/6 files, whose objects are known by name."""
    oid = _object_id(node)
    return oid if oid >= 0 else node.name


def _object_id(node) -> int:
    dom = node.dom_node
    if dom is None:
        return -1
    values = dom.values
    first = values[0] if len(values) else None
    return int(first.value_int) if first is not None and int(first.type) == 0 else -1


def _vec3(node, name: str) -> tuple[float, float, float]:
    prop = node.props.find_prop(name)
    if prop is None:
        return (0.0, 0.0, 0.0)
    v = prop.value_vec4
    return (v.x, v.y, v.z)


def _int(node, name: str, default: int) -> int:
    prop = node.props.find_prop(name)
    return default if prop is None else int(prop.value_int)


def _matrix(m) -> np.ndarray:
    out = np.eye(4)
    for c, col in enumerate((m.c0, m.c1, m.c2, m.c3)):
        out[:3, c] = (col.x, col.y, col.z)
    return out


def _transforms(transforms) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.array([(x.translation.x, x.translation.y, x.translation.z) for x in transforms], dtype=np.float64)
    r = np.array([(x.rotation.w, x.rotation.x, x.rotation.y, x.rotation.z) for x in transforms], dtype=np.float64)
    s = np.array([(x.scale.x, x.scale.y, x.scale.z) for x in transforms], dtype=np.float64)
    return t.reshape(-1, 3), r.reshape(-1, 4), s.reshape(-1, 3)


def _keys(baked_list, rotation: bool, times_only: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    items = [baked_list[i] for i in range(len(baked_list))]
    times = np.array([k.time for k in items], dtype=np.float64)
    if times_only:
        return times, None
    if rotation:
        values = np.array([(k.value.w, k.value.x, k.value.y, k.value.z) for k in items], dtype=np.float64).reshape(-1, 4)
    else:
        values = np.array([(k.value.x, k.value.y, k.value.z) for k in items], dtype=np.float64).reshape(-1, 3)
    return times, values


def _baked(ufbx, scene, anim, where: dict[int, int], times_only: bool, **options) -> dict[int, dict[str, tuple]]:
    """joint -> channel -> (key times, values) of ufbx's bake of ``anim`` (joints by typed id in ``where``)."""
    bake = ufbx.bake_anim(scene, anim, **options)
    bl = bake.nodes
    out = {}
    for i in range(len(bl)):
        bn = bl[i]
        j = where.get(bn.typed_id)
        if j is not None:
            out[j] = {
                "translation": _keys(bn.translation_keys, False, times_only),
                "rotation": _keys(bn.rotation_keys, True, times_only),
                "scale": _keys(bn.scale_keys, False, times_only),
            }
        del bn
    del bl, bake
    return out


def _at(times: np.ndarray, key_times: np.ndarray, values: np.ndarray, rotation: bool) -> np.ndarray:
    """Baked keys at ``times``: ufbx bakes so that linear (for rotations spherical) interpolation between
    its keys is the curve; held past the ends."""
    if len(key_times) == 1:
        return np.repeat(values, len(times), axis=0)
    i, a = segments(key_times, times)
    if rotation:
        b = values[i + 1] * np.where(np.sum(values[i] * values[i + 1], axis=-1) < 0, -1.0, 1.0)[:, None]
        return quat.slerp(values[i], b, a)
    return values[i] + a[:, None] * (values[i + 1] - values[i])


def _distinct(times: np.ndarray, tolerance: float) -> np.ndarray:
    """Sorted ``times`` with any closer than ``tolerance`` to the one before dropped."""
    if len(times) == 0:
        return times
    return times[np.concatenate([[True], np.diff(times) > tolerance])]


def _near(times: np.ndarray, keys: np.ndarray, tolerance: float) -> np.ndarray:
    """(T,) whether each of ``times`` is within ``tolerance`` of one of the sorted ``keys``."""
    i = np.clip(np.searchsorted(keys, times), 1, len(keys) - 1)
    return np.minimum(np.abs(keys[i] - times), np.abs(keys[i - 1] - times)) <= tolerance


def _tree_keys(channels: dict) -> dict[int, dict[str, tuple[np.ndarray, None]]]:
    """joint -> channel -> (own key times, None) from the record tree's curves (as :func:`_baked` gives)."""
    out: dict[int, dict[str, tuple[np.ndarray, None]]] = {}
    for (j, c), nodes in channels.items():
        times = [comp[0] for ch in nodes for comp in ch.components if not isinstance(comp, float)]
        out.setdefault(j, {})[c] = (np.unique(np.concatenate(times)) if times else np.zeros(0), None)  # none: held
    return out


def _from_tree(channels: dict, j: int, times: np.ndarray, tolerance: float, data: SceneData):
    """Joint ``j``'s local (translation, rotation, scale) at ``times`` straight from its curves, where
    every curve has a key at every one of ``times`` (a baked export) in one layer; else None."""
    lcl = {}
    for c in CHANNELS:
        nodes = channels.get((j, c))
        if nodes is None:
            lcl[c] = np.broadcast_to(data.lcl[c][j], (len(times), 3))
            continue
        if len(nodes) != 1:
            return None
        values = np.empty((len(times), 3))
        for k, comp in enumerate(nodes[0].components):
            if isinstance(comp, float):
                values[:, k] = comp
                continue
            t, v = comp
            at = np.clip(np.searchsorted(t, times - tolerance), 0, len(t) - 1)
            if len(t) == 0 or np.abs(t[at] - times).max() > tolerance:
                return None
            values[:, k] = v[at]
        lcl[c] = values
    pivots = {k: v[j] for k, v in data.pivots.items()}
    t, q = local_transform(lcl["translation"], lcl["rotation"], lcl["scale"], data.order[j], data.pre[j], data.post[j], pivots)
    return t, q, lcl["scale"]


def _bake(ufbx, scene, stack, nodes, joints: list[int], data: SceneData, channels: dict | None) -> StackData | None:
    """The stack's joints at every frame and at their own key times (the union), and which of those
    are each joint's own keys. ``channels``: the stack's curves from the record tree (FBX 7.x),
    which give the key times, and the values of joints keyed at every frame, without a bake."""
    anim = stack.anim
    begin, end = float(stack.time_begin), float(stack.time_end)
    where = {nodes[n].typed_id: j for j, n in enumerate(joints)}
    if channels is not None:
        own_keys = _tree_keys(channels)
    else:
        own_keys = _baked(ufbx, scene, anim, where, True, resample_rate=data.fps, max_keyframe_segments=1)
    if not own_keys:
        return None
    span = 1e-9 + 1e-6 * max(1.0, abs(end))
    tolerance = SAME_TIME / data.fps
    grid = begin + np.arange(int(round((end - begin) * data.fps)) + 1) / data.fps
    all_keys = np.concatenate([grid] + [t for ch in own_keys.values() for t, _ in ch.values()])
    times = _distinct(np.sort(all_keys[(all_keys >= begin - span) & (all_keys <= end + span)]), tolerance)
    T, J = len(times), len(joints)
    rest_t, rest_r, rest_s = data.rest
    out = {
        "translation": np.broadcast_to(rest_t, (T, J, 3)).copy(),
        "rotation": np.broadcast_to(rest_r, (T, J, 4)).copy(),
        "scale": np.broadcast_to(rest_s, (T, J, 3)).copy(),
    }
    own = {c: np.zeros((T, J), dtype=bool) for c in CHANNELS}
    left = set(own_keys)
    if channels is not None:
        for j in sorted(own_keys):
            direct = _from_tree(channels, j, times, tolerance, data)
            if direct is not None:
                out["translation"][:, j], out["rotation"][:, j], out["scale"][:, j] = direct
                left.discard(j)
    sampled = _baked(ufbx, scene, anim, where, False, resample_rate=data.fps) if left else {}
    for j in left & set(sampled):
        for c, (t, v) in sampled[j].items():
            out[c][:, j] = _at(times, t, v, c == "rotation")
        t, _ = sampled[j]["rotation"]
        between = ~_near(times, t, tolerance) if len(t) > 1 else np.zeros(T, dtype=bool)
        if between.any():  # rotation curves blend Euler angles between keys, not quaternions: ask ufbx there
            node = nodes[joints[j]]
            exact = _transforms([ufbx.evaluate_transform(anim, node, float(x)) for x in times[between]])
            for c, values in zip(CHANNELS, exact):
                out[c][between, j] = values
            del node
    for j, keyed in own_keys.items():
        for c, (key_times, _) in keyed.items():
            own[c][:, j] = _near(times, key_times, tolerance) if len(key_times) > 1 else False
    for c in CHANNELS:
        never = ~own[c].any(axis=0)
        own[c][:, never] = True
    del anim
    stack_id = _object_id(stack) if data.version >= 7000 else -1
    return StackData(stack.name, stack_id, begin, end, times, out["translation"], out["rotation"], out["scale"], own)
