"""Foot-contact clean-up: a foot that rests on the ground between keys stays where it was put.

A frame's ankle or toe is *planted* when it is within ``PLANT_HEIGHT`` leg lengths of that joint's
lowest point in the clip and moves (horizontally) slower than ``PLANT_SPEED`` leg lengths a second.
Each run of planted frames gets one place on the ground: the joint's place at the keys inside the
run (linearly between two of them), else its mean place over the run. Each generated frame's
foot is moved horizontally by the weighted mean of its planted joints' distances from their places,
the weights fading in and out over ``FADE_S`` seconds around each run and to zero at any key
outside it, so no key moves and nothing jumps. The leg reaches the moved ankle by two-bone IK: the
knee bends in its own plane, the hip swings the leg, the foot keeps its global orientation.

:func:`keep_above_keys` is the floor: no generated frame puts an ankle or toe lower than the
lowest height the keys give that joint; a leg that dips under it is lifted by the same IK.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Clip, forward_kinematics_blocks
from tweenkit.core.metrics import runs
from tweenkit.core.timeline import BLOCK_FRAMES, blocks

PLANT_HEIGHT = 0.06  # leg lengths above the joint's lowest point
PLANT_SPEED = 1.0  # leg lengths per second, horizontal
FADE_S = 0.1  # seconds over which a correction fades in and out


@dataclass(frozen=True)
class Leg:
    """A leg's joints on the clip's skeleton: hip (thigh), knee, ankle, and the toe (or None)."""

    hip: int
    knee: int
    ankle: int
    toe: int | None


def legs_of(joints: dict[str, int]) -> list[Leg]:
    """The legs named by a retarget map's LaFAN1 joints (``RetargetMap.source_indices``)."""
    out = []
    for side in ("Left", "Right"):
        names = [f"{side}{n}" for n in ("UpLeg", "Leg", "Foot")]
        if all(n in joints for n in names):
            out.append(Leg(*(joints[n] for n in names), joints.get(f"{side}Toe")))
    return out


def lock_feet(clip: Clip, key_frames: np.ndarray, legs: list[Leg], up: int, in_place: bool = False) -> tuple[Clip, int]:
    """``clip`` with planted feet held in place between keys (module docstring); returns the clip and
    how many frames were changed. ``up`` is the vertical axis (1: Y, 2: Z); ``in_place`` changes
    ``clip.rotations`` itself instead of a copy."""
    parents = clip.skeleton.parents
    legs = [leg for leg in legs if parents[leg.hip] >= 0]
    if clip.num_frames < 3 or not legs:
        return clip, 0
    g = _Globals.of(clip, [j for leg in legs for j in _leg_joints(leg, parents)])
    flat = [a for a in range(3) if a != up]
    t = clip.frame_times
    is_key = np.zeros(clip.num_frames, dtype=bool)
    is_key[key_frames] = True
    fade = max(1, int(round(FADE_S / max(float(np.median(np.diff(t))), 1e-9))))
    rot = clip.rotations if in_place else clip.rotations.copy()
    changed = np.zeros(clip.num_frames, dtype=bool)
    for leg in legs:
        length = float(
            np.median(
                np.linalg.norm(g.pos(leg.knee) - g.pos(leg.hip), axis=-1)
                + np.linalg.norm(g.pos(leg.ankle) - g.pos(leg.knee), axis=-1)
            )
        )
        if length <= 1e-9:
            continue
        shift, weight = np.zeros((clip.num_frames, 3)), np.zeros(clip.num_frames)
        for j in (leg.ankle, leg.toe):
            if j is not None:
                d, w = _pull(g.pos(j), t, is_key, up, flat, length, fade)
                shift += w[:, None] * d
                weight += w
        shift /= np.maximum(weight, 1.0)[:, None]
        moved = ~is_key & (np.linalg.norm(shift, axis=-1) > 1e-6 * length)
        if moved.any():
            frames = np.nonzero(moved)[0]
            _two_bone_ik(rot, parents, [_Reach(g, leg, frames, g.pos(leg.ankle, frames) + shift[moved])])
            changed |= moved
    return clip.replace(rotations=rot), int(changed.sum())


