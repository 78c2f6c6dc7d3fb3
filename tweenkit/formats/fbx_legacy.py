"""FBX 5's and 6's objects in FBX 7's form, so that the mesh reader (:mod:`fbx_character`) reads all three.

FBX 6 (binary or ASCII) names its objects instead of numbering them, keeps a mesh's geometry
inside its Model, and calls its property tables Properties60 (``name, type, flags, values``).
:func:`as_fbx7` gives each named object an id, splits a mesh Model into a Model and a Geometry,
turns Properties60 into Properties70 (``name, type, label, flags, values``) and the connections'
names into ids. FBX 5 has no Objects section: its Models are top-level records, each naming its
Children, a mesh's skin its Links (one per bone: a Cluster's indices, weights and matrices).
Only what a character needs is carried: models, deformers, materials, textures and videos; the
animation is ufbx's to read (the Takes are not converted).
"""

from __future__ import annotations

import numpy as np

from tweenkit.formats.fbx_ascii import array_value, is_array
from tweenkit.formats.fbx_curves import text
from tweenkit.formats.fbx_tree import Record

KINDS = {"Model", "Deformer", "Material", "Texture", "Video"}
GEOMETRY = {"Vertices", "PolygonVertexIndex", "Edges", "GeometryVersion", "Layer"}  # and LayerElement*
SCENE = b"Scene\x00\x01Model"


def as_fbx7(records: list[Record]) -> tuple[list[Record], dict[str, int]]:
    """(Objects and Connections records in FBX 7's form, each Model's id by its name)."""
    objects = next((r for r in records if r.name == "Objects"), None)
    if objects is None:
        return _fbx5(records)
    links = next((r for r in records if r.name == "Connections"), Record("Connections"))
    named = [o for o in objects.children if o.name in KINDS and o.values and o.values[0][0] == "S"]
    ids: dict[bytes, int] = {SCENE: 0}
    for o in named:
        ids.setdefault(bytes(o.value()), len(ids))
    geometry_of: dict[bytes, int] = {}  # a mesh Model's name -> its Geometry's id (after every object's)
    out: list[Record] = []
    for o in named:
        name = bytes(o.value())
        kind = o.values[1] if len(o.values) > 1 else ("S", b"")
        children = [_props70(c) if c.name == "Properties60" else _arrays(c) for c in o.children]
        if o.name == "Model" and text(kind[1]) == "Mesh" and name not in geometry_of:
            geometry = [c for c in children if c.name in GEOMETRY or c.name.startswith("LayerElement")]
            geometry_of[name] = len(ids) + len(geometry_of)
            label = name.split(b"\x00")[0] + b"\x00\x01Geometry"
            out.append(Record("Geometry", [("L", geometry_of[name]), ("S", label), ("S", b"Mesh")], geometry))
            children = [c for c in children if c not in geometry]
        out.append(Record(o.name, [("L", ids[name]), ("S", name), kind], children))
    connections = [_oo(g, ids[name]) for name, g in geometry_of.items()]
    for c in links.children:
        if c.name != "Connect" or len(c.values) < 3:
            continue
        child, parent = ids.get(bytes(c.value(1))), ids.get(bytes(c.value(2)))
        if child is None or parent is None:
            continue
        target = geometry_of.get(bytes(c.value(2)), parent) if _deforms(c) else parent
        connections.append(Record("C", [c.values[0], ("L", child), ("L", target), *c.values[3:]]))
    models = {text(n).split("\x00")[0]: i for n, i in ids.items() if n.endswith(b"\x00\x01Model") and i}
    return [Record("Objects", [], out), Record("Connections", [], connections)], models


