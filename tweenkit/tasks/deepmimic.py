"""DeepMimic reference motions (``humanoid3d_*.txt``) as clips: a training source, not a user-facing format.

A character file (``characters/humanoid3d.txt``) gives the joints: names, parents, the offset of
each from its parent (metres, Y up) and a type: ``spherical`` (a quaternion per frame, w first),
``revolute`` (one angle, radians, about the joint's Z axis: knees and elbows), ``fixed`` (no
channel: the wrists) or ``none`` (the root). A motion file's frames are, in order: the frame's
duration, the root position (3), the root rotation (w, x, y, z), then each joint's channels in the
character file's order. Clips come out in centimetres, as BVH clips do.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Clip, Skeleton
from tweenkit.core.meta import ClipMeta
from tweenkit.errors import FormatError

CM_PER_M = 100.0
WIDTH = {"none": 0, "spherical": 4, "revolute": 1, "fixed": 0}


def character(text: str, source: str = "character") -> tuple[Skeleton, list[str]]:
    """The skeleton of a DeepMimic character file (offsets in cm) and each joint's type."""
    try:
        joints = json.loads(text)["Skeleton"]["Joints"]
        joints = sorted(joints, key=lambda j: int(j["ID"]))
        names = [str(j["Name"]) for j in joints]
        parents = np.array([int(j["Parent"]) for j in joints], dtype=np.int64)
        offsets = np.array([[float(j["AttachX"]), float(j["AttachY"]), float(j["AttachZ"])] for j in joints]) * CM_PER_M
        kinds = [str(j["Type"]) for j in joints]
    except (ValueError, KeyError, TypeError) as e:
        raise FormatError(f"not a DeepMimic character file ({type(e).__name__}: {e})", source) from None
    if any(k not in WIDTH for k in kinds) or parents[0] != -1 or np.any(parents[1:] >= np.arange(1, len(parents))):
        raise FormatError("not a DeepMimic character file (joint types or parents)", source)
    return Skeleton(names, parents, offsets), kinds


def motion(text: str, skeleton: Skeleton, kinds: list[str], source: str = "motion") -> Clip:
    """A DeepMimic motion file on ``skeleton`` (:func:`character`) as a clip at its own sample times."""
    try:
        frames = np.asarray(json.loads(text)["Frames"], dtype=np.float64)
    except (ValueError, KeyError, TypeError) as e:
        raise FormatError(f"not a DeepMimic motion file ({type(e).__name__}: {e})", source) from None
    width = 1 + 3 + 4 + sum(WIDTH[k] for k in kinds[1:])
    if frames.ndim != 2 or frames.shape[1] != width or len(frames) < 2 or not np.all(np.isfinite(frames)):
        raise FormatError(f"frames of {width} finite numbers expected for this character", source)
    T, J = len(frames), skeleton.num_joints
    rotations = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (T, J, 1))
    rotations[:, 0] = frames[:, 4:8]
    column = 8
    for j, kind in enumerate(kinds[1:], start=1):
        if kind == "spherical":
            rotations[:, j] = frames[:, column : column + 4]
        elif kind == "revolute":
            half = frames[:, column] / 2
            rotations[:, j] = np.stack([np.cos(half), 0 * half, 0 * half, np.sin(half)], axis=-1)
        column += WIDTH[kind]
    positions = np.broadcast_to(skeleton.offsets, (T, J, 3)).copy()
    positions[:, 0] = frames[:, 1:4] * CM_PER_M
    durations = frames[:-1, 0]  # the last frame's duration is the loop's way back to the first
    if not np.all(durations > 0):
        raise FormatError("frame durations must be positive", source)
    times = np.concatenate([[0.0], np.cumsum(durations)])  # rates differ from file to file (16 to 120 fps), and within one
    rotations = quat.make_continuous(quat.normalize(rotations))
    return Clip(
        skeleton, rotations, positions, fps=1.0 / float(np.median(durations)), meta=ClipMeta(name=Path(source).stem), times=times
    )


def read(motion_path: str | Path, character_path: str | Path) -> Clip:
    """A motion file on the character of ``character_path``, from files."""
    skeleton, kinds = character(Path(character_path).read_text(), str(character_path))
    return motion(Path(motion_path).read_text(), skeleton, kinds, str(motion_path))
