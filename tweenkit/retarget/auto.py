"""A retarget map found from a skeleton's shape, for rigs whose joint names no shipped map knows.

From the hierarchy and the clip's poses (a zero pose with every bone along X says nothing
about geometry, and one frame of a walk may catch a foot pointing down):

* the pelvis is the first joint with three long branches (two legs and the spine); the
  chest is the first joint up the spine with two long branches (the arms) and another (the
  neck); the legs are the pelvis's other long branches;
* up is the file's Y or Z axis nearest the direction from the feet to the chest; left is
  ``up x forward``, forward being where the toes point on average over the clip; names
  (``L``/``left`` ...) break the tie when there are no toes;
* along each limb, joints are placed by distance: the thigh and the upper arm are the first
  of a limb's first three bones at least 0.6 as long as the longest (a short hip joint or a
  clavicle before them is left out of the leg, and is the shoulder of the arm); the knee, ankle, elbow and wrist are
  the next joints a limb segment's length further on (an inline twist joint in between is
  skipped); the toe is the joint after the ankle; the spine's joints are spread over Spine,
  Spine1 and Spine2; the neck chain ends at the head (before a head-top end marker, or where
  eyes branch off).

Fingers, twist bones, props and IK targets are left out. A skeleton that is not an upright
biped (four limbs reaching the ground, more than two legs, no chest) is refused with the reason.
"""

from __future__ import annotations

import re

import numpy as np

from tweenkit.core.clip import Skeleton
from tweenkit.errors import RetargetError

LONG_BRANCH = 0.18  # of the character's size: a leg, an arm, the spine
SEGMENT = 0.15, 0.10  # leg, arm: how far the next limb joint lies at least (of the height)
LIMB_BONE = 0.6  # a leg starts at the first of its first three bones this long against the longest
ARM_REACH = 0.25  # a hand is at least this far from where its arm branches off (of the height)
END_MARKER = re.compile(r"(end|top|nub|tip|site|null)$", re.IGNORECASE)
MIN_CONFIDENCE = 0.6
SIDE_APART = 0.02  # two joints closer than this (of the height) cannot say which side is which


def _side_from_name(name: str) -> str | None:
    """'L' or 'R' when the name says so (``LeftArm``, ``arm_L``, ``l_upleg``, ``lThigh``, ``Bip01 L Thigh``)."""
    plain = name.rsplit(":", 1)[-1]
    low = plain.lower()
    if "left" in low:
        return "L"
    if "right" in low:
        return "R"
    for side in "LR":
        if re.search(rf"(^|[^A-Za-z]){side}([^A-Za-z]|$)", plain, re.IGNORECASE) or re.match(rf"^{side.lower()}[A-Z]", plain):
            return side
    return None


class _Tree:
    def __init__(self, skeleton: Skeleton, pos: np.ndarray):
        self.sk, self.pos = skeleton, pos
        J = skeleton.num_joints
        self.children = [[] for _ in range(J)]
        for j, p in enumerate(skeleton.parents):
            if p >= 0:
                self.children[p].append(j)
        self.reach = np.zeros(J)  # the longest path down to a leaf
        for j in reversed(range(J)):
            for c in self.children[j]:
                self.reach[j] = max(self.reach[j], self.bone(c) + self.reach[c])
        body = np.ones(J, dtype=bool)  # the character itself: not the single-child chain above it (an extra root far away)
        j = 0
        while len(self.children[j]) == 1:
            body[j] = False
            j = self.children[j][0]
        self.size = float(max(np.ptp(pos[body], axis=0).max(), 1e-9))

    def end_marker(self, j: int) -> bool:
        """A leaf that only marks where a bone ends, by its name (``HeadTop_End``, ``toe_nub``): a tie geometry cannot break."""
        return not self.children[j] and bool(END_MARKER.search(self.sk.names[j]))

    def distance(self, a: int, b: int) -> float:
        return float(np.linalg.norm(self.pos[a] - self.pos[b]))

    def bone(self, j: int) -> float:
        p = self.sk.parents[j]
        return float(np.linalg.norm(self.pos[j] - self.pos[p])) if p >= 0 else 0.0

    def long_children(self, j: int) -> list[int]:
        return [c for c in self.children[j] if self.bone(c) + self.reach[c] > LONG_BRANCH * self.size]

    def main_chain(self, start: int, stop_at_fork: bool = False) -> list[int]:
        """From ``start`` down the child with the longest reach, to a leaf (or a joint with several children)."""
        chain = [start]
        while self.children[chain[-1]] and not (stop_at_fork and len(self.children[chain[-1]]) > 1):
            chain.append(max(self.children[chain[-1]], key=lambda c: self.bone(c) + self.reach[c]))
        return chain


