"""A :class:`Character`'s skinned meshes and materials as FBX records, for a new FBX file.

Each mesh becomes a Model ("Mesh") with its Geometry (vertices, polygons, normals and UVs by
polygon vertex), a Skin deformer with one Cluster per joint it uses (indices, weights, the joint's
bind matrix as TransformLink and its inverse as Transform), and a BindPose; each material a
Phong Material with its colours and its base colour, normal and emissive images embedded (Video
Content, as Blender's exporter embeds them). The skeleton's Models are the file's own LimbNodes;
the layout follows Blender's FBX exporter.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tweenkit.formats.character import (
    Character,
    Material,
    SkinnedMesh,
    Texture,
    fan_triangles,
    flip_v,
    mime_of,
    normalised,
    placed,
    placed_normals,
    rigid,
)
from tweenkit.formats.fbx_curves import by_id as objects_by_id
from tweenkit.formats.fbx_curves import objects_and_links, text
from tweenkit.formats.fbx_records import connect, obj, prop
from tweenkit.formats.fbx_transform import euler_quat
from tweenkit.formats.fbx_tree import Record


def character_records(character: Character, models: list[int], new_id: Callable[[], int]) -> tuple[list[Record], list[Record]]:
    """(objects, connections) of the character's meshes bound to the joints' Models ``models``,
    with ids from ``new_id``."""
    objects: list[Record] = []
    links: list[Record] = []
    materials = []
    for m in character.materials:
        mid = new_id()
        objects.append(obj("Material", mid, m.name, "Material", "", _material(m)))
        materials.append(mid)
        for slot, texture in m.textures.items():
            if slot not in TEXTURE_PROPS:
                continue
            video, tex = new_id(), new_id()
            objects += [
                obj("Video", video, texture.name, "Video", "Clip", _video(texture)),
                obj("Texture", tex, texture.name, "Texture", "", _texture(texture)),
            ]
            links += [connect("OO", video, tex), connect("OP", tex, mid, TEXTURE_PROPS[slot])]
    pose_nodes: list[Record] = []
    for mesh in character.meshes:
        model, geometry = new_id(), new_id()
        objects.append(obj("Geometry", geometry, mesh.name, "Geometry", "Mesh", _geometry(mesh)))
        props = Record("Properties70", [], [prop("Lcl Translation", "Lcl Translation", "", "A", 0.0, 0.0, 0.0)])
        objects.append(obj("Model", model, mesh.name, "Model", "Mesh", [Record("Version", [("I", 232)]), props]))
        links += [connect("OO", geometry, model), connect("OO", model, 0)]
        if mesh.material is not None:
            links.append(connect("OO", materials[mesh.material], model))
        pose_nodes.append(_pose_node(model, np.eye(4)))
        if mesh.static:
            continue
        skin = new_id()
        objects.append(
            obj(
                "Deformer",
                skin,
                mesh.name,
                "Deformer",
                "Skin",
                [Record("Version", [("I", 101)]), Record("Link_DeformAcuracy", [("D", 50.0)])],
            )
        )
        links.append(connect("OO", skin, geometry))
        for joint in np.unique(mesh.joints[mesh.weights > 0]):
            rows, cols = np.nonzero((mesh.joints == joint) & (mesh.weights > 0))
            cluster = new_id()
            bind = character.bind[joint]
            children = [
                Record("Version", [("I", 100)]),
                Record("UserData", [("S", ""), ("S", "")]),
                Record("Indexes", [("i", rows.astype(np.int32))]),
                Record("Weights", [("d", mesh.weights[rows, cols].astype(np.float64))]),
                Record("Transform", [("d", _column_major(np.linalg.inv(bind)))]),
                Record("TransformLink", [("d", _column_major(bind))]),
            ]
            objects.append(obj("Deformer", cluster, f"{mesh.name}_{joint}", "SubDeformer", "Cluster", children))
            links += [connect("OO", cluster, skin), connect("OO", models[joint], cluster)]
    pose_nodes += [_pose_node(m, character.bind[j]) for j, m in enumerate(models)]
    pose = [Record("Type", [("S", "BindPose")]), Record("Version", [("I", 100)]), Record("NbPoseNodes", [("I", len(pose_nodes))])]
    objects.append(obj("Pose", new_id(), "BindPose", "Pose", "BindPose", pose + pose_nodes))
    return objects, links


TEXTURE_PROPS = {"base_color": "DiffuseColor", "normal": "NormalMap", "emissive": "EmissiveColor"}  # FBX's Phong slots


def _video(texture: Texture) -> list[Record]:
    """The image, embedded (Content), as Blender's exporter embeds it."""
    name = f"textures/{texture.name}"
    return [
        Record("Type", [("S", "Clip")]),
        Record("Properties70", [], [prop("Path", "KString", "XRefUrl", "", name)]),
        Record("UseMipMap", [("I", 0)]),
        Record("Filename", [("S", name)]),
        Record("RelativeFilename", [("S", name)]),
        Record("Content", [("R", texture.data)]),
    ]


