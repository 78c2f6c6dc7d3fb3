"""The interpolation baselines: zero velocity, LERP, SLERP and cubic, vectorised over frames and joints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.core import hermite, quat
from tweenkit.core.timeline import blocks, segments
from tweenkit.methods.base import Keyframes, on_own_keys


def _lerp_positions(keys: Keyframes, i: np.ndarray, a: np.ndarray) -> np.ndarray:
    if len(keys.times) < 2:
        return np.repeat(keys.positions[:1], len(i), axis=0)
    p0, p1 = keys.positions[i], keys.positions[i + 1]
    return p0 + a[:, None, None] * (p1 - p0)


@dataclass
class ZeroVelocity:
    """Hold the last key until the next one (the first key before it)."""

    name: str = "zerovel"
    needs_lafan1: bool = False
    floor: bool = False

    @on_own_keys
    def fill(self, keys: Keyframes, times: np.ndarray, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
        last = np.clip(np.searchsorted(keys.times, times + 1e-9, side="right") - 1, 0, len(keys.times) - 1)
        return keys.rotations[last].astype(dtype), keys.positions[last].astype(dtype)


class _Blending:
    """Shared by LERP and SLERP: linear translations, rotations blended by ``blend``."""

    def blend(self, q0: np.ndarray, q1: np.ndarray, a: np.ndarray) -> np.ndarray:  # (T, J, 4), (T, J)
        raise NotImplementedError

    @on_own_keys
    def fill(self, keys: Keyframes, times: np.ndarray, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
        i, a = segments(keys.times, times)
        if len(keys.times) < 2:
            return np.repeat(keys.rotations[:1], len(times), axis=0).astype(dtype), _lerp_positions(keys, i, a).astype(dtype)
        J = keys.rotations.shape[1]
        rot, pos = np.empty((len(times), J, 4), dtype), np.empty((len(times), J, 3), dtype)
        for b in blocks(len(times)):  # a block at a time: a long clip's temporaries stay small
            weights = np.broadcast_to(a[b, None], (len(a[b]), J))
            rot[b] = self.blend(keys.rotations[i[b]], keys.rotations[i[b] + 1], weights)
            pos[b] = _lerp_positions(keys, i[b], a[b])
        return rot, pos


@dataclass
class Lerp(_Blending):
    """Translations and quaternion components linear (sign-aligned), renormalised."""

    name: str = "lerp"
    needs_lafan1: bool = False
    floor: bool = False

    def blend(self, q0: np.ndarray, q1: np.ndarray, a: np.ndarray) -> np.ndarray:
        q1 = np.where(quat.dot(q0, q1, keepdims=True) < 0.0, -q1, q1)
        return quat.normalize(q0 + a[..., None] * (q1 - q0))


@dataclass
class Slerp(_Blending):
    """Translations linear; each joint's rotation spherically interpolated on the shortest path."""

    name: str = "slerp"
    needs_lafan1: bool = False
    floor: bool = False

    def blend(self, q0: np.ndarray, q1: np.ndarray, a: np.ndarray) -> np.ndarray:
        return quat.slerp(q0, q1, a)


@dataclass
class Cubic:
    """Rotations and translations on cubic Hermite curves through the keys (Bessel tangents,
    bounded beside held poses: :mod:`tweenkit.core.hermite`): SLERP's path bent to carry each key's
    velocity through it. ``bounded=False``: Bessel's tangents as they are (TWTR's input curves)."""

    name: str = "cubic"
    needs_lafan1: bool = False
    floor: bool = False
    bounded: bool = True

    @on_own_keys
    def fill(self, keys: Keyframes, times: np.ndarray, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
        K = len(keys.times)
        if K < 2:
            return Slerp().fill(keys, times, dtype)
        i, a = segments(keys.times, times)
        J = keys.rotations.shape[1]
        rot, pos = np.empty((len(times), J, 4), dtype), np.empty((len(times), J, 3), dtype)
        for b in blocks(len(times)):
            lo = int(i[b].min()) if len(i[b]) else 0
            g = np.arange(lo, int(i[b].max(initial=lo)) + 1)  # the gaps the block's frames are in
            idx = (np.maximum(g - 1, 0), g, g + 1, np.minimum(g + 2, K - 1))
            ts = tuple(keys.times[k] for k in idx)
            has, gap = (g > 0, g + 2 < K), i[b] - lo
            rot[b] = hermite.cubic_quat(tuple(keys.rotations[k] for k in idx), ts, a[b], *has, gap, bounded=self.bounded)
            pos[b] = hermite.cubic(tuple(keys.positions[k] for k in idx), ts, a[b], *has, gap, bounded=self.bounded)
        return rot, pos
