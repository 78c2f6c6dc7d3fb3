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

from tweenkit.formats.character import Character, Material, SkinnedMesh, Texture
from tweenkit.formats.fbx_tree import Record


def character_records(
    character: Character, models: list[int], new_id: Callable[[], int], p, obj, connect
) -> tuple[list[Record], list[Record]]:
    """(objects, connections) of the character's meshes bound to the joints' Models ``models``.
    ``p``, ``obj`` and ``connect`` build P records, objects and connections (as :mod:`fbx` does)."""
    objects: list[Record] = []
    links: list[Record] = []
    materials = []
    for m in character.materials:
        mid = new_id()
        objects.append(obj("Material", mid, m.name, "Material", "", _material(m, p)))
        materials.append(mid)
        for slot, texture in m.textures.items():
            if slot not in TEXTURE_PROPS:
                continue
            video, tex = new_id(), new_id()
            objects += [
                obj("Video", video, texture.name, "Video", "Clip", _video(texture, p)),
                obj("Texture", tex, texture.name, "Texture", "", _texture(texture, p)),
            ]
            links += [connect("OO", video, tex), connect("OP", tex, mid, TEXTURE_PROPS[slot])]
    pose_nodes: list[Record] = []
    for mesh in character.meshes:
        model, geometry = new_id(), new_id()
        objects.append(obj("Geometry", geometry, mesh.name, "Geometry", "Mesh", _geometry(mesh)))
        props = Record("Properties70", [], [p("Lcl Translation", "Lcl Translation", "", "A", 0.0, 0.0, 0.0)])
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


def _video(texture: Texture, p) -> list[Record]:
    """The image, embedded (Content), as Blender's exporter embeds it."""
    name = f"textures/{texture.name}"
    return [
        Record("Type", [("S", "Clip")]),
        Record("Properties70", [], [p("Path", "KString", "XRefUrl", "", name)]),
        Record("UseMipMap", [("I", 0)]),
        Record("Filename", [("S", name)]),
        Record("RelativeFilename", [("S", name)]),
        Record("Content", [("R", texture.data)]),
    ]


def _texture(texture: Texture, p) -> list[Record]:
    name = f"textures/{texture.name}"
    return [
        Record("Type", [("S", "TextureVideoClip")]),
        Record("Version", [("I", 202)]),
        Record("TextureName", [("S", f"{texture.name}\x00\x01Texture")]),
        Record("Properties70", [], [p("UVSet", "KString", "", "", "UVMap"), p("UseMaterial", "bool", "", "", 1)]),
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
        uv = np.stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]], axis=1)  # FBX's v runs up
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


def _material(m: Material, p) -> list[Record]:
    r, g, b, a = m.base_color
    props = [
        p("DiffuseColor", "Color", "", "A", float(r), float(g), float(b)),
        p("EmissiveColor", "Color", "", "A", *map(float, m.emissive)),
        p("Opacity", "double", "Number", "", float(a)),
        p("Shininess", "double", "Number", "", float((1.0 - m.roughness) * 100.0)),
    ]
    return [
        Record("Version", [("I", 102)]),
        Record("ShadingModel", [("S", "phong")]),
        Record("MultiLayer", [("I", 0)]),
        Record("Properties70", [], props),
    ]