def _pair(tree: _Tree, branches: list[int]) -> list[int]:
    """The two branches most alike in length (two legs among a tail, two arms among others)."""
    best = min(
        ((a, b) for i, a in enumerate(branches) for b in branches[i + 1 :]),
        key=lambda ab: abs(tree.reach[ab[0]] + tree.bone(ab[0]) - tree.reach[ab[1]] - tree.bone(ab[1])),
    )
    return list(best)


def _arm_pair(tree: _Tree, branches: list[int], poses: np.ndarray) -> list[int]:
    """The two arms among the chest's long branches: the pair whose ends get farthest apart in the
    clip's frames, weighed by the square of how alike their lengths are. Length alone pairs a robot's short arm
    with its head; distance alone, a clap's hands with the head."""
    if len(branches) < 2:
        raise RetargetError("no chest: no joint up the body where two arms branch off")
    ends = {b: tree.main_chain(b)[-1] for b in branches}
    size = {b: tree.bone(b) + tree.reach[b] for b in branches}

    def score(a: int, b: int) -> float:
        apart = float(np.linalg.norm(poses[:, ends[a]] - poses[:, ends[b]], axis=-1).max())
        return apart * (min(size[a], size[b]) / max(size[a], size[b], 1e-9)) ** 2

    return list(max(((a, b) for i, a in enumerate(branches) for b in branches[i + 1 :]), key=lambda ab: score(*ab)))


def _leg(tree: _Tree, chain: list[int], height: float) -> dict[str, int]:
    """UpLeg, Leg, Foot (and Toe) along a leg's chain, from the hip down (see the module docstring)."""
    if len(chain) < 3:
        raise RetargetError("a leg with fewer than three joints")
    bones = [tree.bone(chain[i + 1]) for i in range(min(3, len(chain) - 1))]
    at = next(i for i, b in enumerate(bones) if b >= LIMB_BONE * max(bones))
    out = {"UpLeg": chain[at]}
    for name in ("Leg", "Foot"):
        at = next((k for k in range(at + 1, len(chain)) if tree.distance(chain[k], chain[at]) > SEGMENT[0] * height), None)
        if at is None:
            raise RetargetError(f"a leg ends before its {name.lower()}")
        out[name] = chain[at]
    if at + 1 < len(chain) and not tree.end_marker(chain[at + 1]):
        out["Toe"] = chain[at + 1]
    return out


def _arm(tree: _Tree, chain: list[int], height: float) -> dict[str, int]:
    """Hand, ForeArm, Arm (and Shoulder) along an arm's chain, from the hand back: the hand is where
    the fingers fork (or the arm's end), the elbow and the shoulder a segment's length before it.
    An arm too short a chain for all three (a robot's upper arm and forearm, no wrist) is mapped
    from its root outwards instead: Arm, ForeArm, and a Hand only where a joint lies past the elbow."""
    ends = [k for k in range(len(chain)) if not tree.end_marker(chain[k])]
    along = np.cumsum([0.0] + [tree.bone(j) for j in chain[1:]])  # path length from the arm's first joint
    hand = next(
        (k for k in range(len(chain)) if len(tree.children[chain[k]]) >= 2 and along[k] > ARM_REACH * height),
        ends[-1] if ends else len(chain) - 1,
    )
    out = {"Hand": chain[hand]}
    at = hand
    for name in ("ForeArm", "Arm"):
        at = next((k for k in range(at - 1, -1, -1) if tree.distance(chain[k], chain[at]) > SEGMENT[1] * height), None)
        if at is None:
            return _short_arm(tree, chain, height)
        out[name] = chain[at]
    if at > 0:
        out["Shoulder"] = chain[at - 1]
    return out


def _short_arm(tree: _Tree, chain: list[int], height: float) -> dict[str, int]:
    """Arm at the chain's root, ForeArm a segment's length on, Hand a segment further where there is one
    that is not a fork of fingers' tips; fewer than two joints a segment apart is no arm."""
    fork = next((k for k in range(len(chain)) if len(tree.children[chain[k]]) >= 2), len(chain) - 1)
    chain = chain[: fork + 1]  # the fingers' tips past a fork are no hand
    out, at = {"Arm": chain[0]}, 0
    for name in ("ForeArm", "Hand"):
        at = next((k for k in range(at + 1, len(chain)) if tree.distance(chain[k], chain[at]) > SEGMENT[1] * height), None)
        if at is None:
            if name == "ForeArm":
                raise RetargetError("an arm of a single joint: no elbow to bend")
            break
        out[name] = chain[at]
    return out


