"""Quaternions: the one convention used everywhere in tweenkit.

Convention
----------
* A quaternion is an array ``(..., 4)`` ordered ``(w, x, y, z)``: scalar first.
* Hamilton product; rotations are *active* and act on column vectors:
  ``rotate(q, v) = q * (0, v) * conj(q)``.
* Composition reads right to left: ``mul(a, b)`` applies ``b`` first, then ``a``.
  A joint's global rotation is ``mul(global[parent], local[joint])``.
* Unit length is kept by every producer (readers, interpolators, the model's output).

The core operations (``mul``, ``conj``, ``rotate``, ``normalize``) are written with
elementwise arithmetic only, so the same function serves numpy arrays and torch tensors;
torch is never imported here. Conversions to and from Euler angles and matrices are closed
forms, numpy only.
"""

from __future__ import annotations

from typing import Any

import numpy as np

Array = Any  # numpy.ndarray or torch.Tensor

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _stack(parts: list, like: Array) -> Array:
    if isinstance(like, np.ndarray) or np.isscalar(like):
        out = np.empty(np.broadcast(*parts).shape + (len(parts),))
        for i, p in enumerate(parts):
            out[..., i] = p
        return out
    import torch

    return torch.stack(parts, dim=-1)


# The Hamilton product's terms in the order ``mul`` sums them: component k is
# sum_m SIGN[k, m] * a[i] * b[j] with (i, j) = divmod(TERM[k, m], 4).
_TERM = np.array([[0, 5, 10, 15], [1, 4, 11, 14], [2, 7, 8, 13], [3, 6, 9, 12]])
_SIGN = np.array([[1.0, -1.0, -1.0, -1.0], [1.0, 1.0, 1.0, -1.0], [1.0, -1.0, 1.0, 1.0], [1.0, 1.0, -1.0, 1.0]])
SMALL = 256  # quaternions: below this a product is mostly numpy's per-call cost, so it takes fewer calls


def mul(a: Array, b: Array) -> Array:
    """Hamilton product ``a * b`` of ``(..., 4)`` arrays (broadcasting)."""
    if type(a) is np.ndarray and type(b) is np.ndarray and max(a.size, b.size) <= 4 * SMALL:
        return _mul_small(a, b)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return _stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        a if not np.isscalar(a) else b,
    )


def _mul_small(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`mul` of small numpy arrays in a handful of calls: all 16 products at once, then the
    same sums in the same order (the same bits; float64 out, as :func:`_stack` gives)."""
    p = a[..., :, None] * b[..., None, :]
    t = p.reshape(p.shape[:-2] + (16,))[..., _TERM] * _SIGN.astype(p.dtype, copy=False)
    return (t[..., 0] + t[..., 1] + t[..., 2] + t[..., 3]).astype(np.float64, copy=False)


def dot(a: np.ndarray, b: np.ndarray, keepdims: bool = False) -> np.ndarray:
    """Dot products of ``(..., 4)`` quaternions (or any short vectors) along the last axis,
    component by component: the same sums as ``np.sum(a * b, axis=-1)``, bit for bit, without
    numpy's slow reduction over an axis of four."""
    d = a[..., 0] * b[..., 0]
    for i in range(1, max(np.shape(a)[-1], np.shape(b)[-1])):
        d = d + a[..., i] * b[..., i]
    return d[..., None] if keepdims else d


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def conj(q: Array) -> Array:
    """Conjugate, the inverse of a unit quaternion."""
    if isinstance(q, np.ndarray):
        return q * _CONJ
    return _stack([q[..., 0], -q[..., 1], -q[..., 2], -q[..., 3]], q)


def _cross(a: Array, b: Array) -> Array:
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return _stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], a if not np.isscalar(a) else b)


def rotate(q: Array, v: Array) -> Array:
    """Rotate vectors ``v (..., 3)`` by unit quaternions ``q (..., 4)``."""
    w = q[..., 0:1]
    u = q[..., 1:4]
    uv = _cross(u, v)
    return v + 2.0 * (w * uv + _cross(u, uv))


def normalize(q: Array, eps: float = 1e-12) -> Array:
    """Scale to unit length."""
    if type(q).__module__.startswith("torch"):
        return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)
    return q / np.maximum(np.sqrt(dot(q, q, keepdims=True)), eps)


