"""Training-time augmentation of LaFAN1 windows, so the model learns motion, not one dataset's rig.

All functions take and return batches ``rot (B, T, J, 4)`` local quaternions and
``root (B, T, 3)`` root positions (cm), numpy only.

* :func:`mirror`: left and right swapped, reflected across the lateral (X) plane, in the
  canonical T-pose terms of :mod:`tweenkit.retarget.twist` (``D = G Rt^-1``), so the
  mirrored clip is a valid clip on the same skeleton with the same conventions.
* :func:`retime`: the same motion played 0.8-1.25x as fast (SLERP between frames).
* :func:`scale_root`: the root path scaled, as a character with other proportions would
  leave it after retargeting (hip height ratio).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit import quat
from tweenkit.clip import Skeleton, forward_kinematics, inverse_kinematics

_REFLECT = np.array([1.0, 1.0, -1.0, -1.0])  # M R M for the reflection x -> -x, as a quaternion (w, x, -y, -z)


@dataclass
class Augment:
    """Probabilities and ranges of each augmentation (``[augment]`` in a training config)."""

    mirror: float = 0.5  # probability of each
    retime: float = 0.5
    scale_root: float = 0.3
    speeds: tuple[float, float] = (0.8, 1.25)  # retimed: this many times as fast, uniform
    scales: tuple[float, float] = (0.92, 1.08)  # root paths scaled by, uniform


def mirror_pairs(names: list[str]) -> np.ndarray:
    """(J,) index of each joint's mirror joint (Left* <-> Right*, others themselves)."""
    index = {n: i for i, n in enumerate(names)}
    swap = {"Left": "Right", "Right": "Left"}
    out = np.arange(len(names))
    for i, n in enumerate(names):
        for a, b in swap.items():
            if n.startswith(a) and b + n[len(a):] in index:
                out[i] = index[b + n[len(a):]]
    return out


def mirror(rot: np.ndarray, root: np.ndarray, skeleton: Skeleton, tpose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mirror image of each window: ``tpose (J, 4)`` are the canonical T-pose global rotations."""
    pairs = mirror_pairs(skeleton.names)
    g, _ = forward_kinematics(rot, np.zeros(rot.shape[:-1] + (3,)), skeleton.parents)
    d = quat.mul(g, quat.conj(tpose))
    d = d[..., pairs, :] * _REFLECT
    local, _ = inverse_kinematics(quat.mul(d, tpose), np.zeros(rot.shape[:-1] + (3,)), skeleton.parents)
    return quat.make_continuous(local, axis=1), root * np.array([-1.0, 1.0, 1.0])


def retime(rot: np.ndarray, root: np.ndarray, start: np.ndarray, speed: float, length: int) -> tuple[np.ndarray, np.ndarray]:
    """``length`` frames from ``start (B,)`` at ``speed`` source frames per frame: from (N, J, 4) / (N, 3) arrays."""
    t = start[:, None] + np.arange(length)[None] * speed
    i0 = np.floor(t).astype(np.int64)
    i1 = np.minimum(i0 + 1, len(rot) - 1)
    a = (t - i0)[..., None]
    q = quat.slerp(rot[i0], rot[i1], np.broadcast_to(a, rot[i0].shape[:-1]))
    return q, root[i0] + a * (root[i1] - root[i0])


def scale_root(root: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """Root paths scaled by ``factor (B,)`` about the ground under their first frame."""
    base = root[:, :1] * np.array([1.0, 0.0, 1.0])
    return base + (root - base) * factor[:, None, None]
