"""The skinned meshes and materials of a glTF skin, as a format-neutral :class:`Character`.

Every triangle primitive of a mesh node skinned by the clip's skin is read (positions, normals,
the first UV set, every JOINTS_n/WEIGHTS_n pair), with its metallic-roughness material and the
images of its textures. Points are the glTF's, in centimetres (a skinned mesh's own node
transform does not apply, by the spec); each joint's bind matrix is chosen so that skinning with
the clip's joints (rigid, cm) gives the glTF's own skinning, joint scales included.
"""

from __future__ import annotations

import base64
import urllib.parse

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Skeleton
from tweenkit.formats.character import Character, Material, SkinnedMesh, Texture

CM = 100.0
MIMES = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp"}


def read_character(src, skeleton: Skeleton, world_matrix) -> Character | None:
    """``src``: a :class:`tweenkit.formats.gltf.GltfSource` read for one skin; ``world_matrix(doc,
    node)``: a node's world matrix at rest. None when no mesh is bound to the skin."""
    doc = src.doc
    skin = doc["skins"][src.skin]
    clip_joint = {node: j for j, node in enumerate(src.joints)}
    skin_to_clip = np.array([clip_joint.get(n, 0) for n in skin["joints"]], dtype=np.int64)
    ibm = np.tile(np.eye(4), (len(skin["joints"]), 1, 1))
    if "inverseBindMatrices" in skin:
        ibm = src.accessor(skin["inverseBindMatrices"], ("MAT4",)).reshape(-1, 4, 4).transpose(0, 2, 1)
    bind = _bind(src, skeleton, skin, ibm, clip_joint, world_matrix)
    meshes, dropped, used = [], [], {}
    for node in doc.get("nodes", []):
        if node.get("skin") != src.skin or "mesh" not in node:
            if "mesh" in node and node.get("skin") is None:
                dropped.append(f"mesh {node.get('name') or node['mesh']} (not skinned)")
            continue
        mesh = doc["meshes"][node["mesh"]]
        for k, prim in enumerate(mesh.get("primitives", [])):
            name = (
                f"{mesh.get('name') or node.get('name') or 'mesh'}_{k}"
                if len(mesh["primitives"]) > 1
                else mesh.get("name") or node.get("name") or "mesh"
            )
            why = _unsupported(prim)
            if why:
                dropped.append(f"mesh {name} ({why})")
                continue
            if prim.get("targets"):
                dropped.append(f"morph targets of {name}")
            meshes.append(_primitive(src, prim, name, skin_to_clip, used))
    if not meshes:
        return None
    materials = [_material(src, i, m) for i, m in enumerate(doc.get("materials", []))]
    for m in meshes:  # material indices into the list of those used
        m.material = used.get(m.material) if m.material is not None else None
    kept = [materials[i] for i in sorted(used, key=used.get)]
    return Character(meshes, bind, kept, dropped)


def _bind(src, skeleton: Skeleton, skin: dict, ibm: np.ndarray, clip_joint: dict, world_matrix) -> np.ndarray:
    """(J, 4, 4) bind matrices in the clip's space: B_j with G_j B_j^-1 = 100 W_j IBM_j / 100, from the
    rest pose's clip transform G_j and glTF world matrix W_j (scales folded in)."""
    g_rot, g_pos = skeleton.rest_pose().global_transforms()
    rest = np.tile(np.eye(4), (skeleton.num_joints, 1, 1))
    rest[:, :3, :3] = quat.to_matrix(g_rot[0])
    rest[:, :3, 3] = g_pos[0]
    bind = rest.copy()
    to_cm, from_cm = np.diag([CM, CM, CM, 1.0]), np.diag([1 / CM, 1 / CM, 1 / CM, 1.0])
    for i, node in enumerate(skin["joints"]):
        j = clip_joint.get(node)
        if j is None:
            continue
        skinning = to_cm @ world_matrix(src.doc, node, src.path) @ ibm[i] @ from_cm
        bind[j] = np.linalg.inv(np.linalg.inv(rest[j]) @ skinning)
    return bind