def _upright(pose: np.ndarray, chest: int, leg_chains: list[list[int]], up: np.ndarray, height: float) -> bool:
    """Whether a pose (the rest pose) stands: the chest well above the feet."""
    return float((pose[chest] - pose[[c[-1] for c in leg_chains]].mean(axis=0)) @ up) > 0.7 * height


def _left_first(
    skeleton: Skeleton, views: list[np.ndarray], up: np.ndarray, legs: list[dict[str, int]]
) -> tuple[list[dict], str]:
    """The two legs, left first, and how that was decided: where the toes point (left is up x forward),
    in the first of ``views`` (the rest pose when it stands, then the clip's frames) whose frames agree;
    else the joints' names."""
    for poses in views if all("Toe" in m for m in legs) else []:
        forward = sum(poses[:, m["Toe"]] - poses[:, m["Foot"]] for m in legs)  # (F, 3)
        votes = np.sign(np.einsum("fk,fk->f", np.cross(up, forward), poses[:, legs[0]["UpLeg"]] - poses[:, legs[1]["UpLeg"]]))
        if abs(votes.sum()) >= 0.75 * len(votes):
            return (legs if votes.sum() > 0 else legs[::-1]), "geometry"
    sides = [_side_from_name(skeleton.names[m["UpLeg"]]) for m in legs]
    if sorted(map(str, sides)) != ["L", "R"]:
        raise RetargetError("cannot tell the left leg from the right: no toes to face by, and names that do not say")
    return (legs if sides[0] == "L" else legs[::-1]), "names"


def _arms_left_first(
    skeleton: Skeleton, views: list[np.ndarray], legs_lr: list[dict[str, int]], arms: list[dict[str, int]], height: float
) -> list[dict[str, int]]:
    """The two arms, left first: the arm on the left leg's side, judged on the line between the two
    arms' joints against the line between the hips, from the shoulders out (a rig whose two
    shoulders sit at one point decides at the elbows or wrists), in the first of ``views`` whose
    frames agree; else the joints' names. Refused when nothing decides it: crossed arms would
    turn every completion inside out."""
    for poses in views:
        hips = poses[:, legs_lr[0]["UpLeg"]] - poses[:, legs_lr[1]["UpLeg"]]
        for joint in ("Arm", "ForeArm", "Hand"):
            line = poses[:, arms[0][joint]] - poses[:, arms[1][joint]]
            apart = np.linalg.norm(line, axis=-1) > SIDE_APART * height
            votes = np.sign(np.einsum("fk,fk->f", hips, line))[apart]
            if len(votes) and abs(votes.sum()) >= 0.75 * len(votes):
                return arms if votes.sum() > 0 else arms[::-1]
    sides = [_side_from_name(skeleton.names[m["Arm"]]) for m in arms]
    if sorted(map(str, sides)) != ["L", "R"]:
        raise RetargetError(
            "cannot tell the left arm from the right: the arms' joints do not sit apart, and their names do not say"
        )
    return arms if sides[0] == "L" else arms[::-1]


def _chest_in(tree: _Tree, branch: int) -> tuple[int, list[int]] | None:
    """Up ``branch`` from the pelvis, the first joint where two arms and a neck branch off, and the
    spine joints on the way; None if the branch ends first."""
    path = [branch]
    while True:
        j = path[-1]
        if len(tree.long_children(j)) >= 2 and len(tree.children[j]) >= 3:
            return j, path
        if not tree.children[j]:
            return None
        path.append(max(tree.children[j], key=lambda c: tree.bone(c) + tree.reach[c]))