def _texture(texture: Texture) -> list[Record]:
    name = f"textures/{texture.name}"
    return [
        Record("Type", [("S", "TextureVideoClip")]),
        Record("Version", [("I", 202)]),
        Record("TextureName", [("S", f"{texture.name}\x00\x01Texture")]),
        Record("Properties70", [], [prop("UVSet", "KString", "", "", "UVMap"), prop("UseMaterial", "bool", "", "", 1)]),
        Record("Media", [("S", f"{texture.name}\x00\x01Video")]),
        Record("FileName", [("S", name)]),
        Record("RelativeFilename", [("S", name)]),
    ]


def _column_major(m: np.ndarray) -> np.ndarray:
    """A 4x4 column-vector matrix as FBX stores it (translation in the last four values)."""
    return np.asarray(m, dtype=np.float64).T.reshape(16)


def _pose_node(model: int, matrix: np.ndarray) -> Record:
    return Record("PoseNode", [], [Record("Node", [("L", model)]), Record("Matrix", [("d", _column_major(matrix))])])


def _geometry(mesh: SkinnedMesh) -> list[Record]:
    corners = mesh.faces.reshape(-1).astype(np.int32).copy()
    corners[2::3] = -corners[2::3] - 1  # the last corner of each polygon, negated minus one
    out = [
        Record("GeometryVersion", [("I", 124)]),
        Record("Vertices", [("d", mesh.points.reshape(-1).astype(np.float64))]),
        Record("PolygonVertexIndex", [("i", corners)]),
    ]
    layer = []
    if mesh.normals is not None:
        out.append(_layer_element("LayerElementNormal", "Normals", mesh.normals[mesh.faces.reshape(-1)]))
        layer.append("LayerElementNormal")
    if mesh.uvs is not None:
        uv = flip_v(mesh.uvs)  # FBX's v runs up
        element = _layer_element("LayerElementUV", "UV", uv, indexed=mesh.faces.reshape(-1))
        out.append(element)
        layer.append("LayerElementUV")
    out.append(
        Record(
            "LayerElementMaterial",
            [("I", 0)],
            [
                Record("Version", [("I", 101)]),
                Record("Name", [("S", "")]),
                Record("MappingInformationType", [("S", "AllSame")]),
                Record("ReferenceInformationType", [("S", "IndexToDirect")]),
                Record("Materials", [("i", np.zeros(1, dtype=np.int32))]),
            ],
        )
    )
    layer.append("LayerElementMaterial")
    entries = [Record("LayerElement", [], [Record("Type", [("S", kind)]), Record("TypedIndex", [("I", 0)])]) for kind in layer]
    out.append(Record("Layer", [("I", 0)], [Record("Version", [("I", 100)])] + entries))
    return out


def _layer_element(kind: str, name: str, values: np.ndarray, indexed: np.ndarray | None = None) -> Record:
    children = [
        Record("Version", [("I", 101)]),
        Record("Name", [("S", "UVMap" if kind == "LayerElementUV" else "")]),
        Record("MappingInformationType", [("S", "ByPolygonVertex")]),
        Record("ReferenceInformationType", [("S", "Direct" if indexed is None else "IndexToDirect")]),
        Record(name, [("d", np.asarray(values, dtype=np.float64).reshape(-1))]),
    ]
    if indexed is not None:
        children.append(Record(f"{name}Index", [("i", indexed.astype(np.int32))]))
    return Record(kind, [("I", 0)], children)


