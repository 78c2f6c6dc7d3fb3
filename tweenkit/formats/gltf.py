"""glTF 2.0 reader and writer: .gltf (external .bin or data URIs) and .glb.

Reading: one skin (``skin=``, default 0) and its joints, sorted parents first (non-joint
nodes between joints are kept as joints of the clip; non-joint ancestors above the roots
are the placement, folded into the clip so it is in world space, Y-up centimetres).
Animations: all by default, one clip each; ``animation=`` (name or index) or ``first``
picks one. A clip's frames are the union of the key times of the channels that drive its
joints; each channel is evaluated at the others' times with its own sampler (LINEAR, STEP,
CUBICSPLINE), so every frame is a key (``clip.meta.keyed``). Sparse accessors and
normalised-integer rotations are read; zero or NaN rotations are an error.

Writing back into the document it came from: the JSON is kept object for object (meshes,
materials, textures, skins, other animations, extensions, extras, asset), buffers byte for
byte (Draco data included, never decoded); the completed clips' samples are appended to
buffer 0 and replace the joint channels of their animation, or come as ``NAME-tweened`` with
``keep_original``. Channels on other nodes and morph weights stay as they were. The JSON is
handled as plain data, because a pygltflib round trip rewrites objects it does not touch.

A clip from another format becomes a new document, built with pygltflib: a node per joint,
a skin, the animation, and bone geometry made with trimesh so any viewer shows it.
"""

from __future__ import annotations

import base64
import copy
import functools
import json
import os
import struct
import urllib.parse
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit.atomic import atomic_path
from tweenkit.core import quat
from tweenkit.core.clip import Clip
from tweenkit.core.meta import BvhLayout, ClipMeta, KeyMask
from tweenkit.core.timeline import segments
from tweenkit.errors import FormatError, InputWarning, UsageError
from tweenkit.formats.character import Character, carried
from tweenkit.formats.document import Document, pick_animations
from tweenkit.formats.gltf_character import read_character, write_character
from tweenkit.formats.transforms import Placement, clip_from_trs, interp_samples, place_roots, trs_from_clip

READ_OPTIONS = {"animation", "first", "skin"}
WRITE_OPTIONS = {"keep_original"}
DEFAULT_FPS = 30.0
CM = 100.0  # glTF lengths are metres; clips are centimetres
GLB_MAGIC, JSON_CHUNK, BIN_CHUNK = b"glTF", 0x4E4F534A, 0x004E4942
COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
NORMALISED_MAX = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
# What an animation sampler's accessors may hold (glTF 2.0, 5.13 "animation sampler"): times and
# translations float, rotations float or normalised signed and unsigned bytes and shorts.
SAMPLER_COMPONENTS = {"input": (5126,), "translation": (5126,), "scale": (5126,), "rotation": (5126, 5120, 5121, 5122, 5123)}
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
TRS = ("translation", "rotation", "scale")
BVH_EXTRAS_KEY = "tweenkit:bvh"  # animation extras: the BVH layout (and an accessor of its angles)


# --- container and accessors -----------------------------------------------------------


def _read_glb(raw: bytes, path: Path) -> tuple[dict, bytes | None]:
    if len(raw) < 12 or raw[:4] != GLB_MAGIC:
        raise FormatError("not a GLB file (no glTF header)", path)
    version, length = struct.unpack_from("<II", raw, 4)
    if version != 2:
        raise FormatError(f"GLB version {version} (only glTF 2.0 is read)", path)
    if length > len(raw):
        raise FormatError(f"truncated GLB: the header says {length} bytes, the file has {len(raw)}", path)
    chunks, at = [], 12
    while at < length:
        if at + 8 > length:
            raise FormatError("truncated GLB: a chunk header is cut off", path)
        size, kind = struct.unpack_from("<II", raw, at)
        if at + 8 + size > length:
            raise FormatError(f"truncated GLB: a chunk of {size} bytes runs past the end of the file", path)
        chunks.append((kind, raw[at + 8 : at + 8 + size]))
        at += 8 + size  # chunk lengths include their padding
    if not chunks or chunks[0][0] != JSON_CHUNK:
        raise FormatError("GLB without a JSON chunk", path)
    bin_chunk = next((data for kind, data in chunks[1:] if kind == BIN_CHUNK), None)
    return _parse_json(chunks[0][1], path), bin_chunk


def _parse_json(data: bytes, path: Path) -> dict:
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise FormatError(f"not valid glTF JSON ({e})", path) from None
    if not isinstance(doc, dict) or not str(doc.get("asset", {}).get("version", "")).startswith("2"):
        raise FormatError("not a glTF 2.0 document (asset.version is not 2.x)", path)
    return doc


