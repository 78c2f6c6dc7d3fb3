"""Skeleton and Clip, the in-memory model every format reads into, and forward kinematics.

Units are whatever the source file uses until a retarget map converts them; LaFAN1
clips are Y-up centimetres. Quaternions follow :mod:`tweenkit.core.quat` (w first).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit.core import quat
from tweenkit.core.meta import ClipMeta
from tweenkit.core.timeline import blocks
from tweenkit.errors import FormatError

LAFAN1_JSON = Path(__file__).parent.parent / "data" / "lafan1_skeleton.json"


@dataclass
class Skeleton:
    """A joint hierarchy.

    names : list of J joint names, parents before children.
    parents : (J,) int, -1 for a root.
    offsets : (J, 3) float64, rest translation of each joint in its parent's frame.
    rest_rotations : (J, 4) float64, rest/pre-rotation of each joint (identity for BVH).
    end_sites : {joint index: (3,) offset} for BVH ``End Site`` leaves.
    """

    names: list[str]
    parents: np.ndarray
    offsets: np.ndarray
    rest_rotations: np.ndarray | None = None
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.parents = np.asarray(self.parents, dtype=np.int64)
        self.offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3)
        if self.rest_rotations is None:
            self.rest_rotations = np.tile(quat.IDENTITY, (len(self.names), 1))
        for j, p in enumerate(self.parents):
            if p >= j:
                raise ValueError(f"joint {self.names[j]!r} comes before its parent")

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def children(self, j: int) -> list[int]:
        return [int(c) for c in np.nonzero(self.parents == j)[0]]

    def rest_pose(self) -> Clip:
        """A one-frame clip in the rest pose."""
        return Clip(self, self.rest_rotations[None].copy(), self.offsets[None].copy(), fps=30.0)

    @classmethod
    def lafan1(cls) -> Skeleton:
        """The canonical 22-joint LaFAN1 skeleton (Y-up, cm)."""
        data = json.loads(LAFAN1_JSON.read_text())
        return cls(data["joints"], np.array(data["parents"]), np.array(data["offsets"]))


@dataclass
class Clip:
    """An animation on a skeleton.

    rotations : (T, J, 4) float64, local joint rotations (unit quaternions, w first).
    positions : (T, J, 3) float64, local joint translations; a joint without animated
        translation holds its rest offset. ``positions[:, 0]`` is the root trajectory.
    fps : frames per second (nominal, when ``times`` is given).
    translated : (J,) bool, which joints carry animated translation (BVH position channels).
    meta : what the clip carries besides its poses (:class:`tweenkit.core.meta.ClipMeta`): its name,
        whether every frame is a key, the BVH layout a writer reproduces, ...
    times : (T,) float64 seconds of each frame, for formats whose samples need not be evenly
        spaced (USD, glTF); None means ``arange(T) / fps``.
    """

    skeleton: Skeleton
    rotations: np.ndarray
    positions: np.ndarray
    fps: float = 30.0
    translated: np.ndarray | None = None
    meta: ClipMeta = field(default_factory=ClipMeta)
    times: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.rotations = np.asarray(self.rotations, dtype=np.float64)
        self.positions = np.asarray(self.positions, dtype=np.float64)
        if self.times is not None:
            self.times = np.asarray(self.times, dtype=np.float64)
        if self.translated is None:
            self.translated = np.zeros(self.skeleton.num_joints, dtype=bool)
            self.translated[0] = True

    @property
    def num_frames(self) -> int:
        return self.rotations.shape[0]

    @property
    def frame_times(self) -> np.ndarray:
        """(T,) seconds of each frame."""
        return self.times if self.times is not None else np.arange(self.num_frames) / self.fps

    def evenly_spaced(self) -> bool:
        """Whether the frames are evenly spaced in time (within 0.1%: times stored as float32 wobble)."""
        if self.times is None or self.num_frames < 3:
            return True
        steps = np.diff(self.times)
        return bool(np.ptp(steps) <= 1e-3 * steps.mean())

    def frame_step(self) -> float:
        """The spacing of evenly spaced frames in seconds; a FormatError when they are not evenly spaced."""
        if not self.evenly_spaced():
            raise FormatError("frames are not evenly spaced in time (use `complete --fps` to resample)")
        if self.times is None or self.num_frames < 2:
            return 1.0 / self.fps
        return float(np.diff(self.times).mean())

    def replace(self, **changes: Any) -> Clip:
        return dataclasses.replace(self, **changes)

    def frames(self, index: np.ndarray | slice) -> Clip:
        """A clip made of the selected frames (at their own times)."""
        times = self.frame_times[index]
        return self.replace(
            rotations=self.rotations[index], positions=self.positions[index], times=times, meta=self.meta.frames(index)
        )

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Global rotations (T, J, 4) and positions (T, J, 3)."""
        return forward_kinematics(self.rotations, self.positions, self.skeleton.parents)


def forward_kinematics(rotations, positions, parents) -> tuple:
    """Local to global, numpy or torch alike.

    rotations : (..., J, 4) local quaternions; positions : (..., J, 3) local translations;
    parents : (J,) with parents before children. Returns global (rotations, positions).
    numpy works a generation of joints at a time (all joints at one depth in one product).
    """
    if type(rotations).__module__.startswith("torch"):
        return _forward_kinematics_torch(rotations, positions, parents)
    return _forward_kinematics_numpy(rotations, positions, parents)


