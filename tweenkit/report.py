"""The metrics report of a completion, worked out a block of frames at a time.

Global positions and rotations are made per block (float32) and reduced at once to what the
metrics need: foot positions, bone lengths, third differences, per-frame errors, and each run
of generated frames' rotations. A long clip's report then costs a few MB beside the clips.
"""
from __future__ import annotations

from typing import Any, Iterator

import numpy as np

from tweenkit import metrics, quat
from tweenkit.clip import Clip, forward_kinematics
from tweenkit.errors import RetargetError
from tweenkit.retarget.maps import find_map
from tweenkit.timeline import blocks


def completion_report(out: Clip, key_frames: np.ndarray, generated: np.ndarray, ground_truth: Clip | None,
                      stats: metrics.PositionStats | None = None) -> dict[str, Any]:
    """Checks of ``out`` (keyframe error, bone length drift, foot sliding, jerk) and, with a
    ``ground_truth`` of the same frames, the benchmark metrics of the ``generated`` frames."""
    feet, up = feet_and_up(out)
    T = out.num_frames
    mask = np.zeros(T, dtype=bool)
    mask[generated] = True
    gt = ground_truth if ground_truth is not None and len(generated) else None
    if gt is not None and stats is None:
        stats = position_stats(gt)
    J, F = out.skeleton.num_joints, list(range(len(feet)))
    got = {"feet": np.empty((T, len(feet), 3), np.float32), "lengths": np.empty((T, J - 1), np.float32),
           "extent": np.empty(T, np.float32), "third": np.empty(max(T - 3, 0), np.float32)}
    if gt is not None:
        got |= {"feet_gt": np.empty((T, len(feet), 3), np.float32), "l2p": np.empty(len(generated)), "position_error": np.empty(len(generated))}
    done = 0  # generated frames measured so far
    for b in blocks(T):
        pos = global_positions(out, slice(b.start, min(b.stop + 3, T)))  # 3 frames more for the third differences
        own = pos[: b.stop - b.start]
        got["feet"][b] = own[:, feet]
        got["lengths"][b] = metrics.bone_lengths(own, out.skeleton.parents)
        got["extent"][b] = np.ptp(own[..., up], axis=-1)
        if len(pos) >= 4:
            third = np.linalg.norm(np.diff(pos, n=3, axis=0), axis=-1)[: b.stop - b.start].mean(axis=-1)  # over the joints
            got["third"][b.start : b.start + len(third)] = third
        if gt is not None:
            truth = global_positions(gt, b)
            got["feet_gt"][b] = truth[:, feet]
            sel = mask[b]
            n = int(sel.sum())
            got["l2p"][done : done + n] = metrics.l2p_frames(truth[sel], own[sel], stats)
            got["position_error"][done : done + n] = np.linalg.norm(own[sel] - truth[sel], axis=-1).mean(axis=-1)
            done += n
    height = float(max(got["extent"].max(initial=0.0), 1e-6))  # the character's tallest extent along up in the clip
    checks: dict[str, Any] = {
        "keyframe_error_deg": keyframe_error_deg(out, ground_truth, key_frames),
        "bone_length_drift": metrics.bone_length_drift(got["lengths"], key_frames, generated),
        "foot_sliding": metrics.foot_sliding(got["feet"], F, height, generated, up),
        "jerk": metrics.jerk_of(got["third"], out.fps, generated),
    }
    rep: dict[str, Any] = {}
    if gt is not None:
        l2q, rep["npss"] = _rotation_metrics(gt, out, generated)
        rep.update({"l2q": float(l2q.mean()), "l2p": float(got["l2p"].mean()),
                    "position_error": float(got["position_error"].mean()), "stats_source": stats.source})
        checks["foot_sliding_ground_truth"] = metrics.foot_sliding(got["feet_gt"], F, height, generated, up)
    rep["checks"] = checks
    return rep