def _fbx5(records: list[Record]) -> tuple[list[Record], dict[str, int]]:
    """FBX 5's top-level Models as FBX 7's Models, Geometries, Skins and Clusters."""
    models = [r for r in records if r.name == "Model" and r.values and r.values[0][0] == "S"]
    ids = {bytes(m.value()): i + 1 for i, m in enumerate(models)}
    count = iter(range(len(ids) + 1, 10**9))
    out: list[Record] = []
    links: list[Record] = []
    for m in models:
        name, oid = bytes(m.value()), ids[bytes(m.value())]
        for _, child in (m.child("Children") or Record("")).values:
            if bytes(child) in ids:
                links.append(_oo(ids[bytes(child)], oid))
        kind = m.child("Type")
        out.append(Record("Model", [("L", oid), ("S", name + b"\x00\x01Model"), kind.values[0] if kind else ("S", b"Mesh")]))
        if m.child("Vertices") is None or m.child("PolygonVertexIndex") is None:
            continue
        geometry, skin = next(count), next(count)
        out.append(Record("Geometry", [("L", geometry), ("S", name + b"\x00\x01Geometry"), ("S", b"Mesh")], _geometry5(m)))
        out.append(Record("Deformer", [("L", skin), ("S", b"\x00\x01Deformer"), ("S", b"Skin")]))
        links += [_oo(geometry, oid), _oo(skin, geometry)]
        for link in m.all("Link"):
            bone = ids.get(bytes(link.value())) if link.values else None
            if bone is not None:
                cluster = next(count)
                out.append(
                    Record(
                        "Deformer",
                        [("L", cluster), ("S", b"\x00\x01SubDeformer"), ("S", b"Cluster")],
                        [_arrays(c) for c in link.children],
                    )
                )
                links += [_oo(cluster, skin), _oo(bone, cluster)]
    named = {text(n): i for n, i in ids.items()}
    return [Record("Objects", [], out), Record("Connections", [], links)], named


def _geometry5(model: Record) -> list[Record]:
    """An FBX 5 mesh Model's vertices, polygons, normals (by vertex) and UVs (by polygon corner) as FBX 7's Geometry."""
    out = [_arrays(model.child("Vertices")), _arrays(model.child("PolygonVertexIndex"))]
    corners = len(model.child("PolygonVertexIndex").values)
    normals = model.child("Normals")
    if normals is not None and len(normals.values) == len(model.child("Vertices").values):
        out.append(_element("LayerElementNormal", "ByVertice", "Direct", [_arrays(normals)]))
    uv = model.child("GeometryUVInfo")
    if uv is not None and uv.child("TextureUV") and uv.child("TextureUVVerticeIndex"):
        index = uv.child("TextureUVVerticeIndex")
        if len(index.values) == corners:
            values = [_arrays(Record("UV", uv.child("TextureUV").values)), _arrays(Record("UVIndex", index.values))]
            out.append(_element("LayerElementUV", "ByPolygonVertex", "IndexToDirect", values))
    return out


def _element(kind: str, mapping: str, reference: str, data: list[Record]) -> Record:
    head = [
        Record("MappingInformationType", [("S", mapping.encode())]),
        Record("ReferenceInformationType", [("S", reference.encode())]),
    ]
    return Record(kind, [("I", 0)], head + data)


def _oo(child: int, parent: int) -> Record:
    return Record("C", [("S", b"OO"), ("L", child), ("L", parent)])


def _deforms(connection: Record) -> bool:
    """A Skin deformer connects to the mesh Model in FBX 6, to its Geometry in FBX 7."""
    return bytes(connection.value(1)).endswith(b"\x00\x01Deformer")


def _arrays(record: Record) -> Record:
    """``record`` with binary FBX 6's lists of numbers (a matrix as 16 doubles) as the arrays FBX 7 holds."""
    if is_array(record.name) and record.values and all(code in "DFIL" for code, _ in record.values):
        return Record(record.name, [array_value(record.name, np.array([v for _, v in record.values], dtype=np.float64))])
    return Record(record.name, record.values, [_arrays(c) for c in record.children])


def _props70(table: Record) -> Record:
    """Properties60's ``Property: name, type, flags, values`` as Properties70's ``P: name, type, "", flags, values``."""
    entries = [Record("P", [*p.values[:2], ("S", b""), *p.values[2:]]) for p in table.children if len(p.values) >= 3]
    return Record("Properties70", [], entries)
