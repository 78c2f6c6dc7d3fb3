"""``tweenkit check``: what is wrong with a file, without writing anything (a CI pre-flight step).

Findings have levels. An **error** fails the file: it cannot be read, a clip has non-finite
values, its sample times do not increase, or its root jumps more than ``JUMP_HEIGHTS`` of the
character's size in one frame. A **warning** is reported and fails the file only with
``--strict``: a joint turning more than ``JUMP_DEG`` in one frame (captured fingers and thumbs
do), unevenly spaced samples (``complete --fps`` resamples them), and what the reader read
leniently (a BVH with more rows than its ``Frames:``). Frame-to-frame findings are judged on
dense clips only (a median step of at most ``DENSE_STEP_S``): a blocking pass keyed a second
apart turns fast and may be keyed at any time. Bones of zero length are a note: real rigs have
them by design (CMU's hip and collar joints sit on their parents).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.core.clip import Clip
from tweenkit.formats import ReadOptions

DENSE_STEP_S = 0.1
JUMP_DEG = 90.0  # a joint turning more than this in one frame of a dense clip
JUMP_HEIGHTS = 0.5  # the root moving more than this many character heights in one frame
ZERO_BONE = 1e-6  # of the character's size
UNEVEN = 0.01  # sample steps differing by more than this fraction of the mean


def clip_problems(clip: Clip) -> tuple[list[str], list[str], list[str]]:
    """What is wrong with one clip, in words: (errors, warnings, notes)."""
    sk = clip.skeleton
    errors, warnings = [], []
    for what, values in (
        ("rotations", clip.rotations),
        ("positions", clip.positions),
        ("rest offsets", sk.offsets),
        ("times", clip.frame_times),
    ):
        bad = ~np.isfinite(values)
        if bad.any():
            errors.append(f"{int(bad.sum())} {what} values are not finite numbers")
    if errors:
        return errors, [], []
    grot, gpos = clip.global_transforms()
    size = float(max(np.ptp(gpos.reshape(-1, 3), axis=0).max(), 1e-9))
    has_child = np.zeros(sk.num_joints, dtype=bool)
    has_child[sk.parents[sk.parents >= 0]] = True
    zero = [
        sk.names[j]
        for j in range(sk.num_joints)
        if sk.parents[j] >= 0 and has_child[j] and np.linalg.norm(sk.offsets[j]) <= ZERO_BONE * size
    ]
    notes = [f"zero-length bones to {', '.join(zero[:5])}{' ...' if len(zero) > 5 else ''}"] if zero else []
    steps = np.diff(clip.frame_times)
    if len(steps) and np.median(steps) <= DENSE_STEP_S:
        if np.any(steps <= 0):
            errors.append("sample times do not increase")
        elif np.ptp(steps) > UNEVEN * steps.mean():
            warnings.append(f"samples are unevenly spaced ({steps.min():.4g} to {steps.max():.4g} s apart)")
        turn = np.degrees(quat.angle(grot[1:], grot[:-1]))
        if turn.size and turn.max() > JUMP_DEG:
            t, j = np.unravel_index(turn.argmax(), turn.shape)
            flips = int((turn.max(axis=1) > JUMP_DEG).sum())
            warnings.append(
                f"joint {sk.names[j]} turns {turn.max():.0f} degrees between frames {t} and {t + 1}"
                + (f" ({flips} frames with a turn over {JUMP_DEG:g})" if flips > 1 else "")
            )
        move = np.linalg.norm(np.diff(gpos[:, 0], axis=0), axis=-1)
        if move.size and move.max() > JUMP_HEIGHTS * size:
            errors.append(f"the root jumps {move.max():.4g} units between frames {move.argmax()} and {move.argmax() + 1}")
    return errors, warnings, notes


def check_file(path: str | Path, read_options: ReadOptions | None = None) -> dict[str, Any]:
    """Read ``path`` and report its clips and their findings: ``problems`` (errors), ``warnings``
    (the reader's own among them) and ``notes`` (a FormatError when it cannot be read)."""
    doc = formats.load(path, read_options)
    clips, problems, warnings, notes = [], [], list(doc.info.get("warnings", [])), []
    for clip in doc.clips:
        found, warned, noted = clip_problems(clip)
        name = clip.meta.name
        clips.append(
            {
                "name": name,
                "frames": clip.num_frames,
                "joints": clip.skeleton.num_joints,
                "problems": found,
                "warnings": warned,
                "notes": noted,
            }
        )
        prefix = f"{name}: " if name and len(doc.clips) > 1 else ""
        problems += [prefix + p for p in found]
        warnings += [prefix + w for w in warned]
        notes += [prefix + n for n in noted]
    return {"input": str(path), "clips": clips, "problems": problems, "warnings": warnings, "notes": notes}