def keyframe_error_deg(out: Clip, ground_truth: Clip | None, key_frames: np.ndarray) -> float:
    """The largest angle between an output key rotation and the input's (0 where they are the same bits)."""
    if ground_truth is None or not len(key_frames):
        return 0.0
    worst = 0.0
    for b in blocks(len(key_frames)):
        p, q = out.rotations[key_frames[b]], ground_truth.rotations[key_frames[b]]
        same = np.all(p == q, axis=-1) | np.all(p == -q, axis=-1)  # bit for bit (the angle of equal quaternions carries float dust)
        worst = max(worst, float(np.where(same, 0.0, np.degrees(quat.angle(p, q))).max()))
    return worst


def global_positions(clip: Clip, frames: slice = slice(None)) -> np.ndarray:
    """Global joint positions of ``frames`` (n, J, 3), float32."""
    return forward_kinematics(clip.rotations[frames], clip.positions[frames], clip.skeleton.parents)[1].astype(np.float32)


def position_stats(clip: Clip) -> metrics.PositionStats:
    """:meth:`metrics.PositionStats.of` the clip's global positions, summed a block at a time
    (about the first frame, so the sums of squares keep their precision)."""
    n, total, squares, origin = 0, 0.0, 0.0, None
    for b in blocks(clip.num_frames):
        pos = global_positions(clip, b).astype(np.float64)
        origin = pos[0] if origin is None else origin
        d = pos - origin
        n, total, squares = n + len(d), total + d.sum(axis=0), squares + np.square(d).sum(axis=0)
    mean = total / n
    return metrics.PositionStats.floored(origin + mean, np.sqrt(np.maximum(squares / n - mean**2, 0.0)))


def global_rotation_blocks(clip: Clip) -> Iterator[tuple[slice, np.ndarray]]:
    """A clip's global rotations, float32 and sign-continuous over the whole clip, a block of frames at a time."""
    last = None
    for b in blocks(clip.num_frames):
        grot = forward_kinematics(clip.rotations[b], clip.positions[b], clip.skeleton.parents)[0].astype(np.float32)
        if last is not None:  # go on from the last block's last frame
            grot = quat.make_continuous(np.concatenate([last[None], grot]), in_place=True)[1:]
        last = quat.make_continuous(grot, in_place=True)[-1]
        yield b, grot


def _generated_runs(gt: Clip, out: Clip, generated: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Each run of generated frames' global rotations (ground truth, output), from rotations made a
    block at a time (a run that crosses blocks is put together)."""
    mask = np.zeros(out.num_frames, dtype=bool)
    mask[generated] = True
    pending: tuple[list, list] = ([], [])
    for (b, g), (_, p) in zip(global_rotation_blocks(gt), global_rotation_blocks(out)):
        inside = mask[b]
        for run in metrics.runs(inside):
            pending[0].append(g[run])
            pending[1].append(p[run])
            if not (run[-1] == len(inside) - 1 and b.stop < len(mask) and mask[b.stop]):  # the run ends here
                yield np.concatenate(pending[0]), np.concatenate(pending[1])
                pending = ([], [])


def _rotation_metrics(gt: Clip, out: Clip, generated: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-frame L2Q of the generated frames (in frame order) and NPSS over the runs of them, a run at a time."""
    l2q: list[np.ndarray] = []

    def terms() -> Iterator[tuple[np.ndarray, np.ndarray]]:
        for g, p in _generated_runs(gt, out, generated):
            l2q.append(metrics.l2q_frames(g, p))
            yield metrics.npss_terms(g.reshape(1, len(g), -1), p.reshape(1, len(p), -1))

    npss = metrics.npss_of_terms(terms())
    return np.concatenate(l2q) if l2q else np.zeros(0), npss


def feet_and_up(clip: Clip) -> tuple[list[int], int]:
    """The clip's foot and toe joints and its up axis (1: Y, 2: Z): the retarget map's when one fits
    (by name or by shape), else the joints named foot, toe or ankle, Y up."""
    try:
        rmap = find_map(clip.skeleton, clip=clip)
    except RetargetError:
        return metrics.foot_joints(clip.skeleton.names), 1
    joints = rmap.source_indices(clip.skeleton)  # LaFAN1 name -> joint index
    feet = [joints[n] for n in ("LeftFoot", "LeftToe", "RightFoot", "RightToe") if n in joints]
    return feet or metrics.foot_joints(clip.skeleton.names), 2 if rmap.up == "Z" else 1
