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

from tweenkit.core.clip import Skeleton
from tweenkit.formats.character import (
    Character,
    Material,
    SkinnedMesh,
    Texture,
    mime_of,
    normalised,
    placed,
    placed_normals,
    rigid,
)

CM = 100.0
NORMALISED = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}  # normalized integer components' largest


def read_character(src, skeleton: Skeleton, world_matrix) -> Character | None:
    """``src``: a :class:`tweenkit.formats.gltf.GltfSource` read for one skin; ``world_matrix(doc,
    node)``: a node's world matrix at rest. None when the file has no mesh at all."""
    doc = src.doc
    skin = doc["skins"][src.skin]
    clip_joint = {node: j for j, node in enumerate(src.joints)}
    skin_to_clip = np.array([clip_joint.get(n, 0) for n in skin["joints"]], dtype=np.int64)
    ibm = np.tile(np.eye(4), (len(skin["joints"]), 1, 1))
    if "inverseBindMatrices" in skin:
        ibm = src.accessor(skin["inverseBindMatrices"], ("MAT4",)).reshape(-1, 4, 4).transpose(0, 2, 1)
    rest = _rest_worlds(skeleton)
    bind = _bind(src, rest, skin, ibm, clip_joint, world_matrix)
    meshes, dropped, used = [], [], {}
    parent_of = {c: i for i, n in enumerate(doc.get("nodes", [])) for c in n.get("children", [])}
    for index, node in enumerate(doc.get("nodes", [])):
        if "mesh" not in node or node.get("skin") not in (src.skin, None):
            continue
        joint = None if node.get("skin") is not None else _joint_above(index, parent_of, clip_joint)
        mesh = doc["meshes"][node["mesh"]]
        for k, prim in enumerate(mesh.get("primitives", [])):
            base = mesh.get("name") or node.get("name") or "mesh"
            name = f"{base}_{k}" if len(mesh["primitives"]) > 1 else base
            why = _unsupported(prim, rigid=node.get("skin") is None)
            if why:
                dropped.append(f"mesh {name} ({why})")
                continue
            if prim.get("targets"):
                dropped.append(f"morph targets of {name}")
            where = np.diag([CM, CM, CM, 1.0]) @ world_matrix(doc, index, src.path)
            if node.get("skin") is not None:
                meshes.append(_primitive(src, prim, name, skin_to_clip, used))
            elif joint is None:  # a mesh of the scene, apart from the skeleton: where it stands
                meshes.append(_rigid_primitive(src, prim, name, None, where, used))
            else:  # a rigid part under a joint (a robot's limb, a prop in a hand): bound to it with weight 1
                meshes.append(_rigid_primitive(src, prim, name, joint, bind[joint] @ np.linalg.inv(rest[joint]) @ where, used))
    for mesh in list(meshes):
        why = mesh.problem(skeleton.num_joints)
        if why:
            meshes.remove(mesh)
            dropped.append(f"mesh {mesh.name} ({why})")
    if not meshes and not dropped:
        return None
    dropped = _summarised(dropped)
    materials = [_material(src, i, m) for i, m in enumerate(doc.get("materials", []))]
    for m in meshes:  # material indices into the list of those used
        m.material = used.get(m.material) if m.material is not None else None
    kept = [materials[i] for i in sorted(used, key=used.get)]
    return Character(meshes, bind, kept, dropped)


def _summarised(dropped: list[str]) -> list[str]:
    """ "mesh NAME (why)" notes grouped by why: one line per reason, with the first few names."""
    by: dict[str, list[str]] = {}
    for note in dropped:
        what, _, why = note.partition(" (")
        by.setdefault(why.rstrip(")") or what, []).append(what.removeprefix("mesh "))
    out = []
    for why, names in by.items():
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        out.append(f"{len(names)} mesh{'es' if len(names) > 1 else ''} {shown} ({why})" if why != names[0] else names[0])
    return out


def _bind(src, rest: np.ndarray, skin: dict, ibm: np.ndarray, clip_joint: dict, world_matrix) -> np.ndarray:
    """(J, 4, 4) bind matrices in the clip's space: B_j with G_j B_j^-1 = 100 W_j IBM_j / 100, from the
    rest pose's clip transform G_j (``rest``) and glTF world matrix W_j (scales folded in)."""
    bind = rest.copy()
    to_cm, from_cm = np.diag([CM, CM, CM, 1.0]), np.diag([1 / CM, 1 / CM, 1 / CM, 1.0])
    for i, node in enumerate(skin["joints"]):
        j = clip_joint.get(node)
        if j is None:
            continue
        skinning = to_cm @ world_matrix(src.doc, node, src.path) @ ibm[i] @ from_cm
        bind[j] = np.linalg.inv(np.linalg.inv(rest[j]) @ skinning)
    return bind


