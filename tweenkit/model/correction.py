"""How much of the network's correction to keep, by gap: the checkpoint's calibration.

A calibrated checkpoint's ``config.json`` holds ``correction_weights``: for gaps after a run of
contiguous keys (``context``, the paper's layout) and for gaps between lone keys (``sparse``,
as ``--every`` gives), a weight in [0, 1] at a few gap lengths (network frames). A frame's
output is its input filling moved that fraction of the way to the network's (SLERP for
rotations, linear for the root): 1 is the network, 0 the interpolation. Weights are fitted on
validation windows (:mod:`tweenkit.tasks.calibrate`), never on the clips a model is judged on;
between the fitted lengths they are interpolated, beyond them held.

Where the keys hold still, so do the in-betweens (:func:`stillness`): each joint's share of the
correction also shrinks with the motion the two keys of its gap imply (its rotation; the root's
path for the root position), from all of it at ``MOVING`` down to none at ``STILL``. A run of consecutive keys
(a context) implies the motion its velocity would cover across the gap, so a joint turning at
the end of the context keeps its correction even when the key after the gap is back where it
started. A held pose comes back held: its correction is none, and the answer rides on the bounded
cubic curves there (:func:`riding_curves`), which hold it exactly; moving joints are untouched.

The doubt gate (issue #45): :func:`agreement` keeps of the mean of the network's answers under
its symmetries what their agreement warrants, and :func:`bounded` turns no joint further from its
input curve than its keys imply.
"""

from __future__ import annotations

import numpy as np

from tweenkit.core import quat
from tweenkit.model.features import next_known, previous_known

LAYOUTS = ("context", "sparse")
STILL = {"degrees": 0.5, "cm": 0.5}  # keys that move less than this imply no motion: no correction
MOVING = {"degrees": 3.0, "cm": 3.0}  # keys that move this much or more: the whole correction
SPEED_SPAN = 3  # a joint's speed inside a run of keys: its turn over this many frames, per frame
AGREEMENT = 2.0  # how much the network's four answers parting counts against its correction (:func:`agreement`)
TRAVEL = 0.5  # degrees of correction a joint may add beyond its keys' turn per cm the root travels (:func:`bounded`)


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


def gap_motion(rot: np.ndarray, root: np.ndarray, known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The motion the keys of each frame's own gap imply: (B, T, J) degrees, (B, T) cm. A frame's keys
    are the two around it: motion in the window's other gaps does not count (a hold that starts after
    a gesture stays held). A joint's motion is the larger of the angle between its rotations at those
    two keys and :func:`implied_turn`; the root's, the distance between its positions there."""
    T = known.shape[1]
    b = np.arange(len(rot))[:, None]
    prev, nxt = np.clip(previous_known(known), 0, T - 1), np.clip(next_known(known), 0, T - 1)
    turn = np.maximum(quat.angle(rot[b, prev], rot[b, nxt]), implied_turn(rot, known)[:, None])
    return np.degrees(turn), np.linalg.norm(root[b, nxt] - root[b, prev], axis=-1)


def stillness(turn: np.ndarray, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's share of the correction from its :func:`gap_motion`: 0 where the keys hold still
    (under ``STILL``), 1 where they move (``MOVING`` or more), linear between."""

    def share(motion: np.ndarray, unit: str) -> np.ndarray:
        return np.clip((motion - STILL[unit]) / (MOVING[unit] - STILL[unit]), 0.0, 1.0)

    return share(turn, "degrees"), share(shift, "cm")


def agreement(
    in_rot: np.ndarray, in_root: np.ndarray, answers: list[tuple[np.ndarray, np.ndarray]], want: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The mean of the network's ``answers`` (rotations (B, T, J, 4), roots (B, T, 3)) for windows
    whose input filling is ``in_rot``, ``in_root``, and how much of it to keep where they part:
    per window and joint ``C / (C + AGREEMENT * D)`` over the ``want`` (B, T) frames, C the squared
    angle from the input to the mean, D the answers' mean squared angle from it (the root in cm).
    Returns the mean rotations and roots and the shares (B, J) and (B,); one answer is kept whole."""
    if len(answers) == 1:
        return answers[0][0], answers[0][1], np.ones(in_rot.shape[:1] + in_rot.shape[2:3]), np.ones(len(in_rot))
    ref = answers[0][0]
    rots = [np.where(quat.dot(q, ref, keepdims=True) < 0.0, -q, q) for q, _ in answers]
    mean_rot, mean_root = quat.normalize(sum(rots)), sum(p for _, p in answers) / len(answers)
    spread = sum(quat.angle(q, mean_rot) ** 2 for q in rots) / len(rots)
    spread_root = sum(np.sum((p - mean_root) ** 2, axis=-1) for _, p in answers) / len(answers)
    on = want[..., None]
    c, d = (quat.angle(in_rot, mean_rot) ** 2 * on).sum(axis=1), (spread * on).sum(axis=1)
    c_root, d_root = (np.sum((in_root - mean_root) ** 2, axis=-1) * want).sum(axis=1), (spread_root * want).sum(axis=1)
    return mean_rot, mean_root, c / np.maximum(c + AGREEMENT * d, 1e-30), c_root / np.maximum(c_root + AGREEMENT * d_root, 1e-30)


def riding_curves(
    held_rot: np.ndarray, held_pos: np.ndarray, in_rot: np.ndarray, in_pos: np.ndarray, moving: np.ndarray, travelling: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The curves the network's answer rides on: the bounded cubic curves ``held_*`` where a joint's
    keys hold (``moving`` 0), the network's input curves ``in_*`` where they move (1), a blend between;
    ``travelling`` broadcasts against the positions (per frame for the root)."""
    return quat.slerp(held_rot, in_rot, moving), held_pos + travelling * (in_pos - held_pos)


def reversible(known: np.ndarray, want: np.ndarray) -> np.ndarray:
    """(B,) whether each window's gap (its ``want`` frames) has a layout that reads the same played
    backwards: no key right before its first key nor right after its last (keys every N frames). A
    context of keys before a gap played backwards is a layout the network was not taught."""
    T = known.shape[1]
    has = want.any(axis=1)
    first = np.where(has, want.argmax(axis=1), 1)
    last = np.where(has, T - 1 - want[:, ::-1].argmax(axis=1), T - 2)
    b = np.arange(len(known))
    before = (first >= 2) & known[b, np.maximum(first - 2, 0)]
    after = (last <= T - 3) & known[b, np.minimum(last + 2, T - 1)]
    return has & ~before & ~after


def bounded(
    in_rot: np.ndarray, in_root: np.ndarray, rot: np.ndarray, root: np.ndarray, turn: np.ndarray, shift: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rotations ``(N, J, 4)`` and roots ``(N, 3)`` turned back towards the input's where they leave it
    by more than the keys imply: a joint by its keys' ``turn (N, J)`` (degrees) plus ``TRAVEL`` degrees
    per cm of the root's ``shift (N,)``, the root by its keys' shift. The network may shape motion
    the keys show, not invent it where they show none."""
    allow = turn + TRAVEL * shift[:, None]
    off = np.degrees(quat.angle(in_rot, rot))
    rot = quat.slerp(in_rot, rot, np.minimum(1.0, allow / np.maximum(off, 1e-9)))
    moved = np.linalg.norm(root - in_root, axis=-1)
    keep = np.minimum(1.0, shift / np.maximum(moved, 1e-9))
    return rot, in_root + keep[:, None] * (root - in_root)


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
