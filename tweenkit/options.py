"""How to complete a clip, declared once: :class:`CompletionOptions`, and the fields users set it with.

The CLI's ``complete`` options, the HTTP API's form fields and the generator's request take their
names, types, defaults and help from :data:`FIELDS`; each builds a :class:`CompletionOptions`
(validated here, in one place) and passes it down to :mod:`tweenkit.pipeline`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from tweenkit.core.keys import KeySpec, parse_keys
from tweenkit.errors import UsageError
from tweenkit.methods import AUTO, DEFAULT_METHOD, METHOD_NAMES, check_method
from tweenkit.retarget import named_map

RUNTIMES = ("onnx", "torch")


class Field(NamedTuple):
    """One option as users set it: its type and default, the CLI flag, and its help."""

    type: Any
    default: Any
    flag: str
    help: str


# The options a request may set (CLI, HTTP form, generator): name -> Field. Server-wide settings
# (the checkpoint, the runtime) and file settings (report paths, formats' options) are not here.
FIELDS: dict[str, Field] = {
    "method": Field(
        str | None,
        None,
        "--method",
        f"{', '.join(n for n in METHOD_NAMES if n != AUTO)}, or auto: whichever of twtr (where a retarget map fits), cubic and slerp fills the clip's own held-out keys best. Default: {DEFAULT_METHOD}.",
    ),
    "keys": Field(
        str | None,
        None,
        "--keys",
        "Key frame indices, e.g. 0,15,30 (USD/glTF: every sample is a key unless this says otherwise).",
    ),
    "every": Field(int | None, None, "--every", "Every Nth frame is a key, plus the last."),
    "context": Field(int | None, None, "--context", "Benchmark style: K context keys ..."),
    "gap": Field(int | None, None, "--gap", "... then G unknown frames and one target key, repeated."),
    "fps": Field(
        float | None,
        None,
        "--fps",
        "Resample: output at F frames per second over the key range; with no key option every input frame is a key (USD default: the stage's rate; glTF: 30).",
    ),
    "smooth": Field(int, 0, "--smooth", "Moving-average window (frames) applied to generated frames; keys stay exact."),
    "foot_lock": Field(
        bool,
        False,
        "--foot-lock",
        "Hold feet that rest on the ground in place between keys (leg IK on the retarget map's legs); keys stay exact.",
    ),
    "map": Field(
        str | None,
        None,
        "--map",
        "Retarget map name, TOML path, or 'auto' (found from the skeleton's shape). Default: detected from the joint names, else from the shape.",
    ),
}


@dataclass(frozen=True)
class CompletionOptions:
    """How to complete a clip. ``keys``: which frames are keys; ``method``: a name of
    :data:`tweenkit.methods.METHOD_NAMES`; ``map_choice``: the retarget map (a name, a TOML path or
    ``auto``; None: detected); ``fps``: resample; ``smooth``: a moving-average window over generated
    frames; ``foot_lock``: hold planted feet; ``stats``: a JSON file of position statistics for L2P;
    ``checkpoint``/``runtime``: TWTR's model and what runs it. Invalid values raise UsageError."""

    keys: KeySpec = field(default_factory=KeySpec)
    method: str = DEFAULT_METHOD
    map_choice: str | Path | None = None
    fps: float | None = None
    smooth: int = 0
    foot_lock: bool = False
    stats: str | Path | None = None
    checkpoint: str | Path | None = None
    runtime: str = "onnx"

    def __post_init__(self) -> None:
        check_method(self.method)
        if self.fps is not None and not (math.isfinite(self.fps) and self.fps > 0):
            raise UsageError("--fps must be a positive number")
        if self.smooth < 0:
            raise UsageError("--smooth must be 0 (off) or a window of frames")
        if self.runtime not in RUNTIMES:
            raise UsageError(f"unknown runtime {self.runtime!r} (choose from {', '.join(RUNTIMES)})")
        if self.map_choice not in (None, "auto"):
            named_map(self.map_choice)  # said before any file is read: a misspelt map is not ignored
        if self.checkpoint is not None and not Path(self.checkpoint).exists():
            raise UsageError("--checkpoint: no such checkpoint", self.checkpoint)

    @classmethod
    def from_fields(
        cls,
        method: str | None = None,
        keys: str | list[int] | None = None,
        every: int | None = None,
        context: int | None = None,
        gap: int | None = None,
        map: str | None = None,
        **rest: Any,
    ) -> CompletionOptions:
        """From the values of :data:`FIELDS` as users give them (``keys`` as text or a list), plus any
        other field of the class (``fps``, ``smooth``, ``checkpoint`` ...)."""
        check_method(method)  # the method is the first thing a user chooses: said before the keys
        key_list = parse_keys(keys) if isinstance(keys, str) else keys
        spec = KeySpec(key_list if key_list else None, every, context, gap)
        return cls(keys=spec, method=method or DEFAULT_METHOD, map_choice=map, **rest)
