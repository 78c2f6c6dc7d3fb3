"""Cubic Hermite interpolation between keys with Bessel tangents: the one formula the ``cubic``
baseline (whole clips) and TWTR's input filling (windows) share.

Between keys ``p`` and ``n`` the curve takes its tangent at each key from the parabola through
that key and its two neighbours (Bessel's, or non-uniform Catmull-Rom's, tangent), so a key
with a close neighbour keeps the velocity that neighbour shows; where a key has no neighbour
on the far side its tangent is the chord's. A tangent is then bounded by three times the smaller of
the two slopes beside its key (:func:`_bounded`, Fritsch-Carlson's bound taken on the whole value,
not per component): keys that hold a pose give that pose at every frame between them, and keys
that nearly hold it nearly so; where a fast move meets a slow one the curve changes too (on the
shared characters cubic went from 0.811 to 0.819 of SLERP's error). TWTR's network takes the
unbounded curves it was trained on (``bounded=False``). Only the four keys around a gap are used,
so a gap's curve is the same whether it is filled in a whole clip or in a window around it.
Quaternions are interpolated componentwise on sign-aligned keys and renormalised.
"""

from __future__ import annotations

import functools

import numpy as np

from tweenkit.core import quat


def _tangents(xs: tuple, ts: tuple, has_pp: np.ndarray, has_nn: np.ndarray, bounded: bool) -> tuple[np.ndarray, np.ndarray]:
    x_pp, x_p, x_n, x_nn = xs
    t_pp, t_p, t_n, t_nn = (np.asarray(t, dtype=np.float64)[(...,) + (None,) * (x_p.ndim - np.ndim(t))] for t in ts)
    h = t_n - t_p
    chord = (x_n - x_p) / h
    left = (x_p - x_pp) / np.maximum(t_p - t_pp, 1e-12)
    right = (x_nn - x_n) / np.maximum(t_nn - t_n, 1e-12)
    m_p = (h * left + (t_p - t_pp) * chord) / np.maximum(t_n - t_pp, 1e-12)
    m_n = ((t_nn - t_n) * chord + h * right) / np.maximum(t_nn - t_p, 1e-12)
    if bounded:
        m_p, m_n = _bounded(m_p, left, chord), _bounded(m_n, chord, right)
    expand = (...,) + (None,) * (x_p.ndim - np.ndim(has_pp))
    return np.where(has_pp[expand], m_p, chord), np.where(has_nn[expand], m_n, chord)


def _bounded(m: np.ndarray, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """A key's tangent ``m (..., D)`` shortened to at most 3x the smaller of the slopes ``before`` and
    ``after`` it (norms over the last axis): 0 beside a held pose."""
    norm = functools.partial(np.linalg.norm, axis=-1, keepdims=True)
    bound = 3.0 * np.minimum(norm(before), norm(after))
    return m * np.minimum(1.0, bound / np.maximum(norm(m), 1e-300))


def cubic(
    xs: tuple, ts: tuple, u: np.ndarray, has_pp: np.ndarray, has_nn: np.ndarray, gap: np.ndarray, *, bounded: bool = True
) -> np.ndarray:
    """Values at fraction ``u`` of the way from key p to key n.

    xs : (x_pp, x_p, x_n, x_nn), each (G, ..., D): per gap, the key before p, p, n and the key after n;
    ts : their times, each broadcastable to xs' leading shape; has_pp, has_nn : whether the outer keys
    exist (where not, their values are ignored). u : (N,) in [0, 1], and ``gap`` (N,) the gap of each
    value: the tangents are worked out once a gap. ``bounded=False``: Bessel's tangents as they are
    (the curves TWTR's network was trained on).
    """
    m_p, m_n = _tangents(xs, ts, np.asarray(has_pp), np.asarray(has_nn), bounded)
    h = np.asarray(ts[2], dtype=np.float64) - np.asarray(ts[1], dtype=np.float64)
    h = h[(...,) + (None,) * (xs[1].ndim - np.ndim(h))]
    h = np.broadcast_to(h, (len(xs[1]),) + h.shape[1:])[gap] if h.ndim else h
    x_p, x_n, m_p, m_n = xs[1][gap], xs[2][gap], m_p[gap], m_n[gap]
    u = np.asarray(u, dtype=np.float64)
    u = u[(...,) + (None,) * (x_p.ndim - u.ndim)]
    u2, u3 = u * u, u * u * u
    return (2 * u3 - 3 * u2 + 1) * x_p + (u3 - 2 * u2 + u) * h * m_p + (-2 * u3 + 3 * u2) * x_n + (u3 - u2) * h * m_n


def _align(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.where(quat.dot(q, ref, keepdims=True) < 0.0, -q, q)


def cubic_quat(
    qs: tuple, ts: tuple, u: np.ndarray, has_pp: np.ndarray, has_nn: np.ndarray, gap: np.ndarray, *, bounded: bool = True
) -> np.ndarray:
    """:func:`cubic` for unit quaternions ``(G, ..., 4)``: keys sign-aligned to their neighbour towards the gap."""
    q_pp, q_p, q_n, q_nn = qs
    q_n = _align(q_n, q_p)
    return quat.normalize(cubic((_align(q_pp, q_p), q_p, q_n, _align(q_nn, q_n)), ts, u, has_pp, has_nn, gap, bounded=bounded))