def _material(m: Material) -> list[Record]:
    r, g, b, a = m.base_color
    props = [
        prop("DiffuseColor", "Color", "", "A", float(r), float(g), float(b)),
        prop("EmissiveColor", "Color", "", "A", *map(float, m.emissive)),
        prop("Opacity", "double", "Number", "", float(a)),
        prop("Shininess", "double", "Number", "", float((1.0 - m.roughness) * 100.0)),
    ]
    return [
        Record("Version", [("I", 102)]),
        Record("ShadingModel", [("S", "phong")]),
        Record("MultiLayer", [("I", 0)]),
        Record("Properties70", [], props),
    ]


# --- reading an FBX file's meshes ----------------------------------------------------------


def read_character(records: list[Record], path, scene, skeleton, to_clip: np.ndarray) -> Character | None:
    """The meshes of an FBX 7.x record tree (or FBX 5/6's in its form) as a :class:`Character` in the clip's space.

    ``scene``: the :class:`tweenkit.formats.fbx_scene.SceneData` (joint ids and rest world matrices,
    mesh placements); ``skeleton``: the clip's; ``to_clip``: the 4x4 from the file's space (axes,
    unit) to the clip's. Skinned meshes keep their Clusters' weights and bind matrices; a mesh with no
    skin stays where it stands. Polygons become triangles, one vertex per polygon corner."""
    objects, links = objects_and_links(records)
    by_id = objects_by_id(objects)
    children: dict[int, list[tuple[int, str | None]]] = {}
    for c in links.children:
        children.setdefault(int(c.value(2)), []).append((int(c.value(1)), text(c.value(3)) if len(c.values) > 3 else None))
    joint_of = {m: j for j, m in enumerate(scene.ids)}
    g_rot, g_pos = skeleton.rest_pose().global_transforms()
    clip_rest = rigid(g_rot[0], g_pos[0])
    bind = clip_rest.copy()
    back = np.linalg.inv(to_clip)
    meshes, materials, dropped, textures = [], [], [], {}
    for model_id, model in by_id.items():
        if model.name != "Model" or text(model.value(2)) != "Mesh":
            continue
        geometry = next((by_id[c] for c, _ in children.get(model_id, []) if c in by_id and by_id[c].name == "Geometry"), None)
        if geometry is None:
            continue
        clusters = _clusters(by_id, children, int(geometry.value()), joint_of)
        for j, (_, _, link, _) in clusters.items():  # the bind pose the Clusters were bound in
            bind[j] = np.linalg.inv(np.linalg.inv(clip_rest[j]) @ to_clip @ scene.world[j] @ np.linalg.inv(link) @ back)
        first = next(iter(clusters.values()), None)
        bound = first[2] @ first[3] @ _geometric(model) if first else None  # bind world @ mesh to bone @ geometry to node
        where = to_clip @ (bound if first else scene.mesh_worlds.get(model_id, np.eye(4)))
        name = text(model.value(1)).split("\x00")[0] or "mesh"
        mats = [
            _read_material(by_id, children, c, path, textures)
            for c, _ in children.get(model_id, [])
            if c in by_id and by_id[c].name == "Material"
        ]
        try:
            parts = _mesh_parts(geometry, name, where, clusters)
        except (ValueError, IndexError, TypeError) as e:
            dropped.append(f"mesh {name} ({type(e).__name__}: {str(e)[:80]})")
            continue
        for part, material in parts:
            if material < len(mats):
                part.material = len(materials) + material
            meshes.append(part)
        materials += mats
    if not meshes:
        return None
    if any(np.ptp(stack.scale, axis=0).max() > 1e-3 for stack in scene.stacks):
        dropped.append("the joints' scale animation (the meshes follow their turns and moves only)")
    return Character(meshes, bind, materials, dropped)


