"""Training-time augmentation of LaFAN1 windows, so the model learns motion, not one dataset's rig.

All functions take and return batches ``rot (B, T, J, 4)`` local quaternions and
``root (B, T, 3)`` root positions (cm), numpy only.

* :func:`mirror`: left and right swapped, reflected across the lateral (X) plane, in the
  canonical T-pose terms of :mod:`tweenkit.retarget.twist` (``D = G Rt^-1``), so the
  mirrored clip is a valid clip on the same skeleton with the same conventions.
* :func:`retime`: the same motion played 0.8-1.25x as fast (SLERP between frames), and with
  :func:`warped_offsets` at a speed that rises and falls along the window (motions other than
  the ten actions speed up and slow down within a gap: dances, punches).
* :func:`splice`: one window's upper body (the Spine's subtree) on another's legs and root, so
  the model sees arms and torso doing something else than the legs (a boxer's guard on a
  walk), which the ten actions rarely show.
* :func:`scale_root`: the root path scaled, as a character with other proportions would
  leave it after retargeting (hip height ratio).
* :func:`posture`: the same motion with another carriage: every joint turned by a small random
  constant and the legs crouched in the sagittal plane (thigh forward, knee back twice as far,
  the feet keeping their orientation), the hips lowered as far as the feet rose; other
  characters' clips sit lower and hold their limbs otherwise than the ten Bandai-Namco actions
  (``docs/benchmarks.md``).
* :func:`reverse`: the window played backwards.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Skeleton, forward_kinematics

TPOSE_JSON = Path(__file__).parent.parent / "data" / "lafan1_tpose.json"
_REFLECT = np.array([1.0, 1.0, -1.0, -1.0])  # M R M for the reflection x -> -x, as a quaternion (w, x, -y, -z)


@dataclass
class Augment:
    """Probabilities and ranges of each augmentation (``[augment]`` in a training config)."""

    mirror: float = 0.5  # probability of each
    retime: float = 0.5
    scale_root: float = 0.3
    speeds: tuple[float, float] = (0.8, 1.25)  # retimed: this many times as fast, uniform
    scales: tuple[float, float] = (0.92, 1.08)  # root paths scaled by, uniform
    posture: float = 0.0
    crouch: tuple[float, float] = (0.0, 25.0)  # thigh flexion, degrees, uniform (the knee bends twice as far)
    jitter: float = 5.0  # standard deviation of each joint's constant turn, degrees, per axis
    reverse: float = 0.0
    warp: float = 0.0  # probability that a retimed batch's speed also varies along the window
    warp_range: tuple[float, float] = (0.1, 0.4)  # amplitude of the log speed's swing, uniform
    splice: float = 0.0  # probability of each window getting another window's upper body


def mirror_pairs(names: list[str]) -> np.ndarray:
    """(J,) index of each joint's mirror joint (Left* <-> Right*, others themselves)."""
    index = {n: i for i, n in enumerate(names)}
    swap = {"Left": "Right", "Right": "Left"}
    out = np.arange(len(names))
    for i, n in enumerate(names):
        for a, b in swap.items():
            if n.startswith(a) and b + n[len(a) :] in index:
                out[i] = index[b + n[len(a) :]]
    return out


@functools.cache
def lafan1_tpose() -> np.ndarray:
    """(J, 4) the canonical T-pose global rotations of the LaFAN1 skeleton, as ``tweenkit.retarget``
    solves them (kept in the package's data so that inference can mirror without retargeting)."""
    return np.array(json.loads(TPOSE_JSON.read_text())["rotations"])