def make_continuous(q: np.ndarray, axis: int = 0, in_place: bool = False) -> np.ndarray:
    """Flip signs along ``axis`` (time) so consecutive quaternions have dot >= 0 (float64 copy,
    or ``in_place`` in ``q`` itself, whatever its float type)."""
    q = np.moveaxis(q if in_place else np.array(q, dtype=np.float64, copy=True), axis, 0)
    if len(q) > 1:
        dots = dot(q[1:], q[:-1])
        flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)
        q[1:] *= flips[..., None]
    return np.moveaxis(q, 0, axis)


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation on the shortest path.

    ``a, b : (..., 4)`` unit quaternions, ``t : (...)`` in [0, 1] broadcasting against
    ``a[..., 0]``. Safe for identical, nearly identical (falls back to normalised LERP)
    and antipodal inputs (``b`` is negated, so the path is the short one).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    cos = dot(a, b, keepdims=True)
    b = np.where(cos < 0.0, -b, b)
    cos = np.abs(cos)
    near = cos > 0.9995
    theta = np.arccos(np.clip(cos, -1.0, 1.0))
    sin_theta = np.sin(theta)
    safe = np.where(near, 1.0, sin_theta)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest rotation taking direction ``u`` to direction ``v`` (both ``(..., 3)``)."""
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    w = 1.0 + np.sum(u * v, axis=-1, keepdims=True)
    xyz = np.cross(u, v)
    # Antipodal: any axis perpendicular to u.
    anti = w[..., 0] < 1e-9
    if np.any(anti):
        alt = np.cross(u, np.array([1.0, 0.0, 0.0]))
        small = np.linalg.norm(alt, axis=-1) < 1e-6
        alt = np.where(small[..., None], np.cross(u, np.array([0.0, 1.0, 0.0])), alt)
        xyz = np.where(anti[..., None], alt, xyz)
        w = np.where(anti[..., None], 0.0, w)
    return normalize(np.concatenate([w, xyz], axis=-1))


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternions turning by ``angle`` (radians, ``(...)``) about unit ``axis`` (``(..., 3)``)."""
    half = 0.5 * np.asarray(angle)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (radians) between unit quaternions, sign-independent."""
    d = mul(conj(a), b)
    v = d[..., 1:]
    return 2.0 * np.arctan2(np.sqrt(dot(v, v)), np.abs(d[..., 0]))


# --- conversions (numpy) -------------------------------------------------------


AXES = {"X": 0, "Y": 1, "Z": 2}


def from_euler(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles ``(..., 3)`` in degrees, in the order they are listed.

    ``order`` is a BVH channel order such as ``"ZXY"``: the rotation is
    ``R = Rz(a0) * Rx(a1) * Ry(a2)``, which is how BVH composes its channels. Closed form
    of the product of the three axis quaternions (three distinct axes).
    """
    i, j, k = (AXES[a] for a in order.upper())
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    half = np.radians(np.asarray(angles_deg, dtype=np.float64)) * 0.5
    c, s = np.cos(half), np.sin(half)
    c1, c2, c3, s1, s2, s3 = c[..., 0], c[..., 1], c[..., 2], s[..., 0], s[..., 1], s[..., 2]
    q = np.empty(half.shape[:-1] + (4,))
    q[..., 0] = c1 * c2 * c3 - sign * s1 * s2 * s3
    q[..., 1 + i] = s1 * c2 * c3 + sign * c1 * s2 * s3
    q[..., 1 + j] = c1 * s2 * c3 - sign * s1 * c2 * s3
    q[..., 1 + k] = c1 * c2 * s3 + sign * s1 * s2 * c3
    return q