def _unsupported(prim: dict) -> str | None:
    if prim.get("mode", 4) != 4:
        return "not triangles"
    if "KHR_draco_mesh_compression" in prim.get("extensions", {}):
        return "Draco-compressed, which tweenkit does not decode"
    attrs = prim.get("attributes", {})
    if "POSITION" not in attrs or "JOINTS_0" not in attrs or "WEIGHTS_0" not in attrs:
        return "no positions or no skin weights"
    return None


def _primitive(src, prim: dict, name: str, skin_to_clip: np.ndarray, used: dict) -> SkinnedMesh:
    attrs = prim["attributes"]
    points = src.accessor(attrs["POSITION"], ("VEC3",)) * CM
    n = len(points)
    faces = src.accessor(prim["indices"], ("SCALAR",))[:, 0].astype(np.int64) if "indices" in prim else np.arange(n)
    joints, weights = [], []
    for s in range(8):
        if f"JOINTS_{s}" not in attrs or f"WEIGHTS_{s}" not in attrs:
            break
        joints.append(src.accessor(attrs[f"JOINTS_{s}"], ("VEC4",)).astype(np.int64))
        weights.append(src.accessor(attrs[f"WEIGHTS_{s}"], ("VEC4",)))
    j, w = np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)
    j = skin_to_clip[np.clip(j, 0, len(skin_to_clip) - 1)]
    total = w.sum(axis=1, keepdims=True)
    w = np.where(total > 0, w / np.where(total > 0, total, 1.0), np.eye(1, w.shape[1]))
    normals = src.accessor(attrs["NORMAL"], ("VEC3",)) if "NORMAL" in attrs else None
    uvs = src.accessor(attrs["TEXCOORD_0"], ("VEC2",)) if "TEXCOORD_0" in attrs else None
    material = prim.get("material")
    if material is not None:
        used.setdefault(material, len(used))
    return SkinnedMesh(name, points, faces.reshape(-1, 3), j, w, normals, uvs, material)


def _material(src, index: int, m: dict) -> Material:
    pbr = m.get("pbrMetallicRoughness", {})
    textures = {}
    for slot, ref in (
        ("base_color", pbr.get("baseColorTexture")),
        ("metallic_roughness", pbr.get("metallicRoughnessTexture")),
        ("normal", m.get("normalTexture")),
        ("emissive", m.get("emissiveTexture")),
    ):
        texture = _texture(src, ref) if ref else None
        if texture is not None:
            textures[slot] = texture
    return Material(
        name=m.get("name") or f"material{index}",
        base_color=tuple(float(v) for v in pbr.get("baseColorFactor", (1, 1, 1, 1))),
        metallic=float(pbr.get("metallicFactor", 1.0)),
        roughness=float(pbr.get("roughnessFactor", 1.0)),
        emissive=tuple(float(v) for v in m.get("emissiveFactor", (0, 0, 0))),
        alpha_mode=m.get("alphaMode", "OPAQUE"),
        alpha_cutoff=float(m.get("alphaCutoff", 0.5)),
        textures=textures,
    )


def _texture(src, ref: dict) -> Texture | None:
    doc = src.doc
    try:
        image_index = doc["textures"][ref["index"]]["source"]
        image = doc["images"][image_index]
    except (KeyError, IndexError, TypeError):
        return None
    name = image.get("name") or f"image{image_index}"
    if "bufferView" in image:
        view = doc["bufferViews"][image["bufferView"]]
        start = view.get("byteOffset", 0)
        data = src.buffers[view["buffer"]][start : start + view["byteLength"]]
        mime = image.get("mimeType", "image/png")
    elif str(image.get("uri", "")).startswith("data:"):
        head, _, body = image["uri"].partition(",")
        data, mime = base64.b64decode(body), head[5:].split(";")[0] or "image/png"
    elif image.get("uri"):
        file = src.path.parent / urllib.parse.unquote(image["uri"])
        if not file.is_file():
            return None
        data, mime = file.read_bytes(), MIMES.get(file.suffix.lower(), "image/png")
    else:
        return None
    texture = Texture(name, bytes(data), mime)
    texture.name = "".join(c if c.isalnum() or c in "_-" else "_" for c in name.rsplit(".", 1)[0]) + texture.extension
    return texture
