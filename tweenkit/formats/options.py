"""The formats' reading and writing choices, typed (the CLI's format options map onto these)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class _Options:
    def given(self) -> dict[str, Any]:
        """The choices actually made (not None or False), as keyword arguments for a reader or writer."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) not in (None, False)}


@dataclass(frozen=True)
class ReadOptions(_Options):
    """skeleton: USD Skeleton prim path; world: USD, read the Skeleton in world space (its prims'
    placement baked in); animation: glTF animation or FBX stack, name or index; first: only the
    first glTF animation or FBX stack; skin: glTF skin index."""

    skeleton: str | None = None
    world: bool = False
    animation: str | None = None
    first: bool = False
    skin: int | None = None


@dataclass(frozen=True)
class WriteOptions(_Options):
    """new_animation: USD, author a new SkelAnimation of this name; as_layer: USD, write an override
    layer; keep_original: glTF, keep the source animation and add the result beside it."""

    new_animation: str | None = None
    as_layer: bool = False
    keep_original: bool = False
