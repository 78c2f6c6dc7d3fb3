"""Builders of the FBX records a writer makes: Properties70 entries, objects, connections and ids."""

from __future__ import annotations

import itertools

from tweenkit.formats.fbx_tree import Record


def prop(name: str, kind: str, label: str, flags: str, *values) -> Record:
    """A Properties70 entry; floats are written as doubles, ints as int32, strings as strings, and a
    (type code, value) pair as it is (``("L", ktime)``)."""

    def typed(v):
        if isinstance(v, tuple):
            return v
        if isinstance(v, float):
            return ("D", v)
        return ("I", v) if isinstance(v, int) else ("S", v)

    return Record("P", [("S", name), ("S", kind), ("S", label), ("S", flags)] + [typed(v) for v in values])


def obj(kind: str, oid: int, name: str, cls: str, sub: str, children: list[Record]) -> Record:
    """An object record: id, ``name\\x00\\x01Class`` and its subclass, over ``children``."""
    return Record(kind, [("L", oid), ("S", f"{name}\x00\x01{cls}"), ("S", sub)], children)


def connect(kind: str, child: int, parent: int, target: str | None = None) -> Record:
    """A connection: "OO" object to object, "OP" object to a ``target`` property of the parent."""
    values = [("S", kind), ("L", child), ("L", parent)]
    return Record("C", values + ([("S", target)] if target else []))


class Ids:
    """Fresh object ids, counting up from ``start``."""

    def __init__(self, start: int):
        self._next = itertools.count(start)

    def __call__(self) -> int:
        return next(self._next)
