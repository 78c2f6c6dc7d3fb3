"""FBX 6's objects in FBX 7's form, so that the mesh reader (:mod:`fbx_character`) reads both.

FBX 6 (binary or ASCII) names its objects instead of numbering them, keeps a mesh's geometry
inside its Model, and calls its property tables Properties60 (``name, type, flags, values``).
:func:`as_fbx7` gives each named object an id, splits a mesh Model into a Model and a Geometry,
turns Properties60 into Properties70 (``name, type, label, flags, values``) and the connections'
names into ids. Only what a character needs is carried: models, deformers, materials, textures
and videos; the animation is ufbx's to read (its Takes are not converted).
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
    objects = next((r for r in records if r.name == "Objects"), Record("Objects"))
    links = next((r for r in records if r.name == "Connections"), Record("Connections"))
    ids: dict[bytes, int] = {SCENE: 0}
    out: list[Record] = []
    extra: list[Record] = []
    for o in objects.children:
        if o.name not in KINDS or not o.values or o.values[0][0] != "S":
            continue
        name = bytes(o.value())
        oid = ids.setdefault(name, len(ids) + 1)
        kind = o.values[1] if len(o.values) > 1 else ("S", b"")
        children = [_props70(c) if c.name == "Properties60" else _arrays(c) for c in o.children]
        if o.name == "Model" and text(kind[1]) == "Mesh":
            geometry = [c for c in children if c.name in GEOMETRY or c.name.startswith("LayerElement")]
            gid = len(ids) + 1 + len(objects.children)  # past every object's id
            ids[b"\x00geometry" + name] = gid
            out.append(
                Record("Geometry", [("L", gid), ("S", name.split(b"\x00")[0] + b"\x00\x01Geometry"), ("S", b"Mesh")], geometry)
            )
            extra.append(Record("C", [("S", b"OO"), ("L", gid), ("L", oid)]))
            children = [c for c in children if c not in geometry]
        out.append(Record(o.name, [("L", oid), ("S", name), kind], children))
    connections = []
    for c in links.children:
        if c.name != "Connect" or len(c.values) < 3:
            continue
        child, parent = ids.get(bytes(c.value(1))), ids.get(bytes(c.value(2)))
        if child is None or parent is None:
            continue
        target = ids.get(b"\x00geometry" + bytes(c.value(2)), parent) if _deforms(c) else parent
        connections.append(Record("C", [c.values[0], ("L", child), ("L", target), *c.values[3:]]))
    models = {text(n).split("\x00")[0]: i for n, i in ids.items() if n.endswith(b"\x00\x01Model") and i}
    return [Record("Objects", [], out), Record("Connections", [], connections + extra)], models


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
