"""Twist calibration: every rig's joints brought to the same canonical twist, from the clip's own motion.

A T-pose built from bone directions fixes where each bone points, not how it is turned
about itself: a straight leg looks the same with its knee facing forward or backward, and
a BVH rig's zero pose (bones along local X on Maya-style rigs) says nothing about it. So
the same motion on two rigs reached LaFAN1 with different local rotations (a Bandai-Namco
right leg turned 180 degrees and its arms 90 degrees against the CMU and Mixamo rigs),
and a network trained on one rig saw another rig's clips as unknown motion.

The physical cues are in the motion itself. Work in T-pose-relative terms: ``D = G Rt^-1``
per joint (the world rotation away from the canonical T-pose) and ``E = D_parent^-1 D``
(a joint's own motion, in T-pose coordinates, the same on every rig for the same motion).
Turning joint j's reference about its bone by ``theta`` changes ``D_j`` to ``D_j Tw(theta)``.
The twists are chosen, root outwards, so that

* the knees and elbows bend about their canonical hinge axes (knees about +X, the left
  elbow about -Y and the right about +Y in the T-pose facing +Z): this turns the thighs
  and upper arms;
* every other joint's motion has no mean twist about its own bone (a clip's average pose
  does not stand with a twisted shin, spine or foot);
* a joint with no bone to point (LaFAN1's leaves: toes, head, hands) has no mean rotation at
  all against its parent: the T-pose says nothing about how it is turned, so its average
  pose in the clip is taken as neutral.

The root keeps its rotation (the hip line fixes it). A hinge without enough evidence (fewer
than 3 frames bent by 15 degrees) falls back to the zero-twist rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import joint_generations

HINGES = {  # upper joint -> (hinge child, canonical bend axis in T-pose coordinates)
    "LeftUpLeg": ("LeftLeg", np.array([1.0, 0.0, 0.0])),
    "RightUpLeg": ("RightLeg", np.array([1.0, 0.0, 0.0])),
    "LeftArm": ("LeftForeArm", np.array([0.0, -1.0, 0.0])),
    "RightArm": ("RightForeArm", np.array([0.0, 1.0, 0.0])),
}
MIN_BEND = np.radians(15.0)
MIN_EVIDENCE = 3


def twist_quat(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotation by ``angle`` (radians) about unit ``axis``: (3,) and a scalar, or (n, 3) and (n,)."""
    angle = np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def twist_angles(q: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle (radians) of the twist part of ``q (..., 4)`` about unit ``axis`` (swing-twist); ``axis``
    (..., 3) broadcasts against ``q``'s vector part."""
    return 2.0 * np.arctan2(quat.dot(q[..., 1:], axis), q[..., 0])


def circular_mean(angles: np.ndarray) -> np.ndarray:
    """The circular mean of ``angles (T, ...)`` over the first axis (0 where they cancel out)."""
    s, c = np.sin(angles).mean(axis=0), np.cos(angles).mean(axis=0)
    return np.where(np.hypot(s, c) > 1e-6, np.arctan2(s, c), 0.0)


def hinge_twists(e_child: np.ndarray, bones: np.ndarray, canonical: np.ndarray) -> np.ndarray:
    """Per joint, the twist about its bone ``bones (n, 3)`` that turns its hinge child's mean bend
    axis onto ``canonical (n, 3)``, from the child's motions ``e_child (T, n, 4)``; NaN where the
    child bends too little."""
    q = e_child * np.where(e_child[..., :1] < 0, -1.0, 1.0)
    bend = 2.0 * np.arccos(np.clip(q[..., 0], -1.0, 1.0))
    axis = q[..., 1:] / np.maximum(np.linalg.norm(q[..., 1:], axis=-1, keepdims=True), 1e-12)
    bent = bend > MIN_BEND
    a = (axis * np.where(bent, np.sin(bend), 0.0)[..., None]).sum(axis=0)
    a -= quat.dot(a, bones, keepdims=True) * bones
    norm = np.linalg.norm(a, axis=-1)
    a /= np.maximum(norm, 1e-12)[:, None]
    theta = np.arctan2(quat.dot(bones, np.cross(canonical, a)), quat.dot(canonical, a))
    return np.where((bent.sum(axis=0) >= MIN_EVIDENCE) & (norm >= 1e-6), theta, np.nan)


def mean_rotations(q: np.ndarray) -> np.ndarray:
    """Per track, the average of unit quaternions ``q (T, n, 4)`` (principal eigenvector,
    sign-independent), (n, 4) with w >= 0."""
    _, v = np.linalg.eigh(np.einsum("tni,tnj->nij", q, q))
    m = v[..., -1]
    return m * np.where(m[:, :1] < 0, -1.0, 1.0)


def calibrate(d: np.ndarray, parents: np.ndarray, names: list[str], bones: np.ndarray | None) -> np.ndarray:
    """Per joint, the turn ``(J, 4)`` (T-pose coordinates) to right-multiply its ``D`` by, from the
    T-pose-relative rotations ``d (T, J, 4)``. ``bones (J, 3)``: each joint's bone direction in the
    T-pose, NaN for a joint with none (a leaf). The root's turn is the identity.

    A generation of joints at a time (a joint's motion is taken after its parent's turn); the leaves
    without children last, all at once (no other joint's motion depends on their turn)."""
    plan = _plan(np.asarray(parents), tuple(names), bones)
    turn = np.tile(quat.IDENTITY, (len(names), 1))
    conj_d = quat.conj(d)
    theta = np.full(len(names), np.nan)
    if len(plan.hinged):
        theta[plan.hinged] = hinge_twists(
            quat.mul(conj_d[:, plan.hinged], d[:, plan.children]), bones[plan.hinged], plan.canonical
        )
    own = quat.mul(conj_d[:, np.maximum(parents, 0)], d)  # each joint's motion against its parent's D
    for js, axis, leaves in plan.generations:
        e = quat.mul(quat.conj(turn[parents[js]]), own[:, js])  # after the parents' turns, already chosen
        angle = theta[js]
        free = np.isnan(angle)
        angle[free] = -circular_mean(twist_angles(e[:, free], axis[free]))
        turn[js] = twist_quat(axis, angle)
        if leaves.any():
            turn[js[leaves]] = quat.conj(mean_rotations(e[:, leaves]))
    if len(plan.last):
        e = quat.mul(quat.conj(turn[parents[plan.last]]), own[:, plan.last])
        turn[plan.last] = quat.conj(mean_rotations(e))
    return turn


@dataclass(frozen=True)
class _Plan:
    """What :func:`calibrate` does on a hierarchy, worked out once per skeleton."""

    hinged: np.ndarray  # the upper joints of the hinges
    children: np.ndarray  # their hinge children
    canonical: np.ndarray  # (n, 3) their canonical bend axes
    generations: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # (joints, their bones (0 for a leaf), which are leaves)
    last: np.ndarray  # the leaves without children


def _plan(parents: np.ndarray, names: tuple[str, ...], bones: np.ndarray) -> _Plan:
    key = (parents.tobytes(), names, np.asarray(bones, dtype=np.float64).tobytes())
    if key not in _PLANS:
        _PLANS[key] = _make_plan(parents, names, np.asarray(bones, dtype=np.float64))
    return _PLANS[key]


_PLANS: dict[tuple, _Plan] = {}  # one entry in practice: calibrate runs on the LaFAN1 skeleton


def _make_plan(parents: np.ndarray, names: tuple[str, ...], bones: np.ndarray) -> _Plan:
    index = {n: i for i, n in enumerate(names)}
    leaf = np.isnan(bones).any(axis=-1)
    childless = leaf & ~np.isin(np.arange(len(names)), parents)
    hinged = [(j, index[HINGES[n][0]], HINGES[n][1]) for j, n in enumerate(names) if n in HINGES and HINGES[n][0] in index]
    js, children, canonical = (
        (np.array(x) for x in zip(*hinged)) if hinged else (np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3)))
    )
    generations = []
    for gen in joint_generations(parents)[1:]:
        gen = gen[~childless[gen]]
        if len(gen):
            generations.append((gen, np.where(leaf[gen, None], 0.0, bones[gen]), leaf[gen]))
    return _Plan(js, children, canonical, generations, np.flatnonzero(childless & (parents >= 0)))