def _load_buffers(doc: dict, bin_chunk: bytes | None, path: Path) -> list[bytes]:
    out = []
    for i, b in enumerate(doc.get("buffers", [])):
        uri = b.get("uri")
        if uri is None:
            if i != 0 or bin_chunk is None:
                raise FormatError(f"buffer {i} has no uri and there is no GLB binary chunk", path)
            data = bin_chunk
        elif uri.startswith("data:"):
            try:
                data = base64.b64decode(uri.split(",", 1)[1])
            except (IndexError, ValueError):
                raise FormatError(f"buffer {i}: malformed data URI", path) from None
        else:
            file = path.parent / urllib.parse.unquote(uri)
            try:
                data = file.read_bytes()
            except OSError:
                raise FormatError(f"buffer {i}: cannot read {uri}", path) from None
        if len(data) < b.get("byteLength", 0):
            raise FormatError(f"buffer {i} holds {len(data)} bytes but byteLength says {b['byteLength']}", path)
        out.append(data)
    return out


@dataclass
class GltfSource:
    """A parsed glTF: its JSON (as plain data), its buffers, and where it came from."""

    path: Path
    doc: dict
    buffers: list[bytes]
    skin: int = 0
    joints: list[int] = field(default_factory=list)  # node index of each clip joint
    placement: dict[int, Placement] = field(default_factory=dict)  # per root clip joint
    animations: list[int] = field(default_factory=list)  # animation index of each clip
    scales: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # per clip: its frame times, (T, J, 3) joint scales

    def accessor(self, index: int, types: tuple[str, ...] | None = None, use: str | None = None) -> np.ndarray:
        """Accessor ``index`` as float64 (count, width); sparse and normalised values applied.
        ``types`` are the accessor types its use allows (for an animation channel: VEC4 rotations);
        ``use``, a key of ``SAMPLER_COMPONENTS``: the component types it allows, integers normalised."""
        what = f"accessor {index}"
        try:
            acc = self.doc["accessors"][index]
            ctype, width = acc["componentType"], WIDTHS[acc["type"]]
            dtype = np.dtype(COMPONENTS[ctype])
        except (IndexError, KeyError, TypeError):
            raise FormatError(f"{what} is missing or malformed", self.path) from None
        if types is not None and acc["type"] not in types:
            raise FormatError(f"{what} is {acc['type']} where {' or '.join(types)} is needed", self.path)
        if use is not None and (ctype not in SAMPLER_COMPONENTS[use] or (ctype != 5126 and not acc.get("normalized"))):
            unnormalised = " (not normalized)" if ctype in SAMPLER_COMPONENTS[use] else ""
            allowed = ", ".join(map(str, SAMPLER_COMPONENTS[use]))
            raise FormatError(
                f"{what} ({use}) has componentType {ctype}{unnormalised}, which glTF does not allow there "
                f"(allowed: {allowed}; integers normalized)",
                self.path,
            )
        count = _count(acc, "count", None, what, self.path)
        if "bufferView" in acc:
            out = self._view_array(
                acc.get("bufferView"), _count(acc, "byteOffset", 0, what, self.path), dtype, count, width, what
            )
        else:
            out = np.zeros((count, width), dtype=dtype)
        sparse = acc.get("sparse")
        if sparse:
            n = _count(sparse, "count", None, f"{what} sparse", self.path)
            idx = self._view_array(
                sparse["indices"]["bufferView"],
                _count(sparse["indices"], "byteOffset", 0, what, self.path),
                np.dtype(COMPONENTS[sparse["indices"]["componentType"]]),
                n,
                1,
                f"{what} sparse indices",
            )[:, 0]
            vals = self._view_array(
                sparse["values"]["bufferView"],
                _count(sparse["values"], "byteOffset", 0, what, self.path),
                dtype,
                n,
                width,
                f"{what} sparse values",
            )
            if n and idx.max() >= count:
                raise FormatError(f"accessor {index}: a sparse index is past its {count} elements", self.path)
            out = out.copy()
            out[idx.astype(np.int64)] = vals
        values = out.astype(np.float64)
        if acc.get("normalized") and ctype in NORMALISED_MAX:
            values = np.maximum(values / NORMALISED_MAX[ctype], -1.0)
        return values

    def _view_array(self, view_index: int, offset: int, dtype: np.dtype, count: int, width: int, what: str) -> np.ndarray:
        try:
            view = self.doc["bufferViews"][view_index]
            buffer = self.buffers[view["buffer"]]
        except (IndexError, KeyError, TypeError):
            raise FormatError(f"{what}: buffer view {view_index} is missing", self.path) from None
        where = f"{what}: buffer view {view_index}"
        start, length = _count(view, "byteOffset", 0, where, self.path), _count(view, "byteLength", None, where, self.path)
        if start + length > len(buffer):
            raise FormatError(f"{what}: buffer view {view_index} points past the end of its buffer", self.path)
        element = dtype.itemsize * width
        stride = _count(view, "byteStride", 0, where, self.path) or element
        need = offset + (stride * (count - 1) + element if count else 0)
        if need > length:
            raise FormatError(f"{what} points past the end of its buffer view ({need} > {length} bytes)", self.path)
        base = np.frombuffer(buffer, dtype=np.uint8, count=length, offset=start)[offset:]
        if stride == element:
            return np.frombuffer(base[: count * element].tobytes(), dtype=dtype).reshape(count, width)
        rows = np.lib.stride_tricks.as_strided(base, shape=(count, element), strides=(stride, 1))
        return np.frombuffer(rows.tobytes(), dtype=dtype).reshape(count, width)


