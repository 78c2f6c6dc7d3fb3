"""The Document: what a format reader hands the pipeline and a writer takes back."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tweenkit.core.clip import Clip
from tweenkit.errors import FormatError, UsageError


@dataclass
class Document:
    """The clips a file holds and what its writer needs to write it back.

    format : the reading module's name ("bvh", "usd", "gltf"); "clip" for a document made in memory.
    source : that module's handle on the file (a stage path, a parsed glTF), for rewriting it.
    info : choices made while reading (which skeleton, which animations), for the report.
    character : where the file has a skinned mesh, a function giving it as a format-neutral
        :class:`tweenkit.formats.character.Character` (read when another format's writer asks).
    """

    path: Path | None
    format: str
    clips: list[Clip]
    source: Any = None
    info: dict[str, Any] = field(default_factory=dict)
    character: Callable[[], Any] | None = None

    def with_clips(self, clips: list[Clip]) -> Document:
        return dataclasses.replace(self, clips=list(clips))

    def single(self, path: Path) -> Clip:
        """The one clip of a document, for writing a format that holds one (``path``: the output)."""
        if len(self.clips) != 1:
            names = ", ".join(c.meta.name or "?" for c in self.clips)
            raise FormatError(
                f"{self.path or 'the input'} holds {len(self.clips)} clips ({names}) and {path.suffix} holds one: pick one with --animation or --first",
                path,
            )
        return self.clips[0]


def pick_animations(names: list[str | None], animation: str | None, first: bool, path: Path) -> list[int]:
    """The indices of the animations to read: all, the first (``first``), or the one named or
    numbered by ``animation`` (``--animation NAME|INDEX``)."""
    if not names:
        raise FormatError("no animation in this file (nothing to complete)", path)
    if animation is None:
        return [0] if first else list(range(len(names)))
    if animation in names:
        return [names.index(animation)]
    if animation.isdigit() and int(animation) < len(names):
        return [int(animation)]
    shown = ", ".join(n or str(i) for i, n in enumerate(names))
    raise UsageError(f"no animation {animation!r} (animations: {shown})", path)
