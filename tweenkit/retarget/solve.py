"""Rotation transfer between a source skeleton and LaFAN1 through a shared T-pose.

Both skeletons are posed the same way (legs down, spine up, arms out to the sides, feet
forward, character facing +Z, Y up), solving joints from the root outwards so that each
joint's bone to its mapped child points the canonical way; the hips and the chest fix
their twist with the hip and shoulder lines. For each mapped pair (source s, LaFAN1 t)
the constant offset ``C = Rs^-1 Rt`` then carries bone direction and twist over exactly:
``Gt = Gs C`` per frame. A LaFAN1 joint without a source joint takes its share of its
chain's rotation (interpolated between the nearest mapped joints by arc length). The
hip trajectory is scaled by the ratio of hip heights. Going back runs the construction
the other way; source joints without a LaFAN1 counterpart take their own local rotations
from a fallback (the SLERP of their own keys).
"""

from __future__ import annotations

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import (
    Clip,
    Skeleton,
    forward_kinematics,
    forward_kinematics_blocks,
    global_rotations,
    inverse_kinematics,
    joint_generations,
)
from tweenkit.core.meta import ClipMeta
from tweenkit.core.timeline import blocks
from tweenkit.retarget.maps import RetargetMap
from tweenkit.retarget.twist import calibrate

UP, DOWN = np.array([0.0, 1.0, 0.0]), np.array([0.0, -1.0, 0.0])
LEFT, RIGHT, FORWARD = np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])

# LaFAN1 joint -> (primary child, canonical T-pose direction of that bone)
CHAIN = {
    "Hips": ("Spine", UP),
    "LeftUpLeg": ("LeftLeg", DOWN),
    "LeftLeg": ("LeftFoot", DOWN),
    "LeftFoot": ("LeftToe", FORWARD),
    "RightUpLeg": ("RightLeg", DOWN),
    "RightLeg": ("RightFoot", DOWN),
    "RightFoot": ("RightToe", FORWARD),
    "Spine": ("Spine1", UP),
    "Spine1": ("Spine2", UP),
    "Spine2": ("Neck", UP),
    "Neck": ("Head", UP),
    "LeftShoulder": ("LeftArm", LEFT),
    "LeftArm": ("LeftForeArm", LEFT),
    "LeftForeArm": ("LeftHand", LEFT),
    "RightShoulder": ("RightArm", RIGHT),
    "RightArm": ("RightForeArm", RIGHT),
    "RightForeArm": ("RightHand", RIGHT),
}
# Unmapped, these move with their parent instead of taking a share of the limb's swing: a rig
# without clavicles swings its arms at the shoulder joint, and the clavicle should stay put.
RIGID_IF_UNMAPPED = {"LeftShoulder", "RightShoulder"}
# joints whose twist is fixed by a left-right line
TWIST = {"Hips": ("LeftUpLeg", "RightUpLeg"), "Spine2": ("LeftShoulder", "RightShoulder")}
LEG = ("LeftUpLeg", "LeftLeg", "LeftFoot")
FEET = ("LeftFoot", "LeftToe", "RightFoot", "RightToe")

CALIBRATION_PASSES = 3
Z_UP_TO_Y_UP = quat.from_euler(np.array([-90.0, 0.0, 0.0]), "XYZ")