def keep_above_keys(clip: Clip, key_frames: np.ndarray, legs: list[Leg], up: int, in_place: bool = False) -> tuple[Clip, int]:
    """``clip`` with every generated frame's ankles and toes at or above the lowest height any key
    gives them, each leg lifted by two-bone IK (the foot keeps its global rotation, so a toe rises
    with its ankle); returns the clip and how many frames were changed. A clip of one block has
    its legs' globals worked out once; a longer one only the feet's heights for every frame, and
    the legs' globals only where a foot is too low. (One leg's IK leaves the other's globals as they were.)"""
    parents = clip.skeleton.parents
    legs = [leg for leg in legs if parents[leg.hip] >= 0]
    if clip.num_frames < 3 or len(key_frames) == 0 or not legs:
        return clip, 0
    feet = [j for leg in legs for j in (leg.ankle, leg.toe) if j is not None]
    whole = (
        _Globals.of(clip, feet + [j for leg in legs for j in _leg_joints(leg, parents)])
        if clip.num_frames <= BLOCK_FRAMES
        else None
    )
    at = whole.positions[:, [whole.column[j] for j in feet]] if whole else _feet_positions(clip, feet)
    height = dict(zip(feet, np.moveaxis(at[..., up], 1, 0)))
    rot = clip.rotations if in_place else clip.rotations.copy()
    changed = np.zeros(clip.num_frames, dtype=bool)
    reaches = []  # a clip of one block: both legs' IK at once, on the globals worked out before either
    for leg in legs:
        lift = np.zeros(clip.num_frames)
        for j in (leg.ankle, leg.toe):
            if j is not None:
                lift = np.maximum(lift, height[j][key_frames].min() - height[j])
        lift[key_frames] = 0.0
        low = np.flatnonzero(lift > 0.0)
        for b in blocks(len(low)):  # a block of lifted frames at a time: a long clip's temporaries stay small
            frames = low[b]
            g, rows = (whole, frames) if whole else (_lifted_globals(clip, rot, frames, leg), slice(None))
            target = g.pos(leg.ankle, rows).copy()
            target[:, up] += lift[frames]
            reaches.append(_Reach(g, leg, frames, target, rows))
            if not whole:
                _two_bone_ik(rot, parents, [reaches.pop()])
        changed[low] = True
    if reaches:
        _two_bone_ik(rot, parents, reaches)
    return clip.replace(rotations=rot), int(changed.sum())


def _lifted_globals(clip: Clip, rot: np.ndarray, frames: np.ndarray, leg: Leg) -> _Globals:
    """The globals two-bone IK on ``leg`` reads, at ``frames`` of the clip with rotations ``rot``."""
    sub = clip.replace(rotations=rot[frames], positions=clip.positions[frames], times=None, meta=clip.meta.replace(bvh=None))
    return _Globals.of(sub, _leg_joints(leg, clip.skeleton.parents))


def _feet_positions(clip: Clip, feet: list[int]) -> np.ndarray:
    """The global positions (T, n, 3) of the joints ``feet``, a block of frames at a time."""
    return forward_kinematics_blocks(clip.rotations, clip.positions, clip.skeleton.parents, np.float64, feet)[1]


def _leg_joints(leg: Leg, parents: np.ndarray) -> list[int]:
    """The joints whose globals two-bone IK on ``leg`` reads."""
    joints = (leg.hip, leg.knee, leg.ankle, leg.toe, parents[leg.hip], parents[leg.knee], parents[leg.ankle])
    return [j for j in joints if j is not None]


