"""What a clip carries besides its poses: the typed contract between readers, the pipeline and writers.

``ClipMeta`` replaces a free-form dict: every field a reader may set and a writer or the
pipeline may read is named here, with what it means.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class BvhLayout:
    """How a BVH file lays a clip out, so that writing it back reproduces every value.

    channels : per joint, its CHANNELS names in file order.
    frame_time : the ``Frame Time:`` text as the file wrote it.
    euler_reference : (T, J, 3) degrees, the angles as read (in each joint's channel order),
        or after a completion the keys' angles interpolated between them (a
        ``timeline.BetweenKeys``, sliced by frames like an array); the writer stays near them.
    euler_wrapped : every angle of the file lies in [-180, 180] (written the same way).
    euler_start : (J, 3) the first frame's angles, to start unwrapped angles at the same turn.
    """

    channels: list[list[str]]
    frame_time: str | None = None
    euler_reference: np.ndarray | None = None
    euler_wrapped: bool = False
    euler_start: np.ndarray | None = None

    def reference(self, frames: int, joints: int) -> np.ndarray | None:
        """``euler_reference`` when it fits a clip of ``frames`` x ``joints``, else None."""
        ref = self.euler_reference
        return ref if ref is not None and ref.shape == (frames, joints, 3) else None

    def replace(self, **changes: Any) -> BvhLayout:
        return dataclasses.replace(self, **changes)

    def to_json(self) -> dict:
        """The layout as plain JSON data (without the per-frame angles), for formats that carry it along."""
        start = self.euler_start
        return {
            "channels": self.channels,
            "frame_time": self.frame_time,
            "euler_wrapped": self.euler_wrapped,
            "euler_start": None if start is None else np.asarray(start).tolist(),
        }

    @classmethod
    def from_json(cls, data: Any, joints: int, angles: np.ndarray | None = None) -> BvhLayout | None:
        """A layout from :meth:`to_json`'s data (None when it does not fit ``joints``), with the angles
        a format stored beside it when they fit too."""
        if not isinstance(data, dict) or not isinstance(data.get("channels"), list) or len(data["channels"]) != joints:
            return None
        start = data.get("euler_start")
        start = np.asarray(start, dtype=np.float64) if start is not None and np.shape(start) == (joints, 3) else None
        frame_time = data.get("frame_time")
        layout = cls(
            [list(map(str, c)) for c in data["channels"]],
            str(frame_time) if frame_time is not None else None,
            None,
            bool(data.get("euler_wrapped", False)),
            start,
        )
        if angles is not None and angles.ndim == 3 and angles.shape[1:] == (joints, 3):
            layout.euler_reference = np.asarray(angles, dtype=np.float64)
        return layout


@dataclass
class KeyMask:
    """Which frames are each joint's own keys, per channel: (T, J) bool each (glTF keys channels apart)."""

    rotation: np.ndarray
    translation: np.ndarray

    def of(self, channel: str) -> np.ndarray:
        return self.rotation if channel == "rotation" else self.translation


@dataclass
class ClipMeta:
    """What a clip carries besides its poses.

    name : the clip's name in its file (glTF animation, USD SkelAnimation), if any.
    keyed : every frame is a key (USD time samples, glTF sampler keys): completing needs no key option.
    default_fps : the rate to sample a keyed clip at when the user gives none (USD: timeCodesPerSecond).
    key_mask : per channel, which frames are each joint's own keys (None: every frame is every joint's).
    bvh : the BVH layout a clip read from BVH (or carried through USD/glTF) keeps.
    retarget_map : the name of the retarget map a LaFAN1 clip was made with.
    up : "Y" where the format fixes the vertical axis (glTF by its spec, USD turned Y up on
        reading, LaFAN1); None where the file does not say (BVH): the retarget map does.
    """

    name: str | None = None
    keyed: bool = False
    default_fps: float | None = None
    key_mask: KeyMask | None = None
    bvh: BvhLayout | None = None
    retarget_map: str | None = None
    up: str | None = None

    def replace(self, **changes: Any) -> ClipMeta:
        return dataclasses.replace(self, **changes)

    def frames(self, index: np.ndarray | slice) -> ClipMeta:
        """The per-frame parts (key masks, BVH angles) cut to the selected frames."""
        mask = KeyMask(self.key_mask.rotation[index], self.key_mask.translation[index]) if self.key_mask else None
        bvh = self.bvh
        if bvh is not None and bvh.euler_reference is not None:
            bvh = bvh.replace(euler_reference=bvh.euler_reference[index])
        return self.replace(key_mask=mask, bvh=bvh)