def _count(obj: dict, key: str, default: int | None, what: str, path: Path) -> int:
    """``obj[key]`` as a count or byte offset: a whole number >= 0 (``default`` when absent; None: required)."""
    value = obj.get(key, default) if isinstance(obj, dict) else None
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        shown = "missing" if value is None else f"{value!r}"
        raise FormatError(f"{what}: {key} is {shown}, not a whole number >= 0", path)
    return value


def _open(path: Path) -> GltfSource:
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror}", path) from None
    if raw[:4] == GLB_MAGIC:
        doc, bin_chunk = _read_glb(raw, path)
    else:
        doc, bin_chunk = _parse_json(raw, path), None
    return GltfSource(path, doc, _load_buffers(doc, bin_chunk, path))


# --- nodes and skeleton ----------------------------------------------------------------


def _node_numbers(doc: dict, index: int, key: str, length: int, default: list[float], path: Path) -> np.ndarray:
    """Node ``index``'s ``key`` array (translation, rotation, scale, matrix): ``length`` finite numbers."""
    value = doc["nodes"][index].get(key, default)
    if (
        not isinstance(value, list)
        or len(value) != length
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        raise FormatError(f"node {index}: '{key}' is not a list of {length} numbers", path)
    out = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise FormatError(f"node {index}: '{key}' holds a number that is not finite", path)
    return out


def _node_trs(doc: dict, index: int, path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Node ``index``'s rest translation (3,), rotation (4,) w first, scale (3,)."""
    if "matrix" in doc["nodes"][index]:
        m = _node_numbers(doc, index, "matrix", 16, [], path).reshape(4, 4).T
        scale = np.linalg.norm(m[:3, :3], axis=0)
        if np.linalg.det(m[:3, :3]) < 0:
            scale[0] = -scale[0]
        return m[:3, 3].copy(), quat.from_matrix(m[:3, :3] / np.where(scale == 0, 1.0, scale)), scale
    x, y, z, w = _node_numbers(doc, index, "rotation", 4, [0.0, 0.0, 0.0, 1.0], path)
    if x * x + y * y + z * z + w * w < 1e-12:
        raise FormatError(f"node {index}: 'rotation' is zero", path)
    return (
        _node_numbers(doc, index, "translation", 3, [0.0, 0.0, 0.0], path),
        quat.normalize(np.array([w, x, y, z])),
        _node_numbers(doc, index, "scale", 3, [1.0, 1.0, 1.0], path),
    )


def _node_matrix(doc: dict, index: int, path: Path) -> np.ndarray:
    t, r, s = _node_trs(doc, index, path)
    m = np.eye(4)
    m[:3, :3] = quat.to_matrix(r) * s
    m[:3, 3] = t
    return m


def _parents_of(doc: dict) -> dict[int, int]:
    return {c: i for i, n in enumerate(doc.get("nodes", [])) for c in n.get("children", [])}


def _check_hierarchy(doc: dict, skin: dict, path: Path) -> None:
    """Children and skin joints are node indices, a node has one parent, and the hierarchy has no cycle."""
    nodes = doc.get("nodes", [])
    if not isinstance(nodes, list) or not all(isinstance(n, dict) for n in nodes):
        raise FormatError("'nodes' is not a list of objects", path)
    parent: dict[int, int] = {}
    for i, n in enumerate(nodes):
        children = n.get("children", [])
        if not isinstance(children, list):
            raise FormatError(f"node {i}: 'children' is not a list", path)
        for c in children:
            if not isinstance(c, int) or isinstance(c, bool) or not 0 <= c < len(nodes):
                raise FormatError(f"node {i}: child {c!r} is not a node index (the file has {len(nodes)} nodes)", path)
            if c in parent:
                raise FormatError(f"node {c} has two parents (nodes {parent[c]} and {i})", path)
            parent[c] = i
    for start in parent:
        seen, n = set(), start
        while n in parent:
            if n in seen:
                raise FormatError(f"node {start}: the node hierarchy has a cycle", path)
            seen.add(n)
            n = parent[n]
    joints = skin.get("joints", [])
    bad = (
        [j for j in joints if not isinstance(j, int) or isinstance(j, bool) or not 0 <= j < len(nodes)]
        if isinstance(joints, list)
        else [joints]
    )
    if bad:
        raise FormatError(f"skin joint {bad[0]!r} is not a node index (the file has {len(nodes)} nodes)", path)


def _skeleton_nodes(doc: dict, skin: dict, path: Path) -> tuple[list[int], list[int]]:
    """Clip joints (node indices, parents first) and their parent positions in that list (-1 for roots)."""
    parent_of = _parents_of(doc)
    joints = set(skin.get("joints", []))
    if not joints:
        raise FormatError("the skin has no joints", path)
    members = set(joints)
    for j in joints:  # non-joint nodes between two joints belong to the skeleton too
        chain, p = [], parent_of.get(j)
        while p is not None and p not in joints:
            chain.append(p)
            p = parent_of.get(p)
        if p is not None:
            members.update(chain)
    roots = [n for n in skin["joints"] if parent_of.get(n) not in members]
    order: list[int] = []
    stack = list(reversed(dict.fromkeys(roots)))
    nodes = doc["nodes"]
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed([c for c in nodes[n].get("children", []) if c in members]))
    position = {n: i for i, n in enumerate(order)}
    return order, [position.get(parent_of.get(n), -1) for n in order]


def _world_matrix(doc: dict, node: int | None, path: Path) -> np.ndarray:
    """World matrix of ``node`` from the nodes' rest TRS (identity for None)."""
    parent_of, m = _parents_of(doc), np.eye(4)
    while node is not None:
        m = _node_matrix(doc, node, path) @ m
        node = parent_of.get(node)
    return m


def _unique_names(doc: dict, order: list[int]) -> list[str]:
    """Node names; an unnamed node is ``node{index}``, a repeated name gets ``_node{index}``: stable either way."""
    names = [doc["nodes"][n].get("name") or f"node{n}" for n in order]
    return [f"{n}_node{node}" if names.count(n) > 1 else n for n, node in zip(names, order)]


# --- animation sampling ----------------------------------------------------------------


def _sample(times_in: np.ndarray, values: np.ndarray, interpolation: str, times: np.ndarray, rotation: bool) -> np.ndarray:
    """A sampler evaluated at ``times`` (held before the first and after the last key)."""
    K = len(times_in)
    if interpolation == "CUBICSPLINE":
        values = values.reshape(K, 3, -1)
        tangent_in, points, tangent_out = values[:, 0], values[:, 1], values[:, 2]
    else:
        points = values
    if K == 1:
        return np.repeat(points[:1], len(times), axis=0)
    i, s = segments(times_in, times)
    dt = times_in[i + 1] - times_in[i]
    if interpolation == "STEP":
        out = points[np.where(times >= times_in[-1], K - 1, i)]
    elif interpolation == "CUBICSPLINE":
        s2, s3 = s * s, s * s * s
        h = [2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * dt, -2 * s3 + 3 * s2, (s3 - s2) * dt]
        out = (
            h[0][:, None] * points[i]
            + h[1][:, None] * tangent_out[i]
            + h[2][:, None] * points[i + 1]
            + h[3][:, None] * tangent_in[i + 1]
        )
    elif rotation:
        out = quat.slerp(points[i], points[i + 1], s)
    else:
        out = points[i] + s[:, None] * (points[i + 1] - points[i])
    exact = np.searchsorted(times_in, times)
    hit = (exact < K) & (times_in[np.minimum(exact, K - 1)] == times)
    out[hit] = points[exact[hit]]  # keys as stored, bit for bit
    return out


def _clip_for_animation(
    src: GltfSource, a_index: int, names: list[str], parents: np.ndarray, rest: tuple
) -> tuple[Clip, np.ndarray]:
    doc, path = src.doc, src.path
    anim = doc["animations"][a_index]
    node_to_joint = {n: j for j, n in enumerate(src.joints)}
    channels = []
    nodes = len(doc.get("nodes", []))
    for k, c in enumerate(anim.get("channels", [])):
        target = c.get("target", {})
        node = target.get("node")
        if node is not None and not (isinstance(node, int) and 0 <= node < nodes):
            raise FormatError(
                f"animation {a_index}: channel {k} targets node {node!r}, which the file does not have ({nodes} nodes)", path
            )
        if node in node_to_joint and target.get("path") in TRS:
            try:
                sampler = anim["samplers"][c["sampler"]]
            except (IndexError, KeyError):
                raise FormatError(f"animation {a_index}: channel with a missing sampler", path) from None
            channels.append((node_to_joint[target["node"]], target["path"], sampler))
    if not channels:
        return None, None
    inputs = {}
    for _, _, sampler in channels:
        if sampler["input"] not in inputs:
            t = src.accessor(sampler["input"], ("SCALAR",), "input")[:, 0]
            if len(t) == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
                raise FormatError(f"animation {a_index}: key times of accessor {sampler['input']} are not increasing", path)
            inputs[sampler["input"]] = t
    times = np.unique(np.concatenate(list(inputs.values())))
    T, J = len(times), len(names)
    rest_t, rest_r, rest_s = rest
    trans = np.broadcast_to(rest_t, (T, J, 3)).copy()
    rots = np.broadcast_to(rest_r, (T, J, 4)).copy()
    scales = np.broadcast_to(rest_s, (T, J, 3)).copy()
    own = {"rotation": np.zeros((T, J), dtype=bool), "translation": np.zeros((T, J), dtype=bool)}  # own key times
    for j, target, sampler in channels:
        if target in own:
            own[target][np.isin(times, inputs[sampler["input"]]), j] = True
    for mask in own.values():
        mask[:, ~mask.any(axis=0)] = True
    for j, target, sampler in channels:
        interp = sampler.get("interpolation", "LINEAR")
        if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
            raise FormatError(f"animation {a_index}: unknown interpolation {interp!r}", path)
        values = src.accessor(sampler["output"], ("VEC4",) if target == "rotation" else ("VEC3",), target)
        t_in = inputs[sampler["input"]]
        expected = len(t_in) * (3 if interp == "CUBICSPLINE" else 1)
        if len(values) != expected:
            raise FormatError(f"animation {a_index}: sampler output has {len(values)} values for {len(t_in)} key times", path)
        if target == "rotation":
            values = values[:, [3, 0, 1, 2]]
            norms = np.linalg.norm(values if interp != "CUBICSPLINE" else values.reshape(len(t_in), 3, 4)[:, 1], axis=-1)
            if not np.all(np.isfinite(norms)) or np.any(norms < 1e-6):
                raise FormatError(f"animation {a_index}: a rotation of node {src.joints[j]} is zero or not a number", path)
            if interp != "CUBICSPLINE":
                values = values / norms[:, None]
            out = quat.normalize(_sample(t_in, values, interp, times, True))
            rots[:, j] = out
        elif target == "translation":
            trans[:, j] = _sample(t_in, values, interp, times, False)
        else:
            scales[:, j] = _sample(t_in, values, interp, times, False)
    skeleton, rot_c, pos_c, translated = clip_from_trs(
        names, parents, rots, trans, scales, rest, lambda r, p: _placed(src, r, p, parents)
    )
    name = anim.get("name") or f"animation{a_index}"
    carried = (anim.get("extras") or {}).get(BVH_EXTRAS_KEY)
    bvh = None
    if isinstance(carried, dict):
        angles = src.accessor(carried["angles"]) if isinstance(carried.get("angles"), int) else None
        bvh = BvhLayout.from_json(
            carried.get("layout"), J, angles.reshape(T, J, 3) if angles is not None and angles.shape == (T * J, 3) else None
        )
    meta = ClipMeta(name=name, keyed=True, default_fps=DEFAULT_FPS, key_mask=KeyMask(**own), bvh=bvh, up="Y")
    step = np.diff(times)
    fps = 1.0 / float(np.median(step)) if T > 1 else DEFAULT_FPS
    return Clip(skeleton, rot_c, pos_c, fps=fps, translated=translated, meta=meta, times=times), scales


def _placed(src: GltfSource, rot: np.ndarray, pos: np.ndarray, parents: np.ndarray, undo: bool = False):
    """Fold each root's placement into the clip (world space, cm), or with ``undo`` take it out."""
    return place_roots(src.placement, rot, pos, parents, CM, undo)


def load_gltf(path: Path, animation: str | None = None, first: bool = False, skin: int | None = None) -> Document:
    """Read the animations of one skin of a glTF/GLB file, one clip per animation."""
    src = _open(path)
    doc = src.doc
    skins = doc.get("skins", [])
    if not skins:
        raise FormatError("no skin in this file (no skeleton to animate)", path)
    src.skin = skin or 0
    if not 0 <= src.skin < len(skins):
        raise UsageError(f"no skin {src.skin} (the file has {len(skins)})", path)
    chosen = pick_animations([a.get("name") for a in doc.get("animations", [])], animation, first, path)
    _check_hierarchy(doc, skins[src.skin], path)
    order, parents = _skeleton_nodes(doc, skins[src.skin], path)
    src.joints = order
    parents_a = np.array(parents, dtype=np.int64)
    parent_of = _parents_of(doc)
    for j in np.nonzero(parents_a < 0)[0]:
        src.placement[int(j)] = Placement.from_matrix(_world_matrix(doc, parent_of.get(order[j]), path))
    rest = [np.stack(x) for x in zip(*(_node_trs(doc, n, path) for n in order))]
    names = _unique_names(doc, order)
    clips = []
    for a in chosen:
        clip, scales = _clip_for_animation(src, a, names, parents_a, tuple(rest))
        if clip is None:
            if animation is not None or len(chosen) == 1:
                raise FormatError(f"animation {a} does not move the joints of skin {src.skin}", path)
            continue
        clips.append(clip)
        src.animations.append(a)
        src.scales.append((clip.frame_times, scales))
    if not clips:
        raise FormatError(f"no animation moves the joints of skin {src.skin}", path)
    info = {"skin": src.skin, "skins": len(skins), "animations": [c.meta.name for c in clips]}
    character = functools.partial(read_character, src, clips[0].skeleton, _world_matrix)
    return Document(path, "gltf", clips, src, info, character)


# --- writing back into the source document ------------------------------------------------


class _Blob:
    """Binary data appended after buffer 0's bytes, with a buffer view and an accessor for each array.

    ``doc`` is a glTF document as plain data; its ``bufferViews`` and ``accessors`` grow."""

    def __init__(self, doc: dict, base: bytes):
        self.doc, self.data = doc, bytearray(base)

    def accessor(self, values: np.ndarray, kind: str, ctype: int = 5126, target: int | None = None, bounds: bool = False) -> int:
        """Store ``values`` (count, width) as components of ``ctype``; returns the accessor index."""
        values = np.ascontiguousarray(values, dtype=COMPONENTS[ctype])
        self.data.extend(b"\0" * (-len(self.data) % 4))
        views = self.doc.setdefault("bufferViews", [])
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": values.nbytes}
        if target is not None:
            view["target"] = target
        views.append(view)
        self.data.extend(values.tobytes())
        acc = {"bufferView": len(views) - 1, "componentType": ctype, "count": int(values.shape[0]), "type": kind}
        if bounds:
            flat = values.reshape(values.shape[0], -1).astype(np.float64)
            acc["min"], acc["max"] = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        accessors = self.doc.setdefault("accessors", [])
        accessors.append(acc)
        return len(accessors) - 1

    def view(self, data: bytes) -> int:
        """Store raw bytes (an image file) as a buffer view of their own; returns its index."""
        self.data.extend(b"\0" * (-len(self.data) % 4))
        views = self.doc.setdefault("bufferViews", [])
        views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": len(data)})
        self.data.extend(data)
        return len(views) - 1

    def padded(self) -> bytes:
        return bytes(self.data + b"\0" * (-len(self.data) % 4))


def _joint_channels(
    src: GltfSource, clip: Clip, scales: np.ndarray, blob: _Blob, animated: set[tuple[int, str]]
) -> tuple[list, list]:
    """Samplers and channels (sampler indices from 0) for the clip's joints."""
    rot, pos = trs_from_clip(clip, scales, lambda r, p: _placed(src, r, p, clip.skeleton.parents, undo=True))
    times = blob.accessor(clip.frame_times[:, None], "SCALAR", bounds=True)
    samplers, channels = [], []
    for j, node in enumerate(src.joints):
        for target in TRS:
            if (node, target) not in animated:
                continue
            values = {"translation": pos[:, j], "rotation": rot[:, j][:, [1, 2, 3, 0]], "scale": scales[:, j]}[target]
            samplers.append(
                {
                    "input": times,
                    "output": blob.accessor(values, "VEC4" if target == "rotation" else "VEC3"),
                    "interpolation": "LINEAR",
                }
            )
            channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": target}})
    return samplers, channels


def _moved(src: GltfSource, clip: Clip, scales: np.ndarray, anim: dict) -> set[tuple[int, str]]:
    """(node, path) pairs to animate: those the source animated, and any joint the result moves off its rest."""
    pairs = {(c["target"].get("node"), c["target"]["path"]) for c in anim.get("channels", []) if c["target"]["path"] in TRS}
    rest_rot = clip.skeleton.rest_rotations
    for j, node in enumerate(src.joints):
        if np.degrees(quat.angle(clip.rotations[:, j], rest_rot[j])).max() > 1e-4:
            pairs.add((node, "rotation"))
        if np.abs(clip.positions[:, j] - clip.skeleton.offsets[j]).max() > 1e-4:
            pairs.add((node, "translation"))
    return pairs


def _rewrite(doc_in: Document, tmp: Path, final: Path, keep_original: bool) -> None:
    src: GltfSource = doc_in.source
    doc = copy.deepcopy(src.doc)
    if not doc.get("buffers"):
        doc["buffers"] = [{"byteLength": 0}]
        base = b""
    else:
        base = src.buffers[0][: doc["buffers"][0]["byteLength"]]
    blob = _Blob(doc, base)
    for clip, a_index, (source_times, source_scales) in zip(doc_in.clips, src.animations, src.scales):
        anim = doc["animations"][a_index]
        scales = interp_samples(source_times, source_scales, clip.frame_times)
        samplers, channels = _joint_channels(src, clip, scales, blob, _moved(src, clip, scales, anim))
        joint_nodes = set(src.joints)
        kept = [
            c for c in anim.get("channels", []) if not (c["target"].get("node") in joint_nodes and c["target"]["path"] in TRS)
        ]
        new = {k: v for k, v in anim.items() if k not in ("channels", "samplers")}
        old_samplers = anim.get("samplers", [])
        remap: dict[int, int] = {}
        for c in kept:  # the channels left alone keep their samplers (and accessors) as they were
            if c["sampler"] not in remap:
                remap[c["sampler"]] = len(samplers)
                samplers.append(old_samplers[c["sampler"]])
        new["channels"] = channels + [{**c, "sampler": remap[c["sampler"]]} for c in kept]
        new["samplers"] = samplers
        if keep_original:
            new["name"] = f"{clip.meta.name}-tweened"
            doc["animations"].append(new)
        else:
            doc["animations"][a_index] = new
    data = blob.padded()
    doc["buffers"][0]["byteLength"] = len(data)
    _store(doc, data, src, tmp, final)


def _store(doc: dict, buffer0: bytes, src: GltfSource | None, tmp: Path, final: Path) -> None:
    """Write ``doc`` with ``buffer0`` as GLB or .gltf (by ``final``'s extension); other buffers keep their uris."""
    buffer = doc["buffers"][0]
    if src is not None:
        for b in doc["buffers"][1:]:  # external files stay where they are, from the output's folder
            uri = b.get("uri", "")
            if uri and not uri.startswith("data:") and "://" not in uri:
                b["uri"] = urllib.parse.quote(os.path.relpath(src.path.parent / urllib.parse.unquote(uri), final.parent))
    if final.suffix.lower() == ".glb":
        buffer.pop("uri", None)
        _write_glb(doc, buffer0, tmp)
        return
    embedded = src is not None and str(src.doc.get("buffers", [{}])[0].get("uri", "")).startswith("data:")
    if embedded:
        buffer["uri"] = "data:application/octet-stream;base64," + base64.b64encode(buffer0).decode("ascii")
    else:
        bin_name = final.stem + ".bin"
        buffer["uri"] = urllib.parse.quote(bin_name)
        with atomic_path(final.parent / bin_name) as bin_tmp:
            bin_tmp.write_bytes(buffer0)
    tmp.write_text(json.dumps(doc, indent=1))


def _write_glb(doc: dict, binary: bytes, path: Path) -> None:
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    binary = binary + b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + (8 + len(binary) if binary else 0)
    with open(path, "wb") as f:
        f.write(GLB_MAGIC + struct.pack("<II", 2, total))
        f.write(struct.pack("<II", len(js), JSON_CHUNK) + js)
        if binary:
            f.write(struct.pack("<II", len(binary), BIN_CHUNK) + binary)


# --- a new document from a clip of another format ----------------------------------------


def _bone_mesh(clip: Clip) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bone geometry at the rest pose (metres): a thin box from each joint to each child, bound to the joint.

    Returns positions (V, 3), normals (V, 3), joint index per vertex (V,), triangle indices (F, 3)."""
    import trimesh

    g_rot, g_pos = clip.skeleton.rest_pose().global_transforms()
    g_pos = g_pos[0] / CM
    size = max(float(np.ptp(g_pos, axis=0).max()), 1e-3)
    parts, owners = [], []
    for j, p in enumerate(clip.skeleton.parents):
        if p < 0:
            continue
        a, b = g_pos[p], g_pos[j]
        length = float(np.linalg.norm(b - a))
        if length < 1e-6:
            continue
        box = trimesh.creation.box(extents=[size * 0.02, size * 0.02, length])
        box.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], (b - a) / length))
        box.apply_translation((a + b) / 2)
        parts.append(box)
        owners.append(np.full(len(box.vertices), p))
    if not parts:
        box = trimesh.creation.box(extents=[size * 0.05] * 3)
        box.apply_translation(g_pos[0])
        parts, owners = [box], [np.zeros(len(box.vertices), dtype=np.int64)]
    mesh = trimesh.util.concatenate(parts)
    return np.asarray(mesh.vertices), np.asarray(mesh.vertex_normals), np.concatenate(owners), np.asarray(mesh.faces)


def _rest_inverse_binds(g_rot: np.ndarray, g_pos: np.ndarray) -> np.ndarray:
    """(J, 16) column-major inverse bind matrices (metres) of the rest pose's joint world transforms."""
    world = np.zeros((len(g_rot), 4, 4))
    world[:, :3, :3] = quat.to_matrix(g_rot)
    world[:, :3, 3] = g_pos / CM
    world[:, 3, 3] = 1.0
    return np.linalg.inv(world).transpose(0, 2, 1).reshape(len(g_rot), 16).astype(np.float32)


def _bone_primitive(clip: Clip, blob: _Blob):
    """The bone boxes (:func:`_bone_mesh`) as a one-primitive mesh skinned rigidly to their joints."""
    import pygltflib as gl

    add = blob.accessor
    positions, normals, owners, faces = _bone_mesh(clip)
    joints4 = np.zeros((len(owners), 4), dtype=np.uint16)
    joints4[:, 0] = owners
    weights4 = np.zeros((len(owners), 4), dtype=np.float32)
    weights4[:, 0] = 1.0
    attrs = gl.Attributes(
        POSITION=add(positions.astype(np.float32), gl.VEC3, target=gl.ARRAY_BUFFER, bounds=True),
        NORMAL=add(normals.astype(np.float32), gl.VEC3, target=gl.ARRAY_BUFFER),
        JOINTS_0=add(joints4, gl.VEC4, gl.UNSIGNED_SHORT, target=gl.ARRAY_BUFFER),
        WEIGHTS_0=add(weights4, gl.VEC4, target=gl.ARRAY_BUFFER),
    )
    indices = add(faces.astype(np.uint32).reshape(-1, 1), gl.SCALAR, gl.UNSIGNED_INT, target=gl.ELEMENT_ARRAY_BUFFER)
    return gl.Mesh(name="bones", primitives=[gl.Primitive(attributes=attrs, indices=indices)])


def _create(clip: Clip, tmp: Path, final: Path, name: str, character: Character | None = None) -> None:
    """A new document: a node per joint, a skin, the animation, and the ``character``'s skinned
    meshes and materials where there is one (else simple bone geometry so any viewer shows it)."""
    import pygltflib as gl

    sk = clip.skeleton
    J = sk.num_joints
    rest = sk.rest_pose()
    g_rot, g_pos = rest.global_transforms()
    doc = gl.GLTF2(asset=gl.Asset(version="2.0", generator="tweenkit"))
    blob = _Blob({}, b"")
    add = blob.accessor

    nodes = []
    for j in range(J):
        w, x, y, z = (float(v) for v in sk.rest_rotations[j])
        nodes.append(
            gl.Node(
                name=sk.names[j],
                translation=(sk.offsets[j] / CM).tolist(),
                rotation=[x, y, z, w],
                children=sk.children(j) or None,
            )
        )
    notes: list[str] = []
    parts = write_character(blob, character, notes) if character is not None and character.meshes else None
    if parts is None:
        doc.meshes = [_bone_primitive(clip, blob)]
        inverse_bind = add(_rest_inverse_binds(g_rot[0], g_pos[0]), gl.MAT4)
    else:
        inverse_bind = parts.pop("inverseBindMatrices")
    doc.skins = [gl.Skin(name=sk.names[0], joints=list(range(J)), inverseBindMatrices=inverse_bind, skeleton=0)]
    mesh_count = len(parts["meshes"]) if parts else 1
    static = parts.pop("static") if parts else [False]
    for i in range(mesh_count):
        nodes.append(gl.Node(name=parts["meshes"][i]["name"] if parts else "bones", mesh=i, skin=None if static[i] else 0))
    doc.nodes = nodes
    roots = [j for j in range(J) if sk.parents[j] < 0]
    doc.scenes = [gl.Scene(nodes=roots + list(range(J, J + mesh_count)))]
    doc.scene = 0
    times = clip.frame_times - clip.frame_times[0]
    t_acc = add(times.astype(np.float32).reshape(-1, 1), gl.SCALAR, bounds=True)
    samplers, channels = [], []
    for j in range(J):
        outputs = [("rotation", clip.rotations[:, j][:, [1, 2, 3, 0]], gl.VEC4)]
        if clip.translated[j]:
            outputs.append(("translation", clip.positions[:, j] / CM, gl.VEC3))
        for target, values, kind in outputs:
            samplers.append(gl.AnimationSampler(input=t_acc, output=add(values.astype(np.float32), kind), interpolation="LINEAR"))
            channels.append(gl.AnimationChannel(sampler=len(samplers) - 1, target=gl.AnimationChannelTarget(node=j, path=target)))
    extras = {}
    if clip.meta.bvh:
        entry: dict[str, Any] = {"layout": clip.meta.bvh.to_json()}
        euler = clip.meta.bvh.reference(clip.num_frames, J)
        if euler is not None:
            entry["angles"] = add(np.asarray(euler).reshape(-1, 3).astype(np.float32), gl.VEC3)
        extras[BVH_EXTRAS_KEY] = entry
    doc.animations = [gl.Animation(name=name, samplers=samplers, channels=channels, extras=extras)]
    data = blob.padded()
    doc.buffers = [gl.Buffer(byteLength=len(data))]
    plain = {**json.loads(doc.to_json()), "bufferViews": blob.doc["bufferViews"], "accessors": blob.doc["accessors"]}
    if parts:
        plain.update(parts)
    for note in notes:
        warnings.warn(f"{final.name}: {note}", InputWarning, stacklevel=2)
    _store(plain, data, None, tmp, final)


def save_gltf(doc: Document, path: Path, final: Path, keep_original: bool = False) -> None:
    """Registry writer: back into the source document when it came from glTF, else a new one."""
    if doc.format == "gltf":
        _rewrite(doc, path, final, keep_original)
    elif keep_original:
        raise UsageError("--keep-original needs a glTF input to keep", final)
    else:
        clip = doc.single(final)  # the animation is named after the clip, else the file it came from (a BVH's stem)
        character = carried(doc, final)
        _create(clip, path, final, clip.meta.name or (Path(doc.path).stem if doc.path else final.stem), character)


def write_character_glb(clip: Clip, character: Character, path: Path) -> None:
    """A GLB of ``clip``'s skeleton and animation with ``character``'s meshes (for a viewer)."""
    _create(clip, path, path, clip.meta.name or "clip", character)


def companions(path: Path) -> list[Path]:
    """The files writing ``path`` may put beside it: a .gltf's .bin buffer (written unless the source's buffers were inline)."""
    return [path.with_suffix(".bin")] if path.suffix.lower() == ".gltf" else []


def skinned_mesh(doc: Document) -> tuple[bytes, list[int]] | None:
    """The file's bytes and the glTF node of each clip joint, where a viewer can draw the document's
    skinned mesh from the file alone: a .glb, or a .gltf with its buffers inline; else None."""
    if not doc.source.doc.get("meshes"):
        return None
    raw = doc.path.read_bytes()
    inline = all(str(b.get("uri", "data:")).startswith("data:") for b in doc.source.doc.get("buffers", []))
    return (raw, [int(n) for n in doc.source.joints]) if raw[:4] == GLB_MAGIC or inline else None


readers = {"gltf": load_gltf, "glb": load_gltf}
writers = {"gltf": save_gltf, "glb": save_gltf}
