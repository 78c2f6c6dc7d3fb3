"""The LaFAN1 benchmark protocol (Harvey et al. 2020): its windows and constants, shared by the
benchmark and by training's validation.

Test windows of 65 frames every 40; position statistics from training windows of 50 frames
every 20; each window centred on XZ = 0 and turned to face +X at the last of 10 context
frames; then a transition of n frames and the target (the first of 10 future frames).
"""

from __future__ import annotations

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import forward_kinematics, inverse_kinematics
from tweenkit.model.data import LafanSet

N_PAST, N_FUTURE = 10, 10
TEST_WINDOW, TEST_STEP = 65, 40
TRAIN_WINDOW, TRAIN_STEP = 50, 20
VALIDATION_LENGTHS = (15, 30)


def windows(data: LafanSet, length: int, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Sliding windows as the LaFAN1 code takes them (start i while i + length < T).

    Returns local rotations (N, length, J, 4) and positions (N, length, J, 3).
    """
    rots, poss = [], []
    for r, p in zip(data.rotations, data.positions):
        starts = np.arange(0, len(r) - length, step)
        if starts.size == 0:
            continue
        idx = starts[:, None] + np.arange(length)[None]
        rots.append(r[idx])
        poss.append(p[idx])
    if not rots:
        return np.zeros((0, length, data.skeleton.num_joints, 4)), np.zeros((0, length, data.skeleton.num_joints, 3))
    return np.concatenate(rots), np.concatenate(poss)


def center_and_face(
    rotations: np.ndarray, positions: np.ndarray, parents: np.ndarray, n_past: int = N_PAST
) -> tuple[np.ndarray, np.ndarray]:
    """Centre each window's root on XZ = 0 (mean over the window) and turn it about Y so
    the root faces +X at the last context frame (the LaFAN1 protocol)."""
    pos = positions.copy()
    xz = pos[:, :, 0, [0, 2]].mean(axis=1, keepdims=True)
    pos[:, :, 0, 0] -= xz[..., 0]
    pos[:, :, 0, 2] -= xz[..., 1]
    grot, gpos = forward_kinematics(rotations, pos, parents)
    key = grot[:, n_past - 1 : n_past, 0:1]  # (N, 1, 1, 4)
    forward = quat.rotate(key, np.array([0.0, 1.0, 0.0])) * np.array([1.0, 0.0, 1.0])
    forward /= np.maximum(np.linalg.norm(forward, axis=-1, keepdims=True), 1e-9)
    yrot = quat.between(np.broadcast_to(np.array([1.0, 0.0, 0.0]), forward.shape), forward)
    inv = quat.conj(yrot)
    lrot, lpos = inverse_kinematics(quat.mul(inv, grot), quat.rotate(inv, gpos), parents)
    lpos[:, :, 1:] = positions[:, :, 1:]
    return quat.make_continuous(lrot, axis=1), lpos


def position_stats(rotations: np.ndarray, positions: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-coordinate mean and std (J, 3) of global positions over all windows and frames."""
    _, gpos = forward_kinematics(rotations, positions, parents)
    flat = gpos.reshape(-1, gpos.shape[-2], 3)
    return flat.mean(axis=0), flat.std(axis=0)


def training_stats(train: LafanSet) -> tuple[np.ndarray, np.ndarray, int]:
    """The protocol's position statistics (mean, std, each (J, 3)) from training windows, centred
    and faced, and how many windows they came from."""
    parents = train.skeleton.parents
    rot, pos = windows(train, TRAIN_WINDOW, TRAIN_STEP)
    mean, std = position_stats(*center_and_face(rot, pos, parents), parents)
    return mean, std, len(rot)


def evaluation_windows(data: LafanSet) -> tuple[np.ndarray, np.ndarray]:
    """The protocol's test (or validation) windows, centred and faced."""
    rot, pos = windows(data, TEST_WINDOW, TEST_STEP)
    return center_and_face(rot, pos, data.skeleton.parents) if len(rot) else (rot, pos)