@dataclass
class _Globals:
    """Global rotations and positions of a few joints over the whole clip."""

    rotations: np.ndarray  # (T, n, 4)
    positions: np.ndarray  # (T, n, 3)
    column: dict[int, int]  # joint index -> n

    @classmethod
    def of(cls, clip: Clip, joints: list[int]) -> _Globals:
        """``joints``' globals alone (all joints' would double a long clip's memory)."""
        joints = sorted(set(joints))
        grot, gpos = forward_kinematics_blocks(clip.rotations, clip.positions, clip.skeleton.parents, np.float64, joints)
        return cls(grot, gpos, {j: i for i, j in enumerate(joints)})

    def rot(self, joint: int, frames: np.ndarray | slice = slice(None)) -> np.ndarray:
        return self.rotations[frames, self.column[joint]]

    def pos(self, joint: int, frames: np.ndarray | slice = slice(None)) -> np.ndarray:
        return self.positions[frames, self.column[joint]]


def _pull(
    p: np.ndarray, t: np.ndarray, is_key: np.ndarray, up: int, flat: list[int], length: float, fade: int
) -> tuple[np.ndarray, np.ndarray]:
    """For one joint's global positions ``p`` (T, 3): the horizontal move to its planted place, (T, 3),
    and the weight of that move, (T,)."""
    T = len(p)
    speed = np.linalg.norm(np.gradient(p[:, flat], t, axis=0), axis=-1)
    low = p[:, up] - p[:, up].min() < PLANT_HEIGHT * length
    planted = _close(low & (speed < PLANT_SPEED * length), low, fade)
    move, inside = np.zeros((T, 3)), np.zeros(T, dtype=bool)
    for run in runs(planted):
        keys = run[is_key[run]]
        place = np.empty((len(run), 2))
        for a in range(2):
            place[:, a] = np.interp(run, keys, p[keys, flat[a]]) if len(keys) else p[run, flat[a]].mean()
        move[run[:, None], flat] = place - p[run][:, flat]
        inside[run] = True
    if not inside.any():
        return move, np.zeros(T)
    near, dist = _nearest(inside)
    weight = _smoothstep(1.0 - dist / (fade + 1))  # fading out of each run, its edge's move held
    keys_out = is_key & ~inside
    if keys_out.any():
        weight *= _smoothstep(_nearest(keys_out)[1] / (fade + 1))  # and to zero at keys outside a run
    return move[near], weight


def _close(planted: np.ndarray, low: np.ndarray, fade: int) -> np.ndarray:
    """``planted`` with its gaps of up to ``fade`` frames filled where the joint stays low: one contact
    whose speed flickers over the threshold is one run, with one place."""
    idx = np.nonzero(planted)[0]
    a, b = idx[:-1], idx[1:]  # each gap runs from after a to before b
    not_low = np.r_[0, np.cumsum(~low)]
    filled = (b - a > 1) & (b - a <= fade + 1) & (not_low[b] == not_low[a])
    edges = np.zeros(len(planted) + 1, dtype=np.int64)
    np.add.at(edges, a[filled] + 1, 1)
    np.add.at(edges, b[filled], -1)
    return planted | (np.cumsum(edges[:-1]) > 0)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """0 below 0, 1 above 1, and 3x^2 - 2x^3 between: a fade with no kink at its ends."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _nearest(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every frame, the nearest frame where ``mask`` holds (it must hold somewhere) and the distance to it."""
    idx = np.nonzero(mask)[0]
    frames = np.arange(len(mask))
    after = idx[np.clip(np.searchsorted(idx, frames), 0, len(idx) - 1)]
    before = idx[np.clip(np.searchsorted(idx, frames, side="right") - 1, 0, len(idx) - 1)]
    near = np.where(np.abs(frames - before) <= np.abs(after - frames), before, after)
    return near, np.abs(frames - near)