def _geometric(model: Record) -> np.ndarray:
    """The 4x4 of a Model's geometric translation, rotation (XYZ, degrees) and scaling (3ds Max's
    object offset), which moves its geometry and not its children."""
    values = {"GeometricTranslation": np.zeros(3), "GeometricRotation": np.zeros(3), "GeometricScaling": np.ones(3)}
    props = model.child("Properties70")
    for entry in props.children if props else []:
        name = text(entry.value(0))
        if name in values and len(entry.values) >= 7:
            values[name] = np.array([float(entry.value(k)) for k in (4, 5, 6)])
    m = rigid(euler_quat(values["GeometricRotation"][None], "XYZ"), values["GeometricTranslation"][None])[0]
    m[:3, :3] = m[:3, :3] * values["GeometricScaling"]
    return m


def _clusters(by_id, children, geometry: int, joint_of) -> dict[int, tuple]:
    """joint -> (indices, weights, TransformLink, Transform) of the Skin deformers on a Geometry."""
    out = {}
    for skin, _ in children.get(geometry, []):
        if skin not in by_id or by_id[skin].name != "Deformer":
            continue
        for cluster, _ in children.get(skin, []):
            record = by_id.get(cluster)
            if record is None or record.name != "Deformer":
                continue
            bone = next((c for c, _ in children.get(cluster, []) if c in joint_of), None)
            if bone is None or record.child("TransformLink") is None:
                continue
            idx = record.child("Indexes")
            w = record.child("Weights")
            out[joint_of[bone]] = (
                np.asarray(idx.value() if idx else [], dtype=np.int64),
                np.asarray(w.value() if w else [], dtype=np.float64),
                np.asarray(record.child("TransformLink").value(), dtype=np.float64).reshape(4, 4).T,
                np.asarray(record.child("Transform").value(), dtype=np.float64).reshape(4, 4).T
                if record.child("Transform")
                else np.eye(4),
            )
    return out


def _layer(
    geometry: Record, kind: str, name: str, corners: np.ndarray, vertex_of: np.ndarray, polygon_of: np.ndarray, width: int
):
    """A LayerElement's values at each polygon corner (any mapping and reference), or None."""
    element = geometry.child(kind)
    if element is None or element.child(name) is None:
        return None
    values = np.asarray(element.child(name).value(), dtype=np.float64).reshape(-1, width)
    mapping = (
        text(element.child("MappingInformationType").value()) if element.child("MappingInformationType") else "ByPolygonVertex"
    )
    reference = text(element.child("ReferenceInformationType").value()) if element.child("ReferenceInformationType") else "Direct"
    at = {"ByPolygonVertex": corners, "ByVertice": vertex_of, "ByVertex": vertex_of, "ByPolygon": polygon_of}.get(mapping)
    if at is None:
        return None
    if reference in ("IndexToDirect", "Index") and element.child(f"{name}Index") is not None:
        index = np.asarray(element.child(f"{name}Index").value(), dtype=np.int64)
        return values[index[at]]
    return values[at]


