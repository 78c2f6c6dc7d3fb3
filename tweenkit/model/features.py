"""What the network sees: canonicalised, interpolated windows on the LaFAN1 skeleton.

Shared by training and inference, numpy only. A window is ``rot (B, T, J, 4)`` local
quaternions and ``root (B, T, 3)`` root positions (cm) with ``known (B, T)`` key frames
and ``valid (B, T)`` frames that belong to the window (the rest is padding, "ignored").

* Canonical frame: translate so the root is at XZ = 0 at the reference key (the last key
  before the first unknown frame) and turn about Y so the root faces +X there. Each joint's
  quaternions are made continuous in time and signed so that w >= 0 at the window's first
  frame: q and -q are one rotation, and the network's answer must not depend on which of the
  two a file or a retargeting happened to give.
* Input masking: every unknown frame is filled from the keys around it: by SLERP (default) or
  LERP for rotations and linearly for the root, or on cubic curves through the four keys
  around its gap (:mod:`tweenkit.core.hermite`), the same curves as the ``cubic`` baseline's.
* Time to arrival: frames until the window's last key. Frame kinds: 0 key, 1 unknown, 2 ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.core import hermite, quat

KEY, UNKNOWN, IGNORED = 0, 1, 2


@dataclass
class Window:
    rot: np.ndarray  # (B, T, J, 4) filled input, canonical frame
    root: np.ndarray  # (B, T, 3)
    vel: np.ndarray  # (B, T, 3)
    tta: np.ndarray  # (B, T)
    kind: np.ndarray  # (B, T) int
    yaw: np.ndarray  # (B, 4) rotation taken out
    origin: np.ndarray  # (B, 3) translation taken out
    canon_rot: np.ndarray  # (B, T, J, 4) the window itself in the canonical frame (ground truth in training)
    canon_root: np.ndarray  # (B, T, 3)
    sign: np.ndarray  # (B, 1, J, 1) +-1 each joint track was multiplied by (uncanonicalize undoes it)


def previous_known(known: np.ndarray) -> np.ndarray:
    """Index of the last known frame at or before each frame (B, T); -1 where there is none."""
    B, T = known.shape
    return np.maximum.accumulate(np.where(known, np.broadcast_to(np.arange(T), (B, T)), -1), axis=1)


def _neighbours(known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the previous and next known frame for every frame (B, T)."""
    T = known.shape[1]
    prev = previous_known(known)
    nxt = next_known(known)
    prev = np.where(prev < 0, nxt, prev)
    nxt = np.where(nxt >= T, prev, nxt)
    return prev, nxt