def _spine_and_head(tree: _Tree, spine: list[int], neck_branch: list[int]) -> dict[str, int]:
    """LaFAN1's Spine/Spine1/Spine2 picked along ``spine`` by place, and the Neck and Head of the
    longest ``neck_branch`` (end markers left out)."""
    names = ["Spine", "Spine2"] if len(spine) == 2 else ["Spine", "Spine1", "Spine2"]
    if len(spine) == 1:
        picks = [spine[0]]
    elif len(spine) == 2:
        picks = [spine[0], spine[-1]]
    else:
        picks = [spine[0], spine[len(spine) // 2], spine[-1]]
    joints = dict(zip(names, picks))
    if neck_branch:
        neck = tree.main_chain(max(neck_branch, key=lambda c: tree.bone(c) + tree.reach[c]), stop_at_fork=True)
        while len(neck) > 1 and tree.end_marker(neck[-1]):
            neck.pop()
        joints["Head"] = neck[-1]
        if len(neck) > 1:
            joints["Neck"] = neck[0]
    return joints


def detect(
    skeleton: Skeleton, poses: np.ndarray, rest: np.ndarray | None = None
) -> tuple[dict[str, int], str, float, dict[str, str]]:
    """LaFAN1 joint -> source joint index, the up axis ("Y"/"Z"), a confidence in [0, 1], and how
    the sides were decided ({"sides": "geometry" | "names"}). ``poses (F, J, 3)``: global joint
    positions of some frames of the clip; ``rest (J, 3)``: the rest pose's, used for left and right
    when it stands. Raises RetargetError with the reason when the skeleton is not an upright biped."""
    pos = poses[0]
    tree = _Tree(skeleton, pos)
    pelvis = next((j for j in range(skeleton.num_joints) if len(tree.long_children(j)) >= 3), None)
    if pelvis is None:
        raise RetargetError("no joint where two legs and a spine meet")

    branches = tree.long_children(pelvis)
    found = [(b, _chest_in(tree, b)) for b in branches]
    spines = [(b, r) for b, r in found if r is not None]
    if not spines:
        raise RetargetError("no chest: no joint up the body where two arms branch off")
    spine_branch, (chest, spine) = spines[0]
    others = [b for b in branches if b != spine_branch]
    if len(others) < 2:
        raise RetargetError("fewer than two legs")
    if len(others) > 3:
        raise RetargetError(f"{len(others)} legs branch from the pelvis: not a biped")
    legs = _pair(tree, others)
    arm_branches = tree.long_children(chest)
    arms = _arm_pair(tree, arm_branches, poses)
    neck_branch = [c for c in tree.children[chest] if c not in arms]
    leg_chains = [tree.main_chain(b) for b in legs]
    arm_chains = [tree.main_chain(b) for b in arms]
    feet = poses[:, [c[-1] for c in leg_chains]].mean(axis=1)  # (F, 3)
    rise = (poses[:, chest] - feet).mean(axis=0)
    axis = int(np.argmax(np.abs(rise)))
    if axis not in (1, 2) or rise[axis] < 0:
        raise RetargetError("the character does not stand upright, Y-up or Z-up")
    up, up_vec = "YZ"[axis - 1], np.eye(3)[axis]
    height = float(rise[axis])
    hands = poses[:, [c[-1] for c in arm_chains]]  # (F, 2, 3)
    if float(((hands - feet[:, None]) @ up_vec).mean(axis=0).min()) < 0.25 * height:
        raise RetargetError("4 limbs of equal length reach the ground: a quadruped, not a biped")
    back = (poses[:, chest] - poses[:, pelvis]).mean(axis=0)
    spine_up = float(back @ up_vec / max(np.linalg.norm(back), 1e-9))

    leg_maps = [_leg(tree, c, height) for c in leg_chains]
    arm_maps = [_arm(tree, c, height) for c in arm_chains]
    how: dict[str, str] = {}
    views = ([rest[None]] if rest is not None and _upright(rest, chest, leg_chains, up_vec, height) else []) + [poses]
    legs_lr, how["sides"] = _left_first(skeleton, views, up_vec, leg_maps)
    arms_lr = _arms_left_first(skeleton, views, legs_lr, arm_maps, height)

    joints = {"Hips": pelvis}
    for side, leg, arm in zip(("Left", "Right"), legs_lr, arms_lr):
        joints.update({side + k: v for k, v in leg.items()})
        joints.update({side + k: v for k, v in arm.items()})
    joints |= _spine_and_head(tree, spine, neck_branch)
    lengths = [sum(tree.bone(j) for j in c) for c in (leg_chains + arm_chains)]
    confidence = float(
        min(spine_up, 1 - abs(lengths[0] - lengths[1]) / max(lengths[:2]), 1 - abs(lengths[2] - lengths[3]) / max(lengths[2:]))
    )
    if confidence < MIN_CONFIDENCE:
        raise RetargetError(
            f"not recognised as a humanoid (confidence {confidence:.2f}: limbs of unequal length or a bent spine)"
        )
    return joints, up, confidence, how