def _unsupported(prim: dict, rigid: bool = False) -> str | None:
    if prim.get("mode", 4) != 4:
        return "not triangles"
    attrs = prim.get("attributes", {})
    if "POSITION" not in attrs or not rigid and ("JOINTS_0" not in attrs or "WEIGHTS_0" not in attrs):
        return "no positions or no skin weights"
    return None


def _joint_above(node: int, parent_of: dict[int, int], clip_joint: dict[int, int]) -> int | None:
    """The clip joint nearest above ``node`` in the node tree, if any."""
    while node in parent_of:
        node = parent_of[node]
        if node in clip_joint:
            return clip_joint[node]
    return None


def _rest_worlds(skeleton: Skeleton) -> np.ndarray:
    """(J, 4, 4) the clip's joint world matrices at the rest pose (cm)."""
    g_rot, g_pos = skeleton.rest_pose().global_transforms()
    return rigid(g_rot[0], g_pos[0])


def _rigid_primitive(src, prim: dict, name: str, joint: int | None, where: np.ndarray, used: dict) -> SkinnedMesh:
    """A primitive that follows one joint: its points placed (``where``: node to the bind pose, cm) and
    weighted 1 to the joint; with no joint, a static one placed where it stands."""
    attrs, faces = _attributes(src, prim)
    points = placed(attrs["POSITION"], where)
    normals = attrs.get("NORMAL")
    normals = None if normals is None else placed_normals(normals, where[:3, :3])
    n, k = len(points), 0 if joint is None else 4
    joints, weights = np.zeros((n, k), dtype=np.int64), np.zeros((n, k))
    if joint is not None:
        joints[:, 0], weights[:, 0] = joint, 1.0
    material = prim.get("material")
    if material is not None:
        used.setdefault(material, len(used))
    faces = np.arange(n) if faces is None else faces
    return SkinnedMesh(name, points, faces.reshape(-1, 3), joints, weights, normals, attrs.get("TEXCOORD_0"), material)


def _attributes(src, prim: dict) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """A primitive's attribute arrays and its indices: from its accessors, or decoded from its
    KHR_draco_mesh_compression buffer view (DracoPy) where it has one."""
    attrs = prim["attributes"]
    draco = prim.get("extensions", {}).get("KHR_draco_mesh_compression")
    if draco is None:
        values = {name: src.accessor(index) for name, index in attrs.items()}
        return values, src.accessor(prim["indices"], ("SCALAR",))[:, 0].astype(np.int64) if "indices" in prim else None
    import DracoPy

    view = src.doc["bufferViews"][draco["bufferView"]]
    start = view.get("byteOffset", 0)
    mesh = DracoPy.decode(bytes(src.buffers[view["buffer"]][start : start + view["byteLength"]]))
    values = {}
    for name, unique_id in draco.get("attributes", {}).items():
        data = np.asarray(mesh.get_attribute_by_unique_id(unique_id)["data"], dtype=np.float64)
        acc = src.doc["accessors"][attrs[name]] if name in attrs else {}
        if acc.get("normalized") and acc.get("componentType") in NORMALISED:
            data = data / NORMALISED[acc["componentType"]]
        values[name] = data.reshape(len(data), -1)
    return values, np.asarray(mesh.faces, dtype=np.int64).reshape(-1)


def _primitive(src, prim: dict, name: str, skin_to_clip: np.ndarray, used: dict) -> SkinnedMesh:
    attrs, faces = _attributes(src, prim)
    points = attrs["POSITION"] * CM
    n = len(points)
    faces = np.arange(n) if faces is None else faces
    joints, weights = [], []
    for s in range(8):
        if f"JOINTS_{s}" not in attrs or f"WEIGHTS_{s}" not in attrs:
            break
        joints.append(np.rint(attrs[f"JOINTS_{s}"]).astype(np.int64))
        weights.append(attrs[f"WEIGHTS_{s}"])
    j, w = np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)
    j = skin_to_clip[np.clip(j, 0, len(skin_to_clip) - 1)]
    w = normalised(w)
    normals = attrs.get("NORMAL")
    uvs = attrs.get("TEXCOORD_0")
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
        data, mime = file.read_bytes(), mime_of(file.name)
    else:
        return None
    texture = Texture(name, bytes(data), mime)
    texture.name = "".join(c if c.isalnum() or c in "_-" else "_" for c in name.rsplit(".", 1)[0]) + texture.extension
    return texture


# --- writing ---------------------------------------------------------------------------------

MAX_INFLUENCES = 8  # JOINTS_0/1 and WEIGHTS_0/1