def _outer_neighbours(known: np.ndarray, b: np.ndarray, prev: np.ndarray, nxt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The known frame before ``prev`` and after ``nxt`` in windows ``b`` (-1 and T where there is none)."""
    T = known.shape[1]
    before = np.concatenate([np.full((len(known), 1), -1), previous_known(known)[:, :-1]], axis=1)
    after = np.concatenate([next_known(known)[:, 1:], np.full((len(known), 1), T)], axis=1)
    return before[b, prev], after[b, nxt]


def next_known(known: np.ndarray) -> np.ndarray:
    """Index of the first known frame at or after each frame (B, T); T where there is none."""
    B, T = known.shape
    idx = np.broadcast_to(np.arange(T), (B, T))
    rev = np.where(known, idx, T)[:, ::-1]
    return np.minimum.accumulate(rev, axis=1)[:, ::-1]


def interpolate(
    rot: np.ndarray, root: np.ndarray, known: np.ndarray, mode: str = "slerp", *, bounded: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Fill unknown frames from the surrounding keys (B, T, ...); only those frames are worked out.
    ``bounded``: cubic curves with bounded tangents (:mod:`tweenkit.core.hermite`), as the ``cubic``
    baseline draws them; the network's input is the unbounded ones it was trained on."""
    prev, nxt = _neighbours(known)
    fill = np.nonzero(~known)  # (window, frame) of every frame to fill
    b_idx, t = fill
    prev, nxt = prev[fill], nxt[fill]
    a = np.clip((t - prev) / np.maximum(nxt - prev, 1), 0.0, 1.0)
    q_out, r_out = rot.copy(), root.copy()
    if mode == "cubic":
        # The frames to fill come window by window, in order: a gap's run ends where its keys change.
        starts = np.ones(len(b_idx), dtype=bool)
        starts[1:] = (np.diff(b_idx) != 0) | (np.diff(prev) != 0) | (np.diff(nxt) != 0)
        first, gap = np.flatnonzero(starts), np.cumsum(starts) - 1
        b_g, prev_g, nxt_g = b_idx[first], prev[first], nxt[first]
        pp, nn = _outer_neighbours(known, b_g, prev_g, nxt_g)
        has = (pp >= 0) & (prev_g < nxt_g), (nn < rot.shape[1]) & (prev_g < nxt_g)
        pp, nn = np.where(has[0], pp, prev_g), np.where(has[1], nn, nxt_g)
        ts = (pp, prev_g, np.maximum(nxt_g, prev_g + 1), nn)  # a held frame (prev == nxt) has u = 0 on any span
        q = hermite.cubic_quat(tuple(rot[b_g, k] for k in (pp, prev_g, nxt_g, nn)), ts, a, *has, gap, bounded=bounded)
        r = hermite.cubic(tuple(root[b_g, k] for k in (pp, prev_g, nxt_g, nn)), ts, a, *has, gap, bounded=bounded)
    else:
        q0, q1 = rot[b_idx, prev], rot[b_idx, nxt]
        if mode == "lerp":
            q1 = np.where(quat.dot(q0, q1, keepdims=True) < 0, -q1, q1)
            q = quat.normalize(q0 + a[:, None, None] * (q1 - q0))
        else:
            q = quat.slerp(q0, q1, np.broadcast_to(a[:, None], q0.shape[:-1]))
        r = root[b_idx, prev] + a[:, None] * (root[b_idx, nxt] - root[b_idx, prev])
    q_out[fill], r_out[fill] = q, r
    return q_out, r_out


def reference_frame(known: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """The last key before the first unknown frame of each window (B,)."""
    unknown = valid & ~known
    first_unknown = np.where(unknown.any(axis=1), unknown.argmax(axis=1), known.shape[1] - 1)
    idx = np.arange(known.shape[1])[None]
    before = known & (idx < first_unknown[:, None])
    return np.where(before.any(axis=1), np.where(before, idx, -1).max(axis=1), known.argmax(axis=1))


def canonicalize(rot: np.ndarray, root: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Turn and move windows so the root faces +X at XZ = 0 at frame ``ref``. Returns rot, root, yaw, origin."""
    b = np.arange(rot.shape[0])
    fwd = quat.rotate(rot[b, ref, 0], np.array([0.0, 1.0, 0.0])) * np.array([1.0, 0.0, 1.0])
    bad = np.linalg.norm(fwd, axis=-1) < 1e-6
    fwd[bad] = [1.0, 0.0, 0.0]
    half = 0.5 * np.arctan2(-fwd[:, 2], fwd[:, 0])  # the turn about Y taking +X to fwd (a facing of -X included)
    yaw = np.stack([np.cos(half), np.zeros_like(half), np.sin(half), np.zeros_like(half)], axis=-1)
    origin = root[b, ref] * np.array([1.0, 0.0, 1.0])
    inv = quat.conj(yaw)[:, None]
    rot = rot.copy()
    rot[:, :, 0] = quat.mul(inv, rot[:, :, 0])
    root = quat.rotate(inv, root - origin[:, None])
    return rot, root, yaw, origin


def uncanonicalize(
    rot: np.ndarray, root: np.ndarray, yaw: np.ndarray, origin: np.ndarray, sign: np.ndarray | float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Back from the canonical frame: the turn, the translation and the tracks' signs undone."""
    rot = rot * sign
    rot[:, :, 0] = quat.mul(yaw[:, None], rot[:, :, 0])
    return rot, quat.rotate(yaw[:, None], root) + origin[:, None]


def make_window(rot: np.ndarray, root: np.ndarray, known: np.ndarray, valid: np.ndarray, mode: str = "slerp") -> Window:
    """Canonicalise and fill a batch of windows."""
    known = known & valid
    ref = reference_frame(known, valid)
    rot, root, yaw, origin = canonicalize(quat.make_continuous(rot, axis=1), root, ref)
    sign = np.where(rot[:, :1, :, :1] < 0.0, -1.0, 1.0)  # one sign per joint track: w >= 0 at the first frame
    rot = rot * sign
    q, r = interpolate(rot, root, known, mode, bounded=False)
    vel = np.diff(r, axis=1, prepend=r[:, :1])
    idx = np.arange(rot.shape[1])[None]
    last_key = np.where(known, idx, -1).max(axis=1)
    tta = np.clip(last_key[:, None] - idx, 0, None).astype(np.float64)
    kind = np.where(~valid, IGNORED, np.where(known, KEY, UNKNOWN))
    return Window(q, r, vel, tta, kind, yaw, origin, rot, root, sign)