def _tpose(skeleton: Skeleton, roles: dict[int, tuple], root_rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve local rotations so each role's bone points its way. Returns global rotations, positions (J, ...).
    Joints are solved in order, parents first: each sees the globals its ancestors' solved rotations give,
    worked out only along the bones it needs (its own, to its child, to its twist joints)."""
    local = skeleton.rest_rotations.copy()
    local[0] = quat.mul(root_rotation, local[0])
    parents, offsets = skeleton.parents, skeleton.offsets
    final: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # joints before the one being solved: their globals are settled

    def globals_of(k: int, fresh: dict) -> tuple[np.ndarray, np.ndarray]:
        if k in final or k in fresh:
            return final.get(k) or fresh[k]
        if parents[k] < 0:
            fresh[k] = (local[k], offsets[k])
        else:
            g, p = globals_of(int(parents[k]), fresh)
            fresh[k] = (quat.mul(g, local[k]), p + quat.rotate(g, offsets[k]))
        return fresh[k]

    for j in sorted(roles):
        for k in range(len(final), j):
            final[k] = globals_of(k, {})
        child, direction, twist = roles[j]
        fresh: dict = {}
        g_j, p_j = globals_of(j, fresh)
        v = globals_of(child, fresh)[1] - p_j
        if np.linalg.norm(v) < 1e-9:
            continue
        s = globals_of(twist[0], fresh)[1] - globals_of(twist[1], fresh)[1] if twist is not None else None
        if s is not None and np.linalg.norm(np.cross(v, s)) > 1e-3 * np.linalg.norm(v) * np.linalg.norm(s):
            r = quat.from_two_axes(direction, LEFT, v, s)
        else:
            r = quat.between(v, direction)
        new_global = quat.mul(r, g_j)
        parent_g = globals_of(int(parents[j]), fresh)[0] if parents[j] >= 0 else quat.IDENTITY
        local[j] = quat.mul(quat.conj(parent_g), new_global)
    return forward_kinematics(local, offsets, parents)


def _hip_height(global_pos: np.ndarray, hips: int, feet: list[int]) -> float:
    """Height of the hips above the lowest foot joint in the T-pose (extra roots on the ground do not count)."""
    return float(global_pos[hips, 1] - global_pos[feet, 1].min())


class Retargeter:
    """Transfers motion between ``source`` (a skeleton the map fits) and LaFAN1."""

    def __init__(self, source: Skeleton, rmap: RetargetMap, target: Skeleton | None = None):
        self.source = source
        self.map = rmap
        self.target = target or Skeleton.lafan1()
        tnames = self.target.names
        self.pairs = {self.target.index(t): s for t, s in rmap.source_indices(source).items()}  # t -> s
        self.axis = Z_UP_TO_Y_UP if rmap.up == "Z" else quat.IDENTITY.copy()
        self.scale = self._unit_scale()

        t_roles = {tnames.index(j): (tnames.index(c), d, self._twist(j, tnames.index)) for j, (c, d) in CHAIN.items()}
        self.t_rot, self.t_pos = _tpose(self.target, t_roles, quat.IDENTITY)
        s_roles = {}
        for t, s in self.pairs.items():
            child = self._mapped_descendant(t)
            if child is None:
                continue
            name = tnames[t]
            twist = None
            if name in TWIST and all(tnames.index(x) in self.pairs for x in TWIST[name]):
                twist = tuple(self.pairs[tnames.index(x)] for x in TWIST[name])
            s_roles[s] = (self.pairs[child], CHAIN[name][1], twist)
        self.s_rot, s_pos = _tpose(source, s_roles, self.axis)
        hips = tnames.index("Hips")
        feet = [tnames.index(n) for n in FEET if tnames.index(n) in self.pairs]
        self.ratio = _hip_height(self.t_pos, hips, feet) / max(
            _hip_height(s_pos, self.pairs[hips], [self.pairs[f] for f in feet]) * self.scale, 1e-9
        )
        self.offset = {t: quat.mul(quat.conj(self.s_rot[s]), self.t_rot[t]) for t, s in self.pairs.items()}
        self.turn: dict[int, np.ndarray] = {}  # unmapped LaFAN1 joint -> twist calibration (local)
        self.twist_deg: dict[str, float] = {}
        self._plan_unmapped()
        mapped = np.isin(np.arange(source.num_joints), list(self.pairs.values()))
        # The source joints without a LaFAN1 counterpart, by generation: the only ones from_lafan1 chains.
        self._unmapped_generations = [js[~mapped[js]] for js in joint_generations(source.parents) if (~mapped[js]).any()]

    def _twist(self, name: str, index) -> tuple[int, int] | None:
        return tuple(index(x) for x in TWIST[name]) if name in TWIST else None

    def _unit_scale(self) -> float:
        if self.map.units != "auto":
            return float(self.map.units)
        idx = self.map.source_indices(self.source)
        leg = [idx[j] for j in LEG if j in idx]
        length = sum(np.linalg.norm(self.source.offsets[j]) for j in leg[1:])
        if length <= 0:
            length = float(np.ptp(self.source.rest_pose().global_transforms()[1][0][:, 1]))
        return 100.0 if length < 5.0 else 1.0

    def _mapped_descendant(self, t: int) -> int | None:
        """First mapped joint along ``t``'s primary chain below it."""
        name = self.target.names[t]
        while name in CHAIN:
            name = CHAIN[name][0]
            j = self.target.index(name)
            if j in self.pairs:
                return j
        return None

    def _plan_unmapped(self) -> None:
        """For each unmapped LaFAN1 joint: (ancestor, descendant or None, fraction along the chain)."""
        self.unmapped = []
        lengths = np.linalg.norm(self.target.offsets, axis=-1)
        for t in range(self.target.num_joints):
            if t in self.pairs:
                continue
            a = int(self.target.parents[t])
            dist_a = lengths[t]
            while a not in self.pairs:
                dist_a += lengths[a]
                a = int(self.target.parents[a])
            d = None
            name = self.target.names[t]
            dist_d = 0.0
            while name in CHAIN and name not in RIGID_IF_UNMAPPED:
                name = CHAIN[name][0]
                j = self.target.index(name)
                dist_d += lengths[j]
                if j in self.pairs:
                    d = j
                    break
            frac = dist_a / (dist_a + dist_d) if d is not None else 0.0
            self.unmapped.append((t, a, d, frac))

    # --- source -> LaFAN1 ----------------------------------------------------------

    def bone_directions(self) -> np.ndarray:
        """(22, 3) each LaFAN1 joint's bone direction in the T-pose; NaN for a leaf (toes, head, hands)."""
        return np.array([CHAIN[n][1] if n in CHAIN else [np.nan] * 3 for n in self.target.names])

    @property
    def missing(self) -> list[str]:
        """The LaFAN1 joints the source lacks: the network gets them from the calibrated rest pose
        (their parents carry them), and nothing is written back for them."""
        return [n for t, n in enumerate(self.target.names) if t not in self.pairs]

    def calibrated(self, clip: Clip) -> Retargeter:
        """A copy whose offsets also bring each joint's twist to the canonical one, judged from ``clip``'s motion.

        See :mod:`tweenkit.retarget.twist`. Interpolated (unmapped) LaFAN1 joints are turned too, so a
        clip that comes out of this is already canonical: retargeting it again changes nothing.
        ``twist_deg`` records the turn given to each LaFAN1 joint."""
        import copy

        rt = copy.copy(self)
        rt.offset, rt.turn = dict(self.offset), dict(self.turn)
        bones = self.bone_directions()
        total = np.tile(quat.IDENTITY, (self.target.num_joints, 1))
        gs = quat.mul(self.axis, global_rotations(clip.rotations, clip.skeleton.parents))  # the source's, Y up
        for _ in range(CALIBRATION_PASSES):  # later passes settle joints interpolated from corrected ones
            d = quat.mul(rt._lafan1_globals(gs), quat.conj(self.t_rot))
            world = calibrate(d, self.target.parents, self.target.names, bones)
            total = quat.mul(total, world)
            local = quat.mul(quat.conj(self.t_rot), quat.mul(world, self.t_rot))
            joints = range(1, self.target.num_joints)  # every joint but the root, whatever the rig maps
            before = np.stack([rt.offset[t] if t in rt.offset else rt.turn.get(t, quat.IDENTITY) for t in joints])
            after = quat.mul(before, local[1:])
            for k, t in enumerate(joints):
                (rt.offset if t in rt.offset else rt.turn)[t] = after[k]
        angles = np.degrees(quat.angle(total, quat.IDENTITY))
        rt.twist_deg = {n: round(float(a), 2) for n, a in zip(self.target.names[1:], angles[1:])}
        return rt

    def _source_globals(self, clip: Clip) -> tuple[np.ndarray, np.ndarray]:
        """The source's global rotations (T, Js, 4) and its hips' global position (T, 3), Y up, in cm
        (the other joints' positions are not needed: LaFAN1 takes its own bones)."""
        hips = self.pairs[self.target.index("Hips")]
        parents = clip.skeleton.parents
        _, hips_at = forward_kinematics_blocks(clip.rotations, clip.positions, parents, np.float64, [hips])
        gs = global_rotations(clip.rotations, parents)
        return quat.mul(self.axis, gs), quat.rotate(self.axis, hips_at[:, 0]) * self.scale

    def _lafan1_globals(self, gs: np.ndarray) -> np.ndarray:
        """LaFAN1 global rotations (T, 22, 4) from the source's (Y up)."""
        T, J = gs.shape[0], self.target.num_joints
        gt = np.zeros((T, J, 4))
        ts, ss = list(self.pairs), list(self.pairs.values())
        gt[:, ts] = quat.mul(gs[:, ss], np.stack([self.offset[t] for t in ts]))  # every mapped joint at once
        for t, a, d, frac in self.unmapped:
            delta_a = quat.mul(gt[:, a], quat.conj(self.t_rot[a]))
            delta = delta_a if d is None else quat.slerp(delta_a, quat.mul(gt[:, d], quat.conj(self.t_rot[d])), np.full(T, frac))
            gt[:, t] = quat.mul(delta, self.t_rot[t] if t not in self.turn else quat.mul(self.t_rot[t], self.turn[t]))
        return gt

    def to_lafan1(self, clip: Clip) -> Clip:
        """The clip on the LaFAN1 skeleton (Y up, cm)."""
        gs, hips_at = self._source_globals(clip)
        gt = self._lafan1_globals(gs)
        T, J = clip.num_frames, self.target.num_joints
        hips = self.target.index("Hips")
        positions = np.broadcast_to(self.target.offsets, (T, J, 3)).copy()
        positions[:, hips] = hips_at * self.ratio
        local, _ = inverse_kinematics(gt, np.zeros((T, J, 3)), self.target.parents)
        return Clip(
            self.target,
            quat.make_continuous(local),
            positions,
            fps=clip.fps,
            meta=ClipMeta(retarget_map=self.map.name, up="Y"),
            times=clip.times,
        )

    # --- LaFAN1 -> source ----------------------------------------------------------

    def from_lafan1(
        self,
        rotations: np.ndarray,
        positions: np.ndarray,
        fallback_rot: np.ndarray,
        fallback_pos: np.ndarray,
        in_place: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """LaFAN1 local rotations/positions (T, 22, ...) -> source local rotations/positions.

        Source joints without a LaFAN1 counterpart take ``fallback_rot/pos`` (T, Js, ...); with
        ``in_place`` the result is written into those arrays. Worked out a block of frames at a
        time (a long clip's temporaries stay small).
        """
        rot, pos = (fallback_rot, fallback_pos) if in_place else (np.empty(fallback_rot.shape), np.empty(fallback_pos.shape))
        for b in blocks(len(rotations)):
            rot[b], pos[b] = self._from_lafan1(rotations[b], positions[b], fallback_rot[b], fallback_pos[b])
        return rot, pos

    def _from_lafan1(
        self, rotations: np.ndarray, positions: np.ndarray, fallback_rot: np.ndarray, fallback_pos: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        hips_t = self.target.index("Hips")
        if self.target.parents[hips_t] < 0:  # LaFAN1's hips are its root: only the rotations need the chain
            gt, hips_at = global_rotations(rotations, self.target.parents), positions[:, hips_t].astype(np.float64)
        else:
            gt, pt = forward_kinematics(rotations, positions, self.target.parents)
            hips_at = pt[:, hips_t]
        inv_axis = quat.conj(self.axis)
        ts = list(self.pairs)
        every = quat.mul(inv_axis, quat.mul(gt[:, ts], quat.conj(np.stack([self.offset[t] for t in ts]))))
        hips_s = self.pairs[hips_t]
        hips_world = quat.rotate(inv_axis, hips_at / self.ratio) / self.scale
        parents = self.source.parents
        mapped = np.fromiter(self.pairs.values(), dtype=np.int64, count=len(self.pairs))  # the columns of ``every``
        rot = fallback_rot.copy()
        pos = fallback_pos.copy()
        # Global rotations: a mapped joint's is its LaFAN1 counterpart's; only the others (extra roots,
        # twist and end joints) take theirs from their parents and fallbacks, a generation at a time.
        g = np.empty(rot.shape)
        g[:, mapped] = every
        for js in self._unmapped_generations:
            par = parents[js]
            g[:, js[par < 0]] = rot[:, js[par < 0]]
            g[:, js[par >= 0]] = quat.mul(g[:, par[par >= 0]], rot[:, js[par >= 0]])
        par = parents[mapped]
        rot[:, mapped[par < 0]] = every[:, par < 0]
        rot[:, mapped[par >= 0]] = quat.mul(quat.conj(g[:, par[par >= 0]]), every[:, par >= 0])
        # The hips go where LaFAN1's are: the joints above them carry their fallback translations.
        chain = [hips_s]
        while parents[chain[-1]] >= 0:
            chain.append(int(parents[chain[-1]]))
        above = np.zeros(hips_world.shape)
        for j in reversed(chain[1:]):  # from the root down to the hips' parent
            above = pos[:, j] if parents[j] < 0 else above + quat.rotate(g[:, parents[j]], pos[:, j])
        pos[:, hips_s] = hips_world if len(chain) == 1 else quat.rotate(quat.conj(g[:, chain[1]]), hips_world - above)
        return quat.normalize(rot), pos
