"""How much of the network's correction to keep, by gap: the checkpoint's calibration.

A calibrated checkpoint's ``config.json`` holds ``correction_weights``: for gaps after a run of
contiguous keys (``context``, the paper's layout) and for gaps between lone keys (``sparse``,
as ``--every`` gives), a weight in [0, 1] at a few gap lengths (network frames). A frame's
output is its input filling moved that fraction of the way to the network's (SLERP for
rotations, linear for the root): 1 is the network, 0 the interpolation. Weights are fitted on
validation windows (:mod:`tweenkit.tasks.calibrate`), never on the clips a model is judged on;
between the fitted lengths they are interpolated, beyond them held.

Where the keys hold still, so do the in-betweens (:func:`stillness`): each joint's share of the
correction also shrinks with the motion its keys imply (its rotation; the root's path for the
root position), from all of it at ``MOVING`` down to none at ``STILL``. A run of consecutive keys
(a context) implies the motion its velocity would cover across the gap, so a joint turning at
the end of the context keeps its correction even when the key after the gap is back where it
started. A held pose comes back as the input filling holds it, exactly; moving joints are untouched.
"""

from __future__ import annotations

import numpy as np

from tweenkit.core import quat
from tweenkit.model.features import next_known, previous_known

LAYOUTS = ("context", "sparse")
STILL = {"degrees": 0.5, "cm": 0.5}  # keys that move less than this imply no motion: no correction
MOVING = {"degrees": 3.0, "cm": 3.0}  # keys that move this much or more: the whole correction
SPEED_SPAN = 3  # a joint's speed inside a run of keys: its turn over this many frames, per frame


def gap_layout(known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each frame (B, T): the length of the gap between the keys around it, and whether a key
    directly before the gap's first key makes it a ``context`` gap (else ``sparse``)."""
    T = known.shape[1]
    prev, nxt = previous_known(known), next_known(known)
    gap = np.where((prev >= 0) & (nxt < T), nxt - prev, 0)
    before = np.take_along_axis(known, np.clip(prev - 1, 0, T - 1), axis=1) & (prev >= 1)
    return gap, before


def weights_for(table: dict, known: np.ndarray) -> np.ndarray:
    """The correction weight of every frame (B, T) from a ``correction_weights`` table."""
    gap, context = gap_layout(known)
    out = np.ones(known.shape)
    for name in LAYOUTS:
        if name in table:
            lengths, w = np.array(table[name]["gap"], float), np.array(table[name]["weight"], float)
            sel = context == (name == "context")
            out[sel] = np.interp(gap[sel], lengths, w)
    return out


def stillness(rot: np.ndarray, root: np.ndarray, known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How much each joint's keys in a window move, as a share of the correction to keep: (B, J) for
    the rotations and (B,) for the root position, 0 for keys that hold still, 1 for keys that move.
    A joint's motion is the larger of the largest angle between its rotation at any key and at the
    window's first key, and :func:`implied_turn`; the root's, the largest distance between its
    positions there (cm)."""
    first = np.argmax(known, axis=1)
    b = np.arange(len(rot))
    keys = np.flatnonzero(known.any(axis=0))  # the frames that are a key in some window: the only ones measured
    at = known[:, keys]
    turn = np.where(at[..., None], quat.angle(rot[:, keys], rot[b, first][:, None]), 0.0).max(axis=1)  # (B, J)
    shift = np.where(at, np.linalg.norm(root[:, keys] - root[b, first][:, None], axis=-1), 0.0).max(axis=1)  # (B,)

    def share(motion: np.ndarray, unit: str) -> np.ndarray:
        return np.clip((motion - STILL[unit]) / (MOVING[unit] - STILL[unit]), 0.0, 1.0)

    return share(np.degrees(np.maximum(turn, implied_turn(rot, known))), "degrees"), share(shift, "cm")


def implied_turn(rot: np.ndarray, known: np.ndarray) -> np.ndarray:
    """The turn (radians, (B, J)) the keys' own velocity implies across the window's longest gap: each
    joint's largest turn over ``SPEED_SPAN`` frames inside runs of consecutive keys, per frame, times
    that gap. 0 where no run is ``SPEED_SPAN + 1`` keys long (keys every N frames imply no velocity)."""
    k, T = SPEED_SPAN, known.shape[1]
    if T <= k:
        return np.zeros((rot.shape[0], rot.shape[2]))
    run = np.logical_and.reduce([known[:, d : T - k + d] for d in range(k + 1)])  # frames t-k .. t all keys
    ends = np.flatnonzero(run.any(axis=0))  # t - k for the frames t that end such a run in some window
    if not len(ends):
        return np.zeros((rot.shape[0], rot.shape[2]))
    speed = np.where(run[:, ends, None], quat.angle(rot[:, ends + k], rot[:, ends]), 0.0).max(axis=1) / k
    return speed * gap_layout(known)[0].max(axis=1)[:, None]


def blend(
    in_rot: np.ndarray,
    in_root: np.ndarray,
    net_rot: np.ndarray,
    net_root: np.ndarray,
    w: np.ndarray,
    w_root: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The input filling moved ``w`` of the way to the network's output: ``w (B, T)`` for every joint,
    or ``(B, T, J)`` per joint with the root position's own ``w_root (B, T)``."""
    w_rot = w if w.ndim == net_rot.ndim - 1 else np.broadcast_to(w[..., None], net_rot.shape[:-1])
    w_root = w if w_root is None else w_root
    rot = quat.slerp(in_rot, net_rot, w_rot)
    return rot, in_root + w_root[..., None] * (net_root - in_root)
