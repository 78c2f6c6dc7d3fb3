"""FBX's definition of a node's local transform, both ways.

FBX composes a node's local matrix as ``T Roff Rp Rpre R Rpost^-1 Rp^-1 Soff Sp S Sp^-1``:
translation, rotation offset and pivot, pre-rotation, the animated Euler rotation (in the
node's rotation order), post-rotation, then the scaling offset, pivot and scale. Its rotation
is ``Q = Rpre R Rpost^-1`` and its translation ``T + Roff + Rp + Q (Soff + Sp - Rp - S Sp)``.
Pre/post-rotations are XYZ Euler angles whatever the node's order.
"""

from __future__ import annotations

import numpy as np

from tweenkit.core import quat

PIVOTS = ("RotationOffset", "RotationPivot", "ScalingOffset", "ScalingPivot")


def euler_quat(angles: np.ndarray, order: str) -> np.ndarray:
    """FBX Euler angles (..., 3) in degrees, (x, y, z) as stored, for an FBX rotation order
    ("XYZ": X applied first, so R = Rz Ry Rx)."""
    intrinsic = order[::-1]
    return quat.from_euler(np.asarray(angles)[..., ["XYZ".index(a) for a in intrinsic]], intrinsic)


def quat_euler(q: np.ndarray, order: str) -> np.ndarray:
    """(T, ..., 4) rotations to FBX Euler angles (T, ..., 3) in degrees, unwrapped along time so that
    linear keys between frames take the short way."""
    intrinsic = order[::-1]
    listed = np.unwrap(quat.to_euler(q, intrinsic), period=360.0, axis=0)
    out = np.empty_like(listed)
    out[..., ["XYZ".index(a) for a in intrinsic]] = listed
    return out


def _inner(pivots: dict[str, np.ndarray], scale: np.ndarray) -> np.ndarray:
    return pivots["ScalingOffset"] + pivots["ScalingPivot"] - pivots["RotationPivot"] - scale * pivots["ScalingPivot"]


def local_transform(
    lcl_t: np.ndarray,
    lcl_r: np.ndarray,
    lcl_s: np.ndarray,
    order: str,
    pre: np.ndarray,
    post: np.ndarray,
    pivots: dict[str, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """One node's (T, 3) translation and (T, 4) rotation from its Lcl values at T times (Euler
    degrees); ``pre``/``post`` (3,) degrees, ``pivots`` name -> (3,)."""
    q = quat.mul(quat.mul(euler_quat(pre, "XYZ"), euler_quat(lcl_r, order)), quat.conj(euler_quat(post, "XYZ")))
    t = lcl_t + pivots["RotationOffset"] + pivots["RotationPivot"] + quat.rotate(q, _inner(pivots, lcl_s))
    return t, q


def lcl_values(
    translation: np.ndarray,
    rotation: np.ndarray,
    scale: np.ndarray,
    order: str,
    pre: np.ndarray,
    post: np.ndarray,
    pivots: dict[str, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`local_transform`: the Lcl Translation and Lcl Rotation (degrees, unwrapped
    along time) that give one node's (T, 3) translation and (T, 4) rotation at scale (T, 3)."""
    r = quat.mul(quat.mul(quat.conj(euler_quat(pre, "XYZ")), rotation), euler_quat(post, "XYZ"))
    t = translation - pivots["RotationOffset"] - pivots["RotationPivot"] - quat.rotate(rotation, _inner(pivots, scale))
    return t, quat_euler(r, order)
