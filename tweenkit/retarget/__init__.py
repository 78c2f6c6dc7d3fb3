"""Retargeting onto the LaFAN1 skeleton and back (see ``solve.py`` for the method)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tweenkit.core.clip import Clip, Skeleton
from tweenkit.retarget.maps import RetargetMap, auto_map, find_map, load_maps, map_files, named_map
from tweenkit.retarget.solve import Retargeter

_CACHE: dict[tuple, Retargeter] = {}


def skeleton_retargeter(
    sk: Skeleton, map_choice: str | Path | None = None, path: str | Path | None = None, clip: Clip | None = None
) -> Retargeter:
    """A Retargeter for a skeleton before twist calibration, with the map named or detected (by joint
    names, else by shape, judged on ``clip``); reused for identical skeletons."""
    key = (tuple(sk.names), sk.parents.tobytes(), sk.offsets.tobytes(), sk.rest_rotations.tobytes(), str(map_choice))
    if key not in _CACHE:
        if len(_CACHE) > 256:
            _CACHE.clear()
        _CACHE[key] = Retargeter(sk, find_map(sk, map_choice, path, clip))
    return _CACHE[key]


def retargeter_for(
    clip: Clip, map_choice: str | Path | None = None, path: str | Path | None = None, frames: np.ndarray | None = None
) -> Retargeter:
    """The Retargeter for ``clip``: its skeleton's, with each joint's twist calibrated on the clip's motion
    (on ``frames`` only when given: the keys of a completion, never the frames it is to fill)."""
    base = skeleton_retargeter(clip.skeleton, map_choice, path, clip)
    return base.calibrated(clip if frames is None else clip.frames(frames))


def to_lafan1(clip: Clip, map_choice: str | Path | None = None) -> Clip:
    """The clip retargeted onto the LaFAN1 skeleton (Y up, centimetres)."""
    return retargeter_for(clip, map_choice).to_lafan1(clip)


def onto_skeleton(lafan: Clip, skeleton: Skeleton, map_choice: str | Path | None = None) -> Clip:
    """A LaFAN1 clip played on another character's skeleton (the way back of :func:`to_lafan1`);
    its joints without a LaFAN1 counterpart (fingers, extra roots) hold their rest pose."""
    rt = skeleton_retargeter(skeleton, map_choice)
    T, J = lafan.num_frames, skeleton.num_joints
    rest_rot = np.broadcast_to(skeleton.rest_rotations, (T, J, 4)).copy()
    rest_pos = np.broadcast_to(skeleton.offsets, (T, J, 3)).copy()
    rot, pos = rt.from_lafan1(lafan.rotations, lafan.positions, rest_rot, rest_pos)
    translated = np.zeros(J, dtype=bool)
    translated[[0, rt.pairs[0]]] = True  # the root and the hips carry the path
    return Clip(skeleton, rot, pos, fps=lafan.fps, translated=translated, times=lafan.times)


__all__ = [
    "RetargetMap",
    "Retargeter",
    "auto_map",
    "find_map",
    "named_map",
    "load_maps",
    "map_files",
    "to_lafan1",
    "onto_skeleton",
    "retargeter_for",
    "skeleton_retargeter",
]