def global_rotations(rotations: np.ndarray, parents) -> np.ndarray:
    """The global rotations alone of :func:`forward_kinematics` (numpy), the same bits."""
    return _forward_kinematics_numpy(rotations, None, parents)[0]


def _forward_kinematics_numpy(rotations: np.ndarray, positions: np.ndarray | None, parents) -> tuple:
    parents = np.asarray(parents)
    grot = np.empty(np.shape(rotations), dtype=np.float64)
    gpos = None if positions is None else np.empty(np.shape(positions), dtype=np.float64)
    roots, *generations = joint_generations(parents)
    grot[..., roots, :] = rotations[..., roots, :]
    if gpos is not None:
        gpos[..., roots, :] = positions[..., roots, :]
    for joints in generations:
        up = parents[joints]
        above = grot[..., up, :]
        grot[..., joints, :] = quat.mul(above, rotations[..., joints, :])
        if gpos is not None:
            gpos[..., joints, :] = gpos[..., up, :] + quat.rotate(above, positions[..., joints, :])
    return grot, gpos


def joint_generations(parents: np.ndarray) -> list[np.ndarray]:
    """Joint indices by depth: the roots, their children, their grandchildren, ... (cached per hierarchy)."""
    parents = np.asarray(parents)
    return _generations(parents.tobytes(), parents.dtype.str)


@functools.lru_cache(maxsize=64)
def _generations(parents: bytes, dtype: str) -> list[np.ndarray]:
    par = np.frombuffer(parents, dtype=dtype)
    depth = np.zeros(len(par), dtype=np.int64)
    for j, p in enumerate(par):
        depth[j] = depth[p] + 1 if p >= 0 else 0
    return [np.flatnonzero(depth == d) for d in range(int(depth.max()) + 1 if len(par) else 0)]


def _forward_kinematics_torch(rotations, positions, parents) -> tuple:
    """:func:`forward_kinematics` for torch tensors, joint by joint (differentiable, no in-place writes)."""
    import torch

    grot = [rotations[..., 0, :]]
    gpos = [positions[..., 0, :]]
    for j in range(1, len(parents)):
        p = int(parents[j])
        if p < 0:  # another root
            grot.append(rotations[..., j, :])
            gpos.append(positions[..., j, :])
            continue
        grot.append(quat.mul(grot[p], rotations[..., j, :]))
        gpos.append(gpos[p] + quat.rotate(grot[p], positions[..., j, :]))
    return torch.stack(grot, dim=-2), torch.stack(gpos, dim=-2)


def forward_kinematics_blocks(
    rotations: np.ndarray, positions: np.ndarray, parents, dtype=np.float32, joints: list[int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`forward_kinematics` of a (T, J, ...) clip a block of frames at a time, into arrays of
    ``dtype`` (float32 for metrics: a long clip's globals then take half the memory, and no
    temporary is bigger than a block); with ``joints``, those joints' globals alone, (T, n, ...)."""
    T, J = rotations.shape[:2]
    parents = np.asarray(parents)
    chain, cols = slice(None), slice(None)
    if joints is not None:  # only the joints and their ancestors are worked out
        chain, parents, cols = ancestry(parents, joints)
    n = J if joints is None else len(joints)
    grot, gpos = np.empty((T, n, 4), dtype=dtype), np.empty((T, n, 3), dtype=dtype)
    for b in blocks(T):
        r, p = forward_kinematics(rotations[b][:, chain], positions[b][:, chain], parents)
        grot[b], gpos[b] = r[:, cols], p[:, cols]
    return grot, gpos


def ancestry(parents: np.ndarray, joints: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hierarchy cut down to ``joints`` and their ancestors: those joints (in order, parents
    first), their parents within it, and where each of ``joints`` is in it."""
    keep = np.zeros(len(parents), dtype=bool)
    for j in joints:
        while j >= 0 and not keep[j]:
            keep[j], j = True, parents[j]
    chain = np.flatnonzero(keep)
    at = np.full(len(parents), -1)
    at[chain] = np.arange(len(chain))
    sub = np.where(parents[chain] >= 0, at[np.maximum(parents[chain], 0)], -1)
    return chain, sub, at[np.asarray(joints, dtype=np.int64)]


def inverse_kinematics(global_rotations: np.ndarray, global_positions: np.ndarray, parents) -> tuple[np.ndarray, np.ndarray]:
    """Global to local (numpy): the inverse of :func:`forward_kinematics`."""
    lrot = global_rotations.copy()
    lpos = global_positions.copy()
    par = np.asarray(parents)
    child = np.nonzero(par >= 0)[0]
    pj = par[child]
    inv_parent = quat.conj(global_rotations[..., pj, :])
    lrot[..., child, :] = quat.mul(inv_parent, global_rotations[..., child, :])
    lpos[..., child, :] = quat.rotate(inv_parent, global_positions[..., child, :] - global_positions[..., pj, :])
    return lrot, lpos