def _influences(clusters: dict, vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """(V, K) joint indices and weights per vertex from the Clusters' (vertex, weight) lists, the
    strongest first; K is the most any vertex has (0 with no skin)."""
    if not clusters:
        return np.zeros((vertices, 0), dtype=np.int64), np.zeros((vertices, 0))
    v = np.concatenate([idx for idx, _, _, _ in clusters.values()])
    w = np.concatenate([wt for _, wt, _, _ in clusters.values()])
    j = np.concatenate([np.full(len(idx), joint) for joint, (idx, _, _, _) in clusters.items()])
    keep = (v >= 0) & (v < vertices) & (w > 0)
    v, w, j = v[keep], w[keep], j[keep]
    order = np.lexsort((-w, v))
    v, w, j = v[order], w[order], j[order]
    starts = np.concatenate([[0], np.nonzero(np.diff(v))[0] + 1]) if len(v) else np.zeros(0, dtype=np.int64)
    slot = np.arange(len(v)) - np.repeat(starts, np.diff(np.concatenate([starts, [len(v)]])))
    k = int(slot.max()) + 1 if len(v) else 1
    joints, weights = np.zeros((vertices, k), dtype=np.int64), np.zeros((vertices, k))
    joints[v, slot], weights[v, slot] = j, w
    return joints, weights


def _mesh_parts(geometry: Record, name: str, where: np.ndarray, clusters: dict) -> list[tuple[SkinnedMesh, int]]:
    """The Geometry as one SkinnedMesh per material it uses: (mesh, material slot)."""
    points = np.asarray(geometry.child("Vertices").value(), dtype=np.float64).reshape(-1, 3)
    raw = np.asarray(geometry.child("PolygonVertexIndex").value(), dtype=np.int64)
    ends = raw < 0
    vertex_of = np.where(ends, -raw - 1, raw)  # each corner's vertex
    polygon_of = np.concatenate([[0], np.cumsum(ends)[:-1]])  # each corner's polygon
    corners = np.arange(len(raw))
    faces = fan_triangles(np.diff(np.concatenate([[-1], np.nonzero(ends)[0]])), corners)
    normals = _layer(geometry, "LayerElementNormal", "Normals", corners, vertex_of, polygon_of, 3)
    uvs = _layer(geometry, "LayerElementUV", "UV", corners, vertex_of, polygon_of, 2)
    material = _layer(geometry, "LayerElementMaterial", "Materials", corners, vertex_of, polygon_of, 1)
    material = (
        np.zeros(len(raw), dtype=np.int64) if material is None or len(material) != len(raw) else material[:, 0].astype(np.int64)
    )
    joints, weights = _influences(clusters, len(points))
    weights = normalised(weights) if weights.shape[1] else weights
    world = placed(points, where)
    normals = None if normals is None else placed_normals(normals, where[:3, :3])
    uvs = None if uvs is None else flip_v(uvs)  # to glTF's convention, v down
    parts = []
    for slot in np.unique(material[faces[:, 0]]) if len(faces) else []:
        keep = faces[material[faces[:, 0]] == slot]
        used = np.unique(keep)
        remap = np.full(len(raw), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        v = vertex_of[used]
        part = SkinnedMesh(
            name if len(parts) == 0 else f"{name}_{slot}",
            world[v],
            remap[keep],
            joints[v],
            weights[v],
            None if normals is None else normals[used],
            None if uvs is None else uvs[used],
        )
        parts.append((part, int(slot)))
    return parts


def _read_material(by_id, children, material_id: int, path, textures: dict) -> Material:
    record = by_id[material_id]
    out = Material(text(record.value(1)).split("\x00")[0] or "material", metallic=0.0, roughness=0.5)
    props = record.child("Properties70")
    for entry in props.children if props else []:
        name = text(entry.value(0))
        if name in ("DiffuseColor", "Diffuse") and len(entry.values) >= 7:
            out.base_color = (float(entry.value(4)), float(entry.value(5)), float(entry.value(6)), out.base_color[3])
        elif name in ("EmissiveColor", "Emissive") and len(entry.values) >= 7:
            out.emissive = (float(entry.value(4)), float(entry.value(5)), float(entry.value(6)))
    slots = {"DiffuseColor": "base_color", "NormalMap": "normal", "Bump": "normal", "EmissiveColor": "emissive"}
    for texture_id, target in children.get(material_id, []):
        slot = slots.get(target or "")
        if slot is None or texture_id not in by_id or slot in out.textures:
            continue
        texture = textures.get(texture_id) or _read_texture(by_id, children, texture_id, path)
        if texture is not None:
            textures[texture_id] = out.textures[slot] = texture
    return out


def _read_texture(by_id, children, texture_id: int, path) -> Texture | None:
    """A Texture's image: its Video's embedded Content, else the file it names beside the FBX."""
    for video_id, _ in children.get(texture_id, []):
        video = by_id.get(video_id)
        if video is None or video.name != "Video":
            continue
        name = text((video.child("RelativeFilename") or video.child("Filename") or Record("", [("S", "image.png")])).value())
        base = name.replace("\\", "/").rsplit("/", 1)[-1] or "image.png"
        content = video.child("Content")
        data = bytes(content.value()) if content is not None and content.values and content.value() else None
        if data is None:
            file = path.parent / name.replace("\\", "/")
            data = file.read_bytes() if file.is_file() else None
        if data is None:
            return None
        return Texture(base, data, mime_of(base))
    return None