def mirror(rot: np.ndarray, root: np.ndarray, skeleton: Skeleton, tpose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mirror image of each window: ``tpose (J, 4)`` are the canonical T-pose global rotations.
    With D = G T^-1 (the turn from the T-pose) and D' = R(D of the joint's pair), R the reflection
    across X, each local rotation is L'_j = [T_parent^-1 R(T_pair's parent)] R(L_pair) [R(T_pair^-1) T_j]:
    two products a joint, no kinematics (the pairs' parents are each other's, as LaFAN1's are)."""
    pairs = mirror_pairs(skeleton.names)
    parents = skeleton.parents
    ident = np.broadcast_to(quat.IDENTITY, tpose.shape)
    t_par = np.where((parents >= 0)[:, None], tpose[np.maximum(parents, 0)], ident)
    t_pair_par = np.where((parents[pairs] >= 0)[:, None], tpose[np.maximum(parents[pairs], 0)], ident)
    before = quat.mul(quat.conj(t_par), t_pair_par * _REFLECT)
    after = quat.mul(quat.conj(tpose[pairs]) * _REFLECT, tpose)
    local = quat.mul(before, quat.mul(rot[..., pairs, :] * _REFLECT, after))
    return quat.make_continuous(local, axis=1), root * np.array([-1.0, 1.0, 1.0])


def warped_offsets(length: int, speed: float, amplitude: float, cycles: float, phase: float) -> np.ndarray:
    """Source-frame offsets (length,) of a window played at ``speed`` x exp(``amplitude`` sin(...)),
    the sine going through ``cycles`` periods over the window from ``phase``."""
    u = np.arange(length - 1) / max(length - 1, 1)
    step = speed * np.exp(amplitude * np.sin(2.0 * np.pi * cycles * u + phase))
    return np.r_[0.0, np.cumsum(step)]


def retime(rot: np.ndarray, root: np.ndarray, start: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The frames at source offsets ``offsets (T,)`` from ``start (B,)`` (``np.arange(T) * speed`` for
    a constant speed): from (N, J, 4) / (N, 3) arrays, SLERP between frames."""
    t = start[:, None] + offsets[None]
    i0 = np.floor(t).astype(np.int64)
    i1 = np.minimum(i0 + 1, len(rot) - 1)
    a = (t - i0)[..., None]
    q = quat.slerp(rot[i0], rot[i1], np.broadcast_to(a, rot[i0].shape[:-1]))
    return q, root[i0] + a * (root[i1] - root[i0])


def scale_root(root: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """Root paths scaled by ``factor (B,)`` about the ground under their first frame."""
    base = root[:, :1] * np.array([1.0, 0.0, 1.0])
    return base + (root - base) * factor[:, None, None]


_FEET = ("LeftFoot", "LeftToe", "RightFoot", "RightToe")
_CROUCH = {"UpLeg": -1.0, "Leg": 2.0}  # turns about the lateral axis, in units of the thigh's
_LEFT = np.array([1.0, 0.0, 0.0])  # the canonical T-pose faces +Z, its left along +X (the axis mirror reflects)


def posture(
    rot: np.ndarray, root: np.ndarray, skeleton: Skeleton, tpose: np.ndarray, crouch: np.ndarray, jitter: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each window ``b`` with every joint but the root turned by the rotation vector ``jitter[b, j]``
    (degrees), then crouched by ``crouch[b]`` degrees of thigh flexion (the knee twice as far back,
    the feet keeping their global orientation), its root lowered as far as its feet rose (on the
    mean over the window of the lower foot's height)."""
    B, J = len(rot), len(skeleton.names)
    parents = skeleton.parents
    angle = np.zeros((B, J))
    for i, n in enumerate(skeleton.names):
        for part, k in _CROUCH.items():
            if n in ("Left" + part, "Right" + part):
                angle[:, i] = k * np.radians(crouch)
    lateral = quat.rotate(quat.conj(tpose), np.broadcast_to(_LEFT, (J, 3)))  # in each joint's own T-pose frame
    turn = quat.from_axis_angle(np.broadcast_to(lateral, (B, J, 3)), angle)
    v = np.radians(jitter)
    size = np.linalg.norm(v, axis=-1)
    jit = quat.from_axis_angle(v / np.maximum(size, 1e-12)[..., None], size)
    jit[:, 0] = [1.0, 0.0, 0.0, 0.0]
    offsets = np.broadcast_to(skeleton.offsets, rot.shape[:-1] + (3,)).copy()
    offsets[:, :, 0] = 0.0
    jittered = quat.mul(rot, jit[:, None])
    held, _ = forward_kinematics(jittered, offsets, parents)
    out = quat.mul(jittered, turn[:, None])
    bent, _ = forward_kinematics(out, offsets, parents)
    for foot in ("LeftFoot", "RightFoot"):
        f = skeleton.names.index(foot)
        out[:, :, f] = quat.mul(quat.conj(bent[:, :, parents[f]]), held[:, :, f])
    feet = [skeleton.names.index(n) for n in _FEET]
    _, before = forward_kinematics(rot, offsets, parents)
    _, after = forward_kinematics(out, offsets, parents)
    rise = after[:, :, feet, 1].min(-1).mean(-1) - before[:, :, feet, 1].min(-1).mean(-1)
    return out, root - rise[:, None, None] * np.array([0.0, 1.0, 0.0])


def upper_body(skeleton: Skeleton, top: str = "Spine") -> np.ndarray:
    """(J,) mask of ``top`` and every joint below it."""
    mask = np.zeros(len(skeleton.names), dtype=bool)
    for j, parent in enumerate(skeleton.parents):  # parents come before their children
        mask[j] = skeleton.names[j] == top or (parent >= 0 and mask[parent])
    return mask


def splice(rot: np.ndarray, donor: np.ndarray, joints: np.ndarray, which: np.ndarray) -> np.ndarray:
    """The windows ``which (B,)`` with the local rotations of ``joints (J,)`` taken from ``donor``."""
    return np.where((which[:, None, None] & joints[None, None, :])[..., None], donor, rot)


def reverse(rot: np.ndarray, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The windows played backwards."""
    return rot[:, ::-1].copy(), root[:, ::-1].copy()