def to_euler(q: np.ndarray, order: str, reference: np.ndarray | None = None) -> np.ndarray:
    """Inverse of :func:`from_euler`, in degrees (three distinct axes).

    With ``reference`` (same shape as the result), of the equivalent angle triples
    (the two Tait-Bryan solutions, each shifted by multiples of 360) the one nearest the
    reference is returned, so a file read and written back keeps its own angle values.
    """
    i, j, k = (AXES[a] for a in order.upper())
    sign = 1.0 if (j - i) % 3 == 1 else -1.0  # cyclic orders (XYZ, YZX, ZXY) or not
    q = np.asarray(q, dtype=np.float64)
    sb = np.clip(sign * _matrix_entry(q, i, k), -1.0, 1.0)
    b = np.arcsin(sb)
    a = np.arctan2(-sign * _matrix_entry(q, j, k), _matrix_entry(q, k, k))
    c = np.arctan2(-sign * _matrix_entry(q, i, j), _matrix_entry(q, i, i))
    lock = np.abs(sb) > 1.0 - 1e-12  # gimbal lock: put the whole turn on the first angle
    if np.any(lock):
        a = np.where(lock, np.arctan2(sign * _matrix_entry(q, k, j), _matrix_entry(q, j, j)), a)
        c = np.where(lock, 0.0, c)
    e = np.degrees(np.stack([a, b, c], axis=-1))
    if reference is None:
        return e
    ref = np.asarray(reference, dtype=np.float64)
    alt = np.stack([e[..., 0] + 180.0, 180.0 - e[..., 1], e[..., 2] + 180.0], axis=-1)
    cands = [x + 360.0 * np.round((ref - x) / 360.0) for x in (e, alt)]
    d0 = np.sum((cands[0] - ref) ** 2, axis=-1, keepdims=True)
    d1 = np.sum((cands[1] - ref) ** 2, axis=-1, keepdims=True)
    return np.where(d1 < d0, cands[1], cands[0])


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` to unit quaternions, w >= 0.

    Closed form, each from the largest of 4w^2, 4x^2, 4y^2, 4z^2 (the diagonal's sums), so
    no division is by a small number (scipy's Rotation does the same; importing
    scipy.spatial.transform costs 0.33 s of every command that retargets)."""
    m = np.asarray(m, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    diag = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=-1)
    zy, yz, xz, zx, yx, xy = (
        m[..., 2, 1] - m[..., 1, 2],
        m[..., 2, 1] + m[..., 1, 2],
        m[..., 0, 2] - m[..., 2, 0],
        m[..., 0, 2] + m[..., 2, 0],
        m[..., 1, 0] - m[..., 0, 1],
        m[..., 1, 0] + m[..., 0, 1],
    )
    rows = np.stack(
        [
            np.stack([diag[..., 0], zy, xz, yx], axis=-1),  # 4w * (w, x, y, z)
            np.stack([zy, diag[..., 1], xy, zx], axis=-1),  # 4x * (w, x, y, z)
            np.stack([xz, xy, diag[..., 2], yz], axis=-1),  # 4y * ...
            np.stack([yx, zx, yz, diag[..., 3]], axis=-1),  # 4z * ...
        ],
        axis=-2,
    )
    best = np.take_along_axis(rows, np.argmax(diag, axis=-1)[..., None, None], axis=-2)[..., 0, :]
    q = normalize(best)
    return np.where(q[..., :1] < 0, -q, q)


def _matrix_entry(q: np.ndarray, r: int, c: int) -> np.ndarray:
    """One entry of the rotation matrix of unit quaternions ``q (..., 4)``."""
    v = q[..., 1:]
    if r == c:
        return 1.0 - 2.0 * (np.sum(v * v, axis=-1) - v[..., r] * v[..., r])
    k = 3 - r - c  # the third axis
    sign = 1.0 if (c - r) % 3 == 1 else -1.0  # R[r, c] = 2 (v_r v_c - sign * w v_k)
    return 2.0 * (v[..., r] * v[..., c] - sign * q[..., 0] * v[..., k])


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions to rotation matrices ``(..., 3, 3)``."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def from_two_axes(primary: np.ndarray, secondary: np.ndarray, axis_p: np.ndarray, axis_s: np.ndarray) -> np.ndarray:
    """Rotation taking local ``axis_p`` to world ``primary`` and ``axis_s`` as close as possible to ``secondary``.

    All inputs ``(..., 3)``; used to pose a joint from a bone direction plus a twist reference.
    """

    def frame(p: np.ndarray, s: np.ndarray) -> np.ndarray:
        x = p / np.maximum(np.linalg.norm(p, axis=-1, keepdims=True), 1e-12)
        z = np.cross(x, s)
        z = z / np.maximum(np.linalg.norm(z, axis=-1, keepdims=True), 1e-12)
        y = np.cross(z, x)
        return np.stack([x, y, z], axis=-1)

    world = frame(primary, secondary)
    local = frame(np.broadcast_to(axis_p, primary.shape), np.broadcast_to(axis_s, secondary.shape))
    return from_matrix(world @ np.swapaxes(local, -1, -2))
