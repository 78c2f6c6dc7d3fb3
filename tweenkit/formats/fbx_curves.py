"""The skeleton's animation curves in a binary FBX record tree (:mod:`fbx_tree`).

An FBX stack's layers hold AnimationCurveNodes, each driving one property of one model
("Lcl Rotation" of a bone) through up to three AnimationCurves (``d|X``, ``d|Y``, ``d|Z``), each
with its key times and values. Reading them from the tree gives whole numpy arrays, where ufbx's
binding hands out one object per key; the writer uses the same map to know which records to
replace.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.formats.fbx_tree import Record

KTIME = 46186158000  # FBX time units per second
PROPS = {"Lcl Translation": "translation", "Lcl Rotation": "rotation", "Lcl Scaling": "scale"}


@dataclass
class Channel:
    """One curve node: its id, its curves' ids, and per component X, Y, Z either (key times in
    seconds, values) or the node's default value."""

    node: int
    curves: list[int]
    components: list[tuple[np.ndarray, np.ndarray] | float]


def text(v) -> str:
    return v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)


def objects_and_links(records: list[Record]) -> tuple[Record, Record]:
    objects = next((r for r in records if r.name == "Objects"), Record("Objects"))
    links = next((r for r in records if r.name == "Connections"), Record("Connections"))
    return objects, links


def layers_of(links: Record, kinds: dict[int, str], stack: int) -> list[int]:
    """The AnimationLayer ids of a stack, in the file's order."""
    return [
        int(c.value(1))
        for c in links.children
        if text(c.value(0)) == "OO" and int(c.value(2)) == stack and kinds.get(int(c.value(1))) == "AnimationLayer"
    ]


def by_id(objects: Record) -> dict[int, Record]:
    """The Objects section's records by their FBX id."""
    return {int(o.value()): o for o in objects.children if o.values and o.values[0][0] == "L"}


def kinds_of(objects: Record) -> dict[int, str]:
    return {i: o.name for i, o in by_id(objects).items()}


def skeleton_channels(records: list[Record], stack: int, models: list[int]) -> dict[tuple[int, str], list[Channel]]:
    """(joint, "translation" | "rotation" | "scale") -> the curve nodes driving it in ``stack``'s
    layers (one per layer that animates it). ``models``: each joint's Model id."""
    objects, links = objects_and_links(records)
    kinds = kinds_of(objects)
    records_of = by_id(objects)
    in_layers = set()
    layers = set(layers_of(links, kinds, stack))
    for c in links.children:
        if text(c.value(0)) == "OO" and int(c.value(2)) in layers:
            in_layers.add(int(c.value(1)))
    joint_of = {m: j for j, m in enumerate(models)}
    curves_of: dict[int, dict[str, int]] = {}
    targets: list[tuple[int, int, str]] = []
    for c in links.children:
        if text(c.value(0)) != "OP" or len(c.values) < 4:
            continue
        child, parent, prop = int(c.value(1)), int(c.value(2)), text(c.value(3))
        if kinds.get(child) == "AnimationCurve" and kinds.get(parent) == "AnimationCurveNode":
            curves_of.setdefault(parent, {})[prop] = child
        elif child in in_layers and parent in joint_of and prop in PROPS:
            targets.append((child, joint_of[parent], PROPS[prop]))
    out: dict[tuple[int, str], list[Channel]] = {}
    for node, joint, channel in targets:
        defaults = _defaults(records_of[node])
        components: list[tuple[np.ndarray, np.ndarray] | float] = []
        ids = []
        for axis in "XYZ":
            curve = curves_of.get(node, {}).get(f"d|{axis}")
            if curve is None or curve not in records_of:
                components.append(defaults.get(axis, 0.0))
                continue
            ids.append(curve)
            components.append(_keys(records_of[curve]))
        out.setdefault((joint, channel), []).append(Channel(node, ids, components))
    return out


def _defaults(node: Record) -> dict[str, float]:
    props = node.child("Properties70")
    out = {}
    for p in props.children if props else []:
        name = text(p.value(0))
        if name.startswith("d|") and len(p.values) > 4:
            out[name[2:]] = float(p.value(4))
    return out


def _keys(curve: Record) -> tuple[np.ndarray, np.ndarray]:
    time = curve.child("KeyTime")
    value = curve.child("KeyValueFloat")
    t = np.asarray(time.value(), dtype=np.int64) / KTIME if time else np.zeros(0)
    v = np.asarray(value.value(), dtype=np.float64) if value else np.zeros(0)
    return t, v[: len(t)]