def write_character(blob, character: Character, notes: list[str]) -> dict:
    """The character's meshes, materials and images as glTF objects, their data appended to ``blob``
    (a :class:`tweenkit.formats.gltf._Blob`). Returns {"meshes", "materials", "textures", "images",
    "samplers", "inverseBindMatrices", "static"} for the document ("static": per mesh, whether its
    node takes no skin); ``notes`` gets what was cut."""
    out: dict = {"meshes": [], "materials": [], "textures": [], "images": [], "samplers": [{"wrapS": 10497, "wrapT": 10497}]}
    for material in character.materials:
        out["materials"].append(_material_json(blob, material, out))
    for mesh in character.meshes:
        out["meshes"].append({"name": mesh.name, "primitives": [_primitive_json(blob, mesh, notes)]})
    out["static"] = [mesh.static for mesh in character.meshes]
    from_cm, to_cm = np.diag([1 / CM, 1 / CM, 1 / CM, 1.0]), np.diag([CM, CM, CM, 1.0])
    ibm = np.stack([from_cm @ np.linalg.inv(b) @ to_cm for b in character.bind])
    out["inverseBindMatrices"] = blob.accessor(ibm.transpose(0, 2, 1).reshape(-1, 16).astype(np.float32), "MAT4")
    if not out["textures"]:
        del out["textures"], out["images"], out["samplers"]
    return out


def _primitive_json(blob, mesh: SkinnedMesh, notes: list[str]) -> dict:
    joints, weights = mesh.joints, mesh.weights
    if joints.shape[1] > MAX_INFLUENCES:  # keep the strongest, renormalised
        notes.append(f"mesh {mesh.name}: {joints.shape[1]} joints per vertex cut to the strongest {MAX_INFLUENCES}")
        keep = np.argsort(-weights, axis=1)[:, :MAX_INFLUENCES]
        joints, weights = np.take_along_axis(joints, keep, 1), np.take_along_axis(weights, keep, 1)
        weights = weights / np.maximum(weights.sum(axis=1, keepdims=True), 1e-12)
    sets = -(-joints.shape[1] // 4)
    joints = np.pad(joints, ((0, 0), (0, sets * 4 - joints.shape[1])))
    weights = np.pad(weights, ((0, 0), (0, sets * 4 - weights.shape[1])))
    attrs = {"POSITION": blob.accessor((mesh.points / CM).astype(np.float32), "VEC3", target=34962, bounds=True)}
    if mesh.normals is not None:
        attrs["NORMAL"] = blob.accessor(mesh.normals.astype(np.float32), "VEC3", target=34962)
    if mesh.uvs is not None:
        attrs["TEXCOORD_0"] = blob.accessor(mesh.uvs.astype(np.float32), "VEC2", target=34962)
    for s in range(sets):
        attrs[f"JOINTS_{s}"] = blob.accessor(joints[:, 4 * s : 4 * s + 4].astype(np.uint16), "VEC4", 5123, target=34962)
        attrs[f"WEIGHTS_{s}"] = blob.accessor(weights[:, 4 * s : 4 * s + 4].astype(np.float32), "VEC4", target=34962)
    prim = {
        "attributes": attrs,
        "indices": blob.accessor(mesh.faces.reshape(-1, 1).astype(np.uint32), "SCALAR", 5125, target=34963),
    }
    if mesh.material is not None:
        prim["material"] = mesh.material
    return prim


def _material_json(blob, m: Material, out: dict) -> dict:
    pbr: dict = {"baseColorFactor": list(m.base_color), "metallicFactor": m.metallic, "roughnessFactor": m.roughness}
    mat: dict = {"name": m.name, "pbrMetallicRoughness": pbr}
    if any(m.emissive):
        mat["emissiveFactor"] = list(m.emissive)
    if m.alpha_mode != "OPAQUE":
        mat["alphaMode"] = m.alpha_mode
        if m.alpha_mode == "MASK":
            mat["alphaCutoff"] = m.alpha_cutoff
    for slot, where, key in (
        ("base_color", pbr, "baseColorTexture"),
        ("metallic_roughness", pbr, "metallicRoughnessTexture"),
        ("normal", mat, "normalTexture"),
        ("emissive", mat, "emissiveTexture"),
    ):
        texture = m.textures.get(slot)
        if texture is None:
            continue
        view = blob.view(texture.data)
        out["images"].append({"name": texture.name.rsplit(".", 1)[0], "bufferView": view, "mimeType": texture.mime})
        out["textures"].append({"sampler": 0, "source": len(out["images"]) - 1})
        where[key] = {"index": len(out["textures"]) - 1}
    return mat