@dataclass
class _Reach:
    """One leg's two-bone IK: its ankle to ``target`` at ``frames``, whose globals are ``rows`` of ``g``."""

    g: _Globals
    leg: Leg
    frames: np.ndarray
    target: np.ndarray
    rows: np.ndarray | slice | None = None

    def pos(self, joint: int) -> np.ndarray:
        return self.g.pos(joint, self._rows)

    def rot(self, joint: int) -> np.ndarray:
        return self.g.rot(joint, self._rows)

    @property
    def _rows(self) -> np.ndarray | slice:
        return self.frames if self.rows is None else self.rows


def _two_bone_ik(rot: np.ndarray, parents: np.ndarray, reaches: list[_Reach]) -> None:
    """Set the local rotations ``rot`` of each reach's hip, knee and ankle at its frames so that the
    ankle reaches its target (as near as the leg allows) and the foot keeps its global rotation;
    the reaches of several legs are worked out together (none may read another's joints)."""

    def stacked(joint_of, kind: str = "pos") -> np.ndarray:
        return np.concatenate([getattr(r, kind)(joint_of(r.leg)) for r in reaches])

    sizes = [len(r.frames) for r in reaches]
    H, K, A = (stacked(lambda leg, n=n: getattr(leg, n)) for n in ("hip", "knee", "ankle"))
    target = np.concatenate([r.target for r in reaches])
    knee = stacked(lambda leg: leg.knee, "rot")
    thigh, shin = K - H, A - K
    l1, l2 = np.linalg.norm(thigh, axis=-1), np.linalg.norm(shin, axis=-1)
    reach = np.clip(np.linalg.norm(target - H, axis=-1), np.abs(l1 - l2) + 1e-6 * (l1 + l2), (l1 + l2) * (1 - 1e-4))
    # The knee's bend axis, from its own plane; where the leg is straight, the axis it has elsewhere.
    axis = np.cross(thigh, shin)
    norm = np.linalg.norm(axis, axis=-1)
    good = norm > 1e-4 * l1 * l2
    local = quat.rotate(quat.conj(knee), axis / np.maximum(norm, 1e-12)[:, None])
    for part in np.split(np.arange(len(good)), np.cumsum(sizes)[:-1]):  # each leg's straight frames from its own bent ones
        ok = good[part]
        if not ok.all():
            fallback = local[part[ok]].mean(axis=0) if ok.any() else np.array([1.0, 0.0, 0.0])
            local[part[~ok]] = fallback / max(np.linalg.norm(fallback), 1e-12)
    axis = quat.rotate(knee, local)
    bend_now = np.arccos(np.clip(np.sum(thigh * shin, axis=-1) / (l1 * l2), -1.0, 1.0))
    bend_new = np.pi - np.arccos(np.clip((l1**2 + l2**2 - reach**2) / (2 * l1 * l2), -1.0, 1.0))
    knee_turn = quat.from_axis_angle(axis, bend_new - bend_now)
    swing = quat.between(K + quat.rotate(knee_turn, shin) - H, target - H)
    g_hip = quat.mul(swing, stacked(lambda leg: leg.hip, "rot"))
    g_knee_parent = quat.mul(swing, stacked(lambda leg: parents[leg.knee], "rot"))
    g_knee = quat.mul(swing, quat.mul(knee_turn, knee))
    g_ankle_parent = quat.mul(g_knee, quat.mul(quat.conj(knee), stacked(lambda leg: parents[leg.ankle], "rot")))
    hip = quat.normalize(quat.mul(quat.conj(stacked(lambda leg: parents[leg.hip], "rot")), g_hip))
    knee_local = quat.normalize(quat.mul(quat.conj(g_knee_parent), g_knee))
    ankle = quat.normalize(quat.mul(quat.conj(g_ankle_parent), stacked(lambda leg: leg.ankle, "rot")))
    at = np.cumsum([0] + sizes)
    for r, a, b in zip(reaches, at[:-1], at[1:]):
        rot[r.frames, r.leg.hip], rot[r.frames, r.leg.knee], rot[r.frames, r.leg.ankle] = hip[a:b], knee_local[a:b], ankle[a:b]
