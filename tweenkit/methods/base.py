"""The interface every in-betweening method implements."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tweenkit.core.clip import Skeleton


@dataclass
class Keyframes:
    """The known poses a method fills between.

    times : (K,) float64 seconds, strictly increasing.
    rotations : (K, J, 4) local quaternions; positions : (K, J, 3) local translations.
    mask, position_mask : (K, J) bool or None: which keys are each joint's own, for its
        rotation and for its translation (formats such as glTF key joints and channels at
        different times; a value at another channel's key is sampled from its own curve).
        None: every key is every joint's.
    """

    skeleton: Skeleton
    times: np.ndarray
    rotations: np.ndarray
    positions: np.ndarray
    mask: np.ndarray | None = None
    position_mask: np.ndarray | None = None

    def joint_groups(self, mask: np.ndarray | None) -> list[tuple[list[int], Keyframes]]:
        """Joints grouped by their own key times in ``mask``, each with the keyframes of just those joints and times."""
        if mask is None or mask.all():
            return [(list(range(self.rotations.shape[1])), self)]
        groups: dict[bytes, list[int]] = {}
        for j in range(mask.shape[1]):
            groups.setdefault(mask[:, j].tobytes(), []).append(j)
        out = []
        for js in groups.values():
            own = mask[:, js[0]]
            out.append((js, Keyframes(self.skeleton, self.times[own], self.rotations[own][:, js], self.positions[own][:, js])))
        return out


def on_own_keys(fill):
    """Decorates a baseline's ``fill``: each joint's rotation and translation are filled from their own keys
    only. ``dtype`` is the result's float type (float32 where the result is only a starting point)."""

    @functools.wraps(fill)
    def wrapped(self, keys: Keyframes, times: np.ndarray, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
        if (keys.mask is None or keys.mask.all()) and (keys.position_mask is None or keys.position_mask.all()):
            return fill(self, keys, times, dtype)
        J = keys.rotations.shape[1]
        rot, pos = np.empty((len(times), J, 4), dtype), np.empty((len(times), J, 3), dtype)
        for js, own in keys.joint_groups(keys.mask):
            rot[:, js] = fill(self, own, times, dtype)[0]
        for js, own in keys.joint_groups(keys.position_mask):
            pos[:, js] = fill(self, own, times, dtype)[1]
        return rot, pos

    return wrapped


class Method(Protocol):
    """Fills the frames at ``times`` (T,) from ``keys``; returns rotations (T, J, 4), positions (T, J, 3).

    ``needs_lafan1`` says whether the method works on the LaFAN1 skeleton only (the
    pipeline then retargets there and back; such a method may name an ``unmapped`` baseline
    for the source joints LaFAN1 lacks, SLERP if not). ``floor`` says whether the pipeline keeps
    generated feet at or above the lowest the keys put them (:func:`tweenkit.methods.foot_lock.keep_above_keys`).
    """

    name: str
    needs_lafan1: bool
    floor: bool

    def fill(self, keys: Keyframes, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
