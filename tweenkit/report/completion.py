"""The metrics report of a completion, worked out a block of frames at a time.

Global positions and rotations are made per block (float32) and reduced at once to what the
metrics need: foot positions, bone-length drift, third differences, per-frame errors, and each
run of generated frames' rotations. A long clip's report then costs a few MB beside the clips.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

import numpy as np

from tweenkit.core import metrics, quat
from tweenkit.core.clip import Clip, forward_kinematics
from tweenkit.core.timeline import BLOCK_FRAMES, blocks
from tweenkit.errors import RetargetError
from tweenkit.retarget.maps import RetargetMap, find_map


def completion_report(
    out: Clip,
    key_frames: np.ndarray,
    generated: np.ndarray,
    ground_truth: Clip | None,
    stats: metrics.PositionStats | None = None,
    rig: tuple[dict[str, int], int] | None = None,
    baseline: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
) -> dict[str, Any]:
    """Checks of ``out`` (keyframe error, bone length drift, foot sliding, jerk) and, with a
    ``ground_truth`` of the same frames, the benchmark metrics of the ``generated`` frames; the
    feet are those of ``rig`` (the completion's map, :func:`rig_of`). ``baseline`` gives another
    completion's local rotations and positions at given frames (the self-check's SLERP), measured
    against the same ground truth: ``baseline_position_error``."""
    feet, up = feet_and_up(out, rig)
    T = out.num_frames
    mask = np.zeros(T, dtype=bool)
    mask[generated] = True
    gt = ground_truth if ground_truth is not None and len(generated) else None
    truths, stats = _truth_blocks(gt, stats) if gt is not None else (None, stats)
    J, F = out.skeleton.num_joints, list(range(len(feet)))
    got = {
        "feet": np.empty((T, len(feet), 3), np.float32),
        "extent": np.empty(T, np.float32),
        "third": np.empty(max(T - 3, 0), np.float32),
    }
    is_key = np.zeros(T, dtype=bool)
    is_key[key_frames] = True
    bones = _BoneLengths(J - 1)
    if gt is not None:
        got |= {
            "feet_gt": np.empty((T, len(feet), 3), np.float32),
            "l2p": np.empty(len(generated), np.float32),
            "position_error": np.empty(len(generated), np.float32),
            "l2q": np.empty(len(generated), np.float32),
            "baseline_position_error": np.empty(len(generated) if baseline else 0, np.float32),
        }
    runs = _Runs()
    done = 0  # generated frames measured so far
    for b, rot, pos in global_blocks(out, extra=3):  # 3 frames more for the third differences
        n = b.stop - b.start
        own = pos[:n]
        got["feet"][b] = own[:, feet]
        bones.add(own, mask[b], is_key[b], out.skeleton.parents)
        got["extent"][b] = np.ptp(own[..., up], axis=-1)
        if len(pos) >= 4:
            third = np.linalg.norm(np.diff(pos, n=3, axis=0), axis=-1)[:n].mean(axis=-1)  # over the joints
            got["third"][b.start : b.start + len(third)] = third
        if truths is not None:
            _, truth_rot, truth = next(truths)
            got["feet_gt"][b] = truth[:, feet]
            sel = mask[b]
            k = slice(done, done + int(sel.sum()))
            got["l2p"][k] = metrics.l2p_frames(truth[sel], own[sel], stats)
            got["position_error"][k] = _joint_error(own[sel], truth[sel])
            got["l2q"][k] = metrics.l2q_frames(truth_rot[sel], rot[:n][sel])
            if baseline is not None:
                _, other = forward_kinematics(*baseline(b.start + np.flatnonzero(sel)), out.skeleton.parents)
                got["baseline_position_error"][k] = _joint_error(other, truth[sel])
            runs.add(truth_rot, rot[:n], sel, b.stop < T and mask[b.stop])
            done = k.stop
    height = float(max(got["extent"].max(initial=0.0), 1e-6))  # the character's tallest extent along up in the clip
    checks: dict[str, Any] = {
        "keyframe_error_deg": keyframe_error_deg(out, ground_truth, key_frames),
        "bone_length_drift": bones.drift(),
        "foot_sliding": metrics.foot_sliding(got["feet"], F, height, generated, up),
        "jerk": metrics.jerk(got["third"], out.fps, generated),
    }
    rep: dict[str, Any] = {}
    if gt is not None:
        rep = {"npss": runs.pool.value(), **_means(got, ("l2q", "l2p", "position_error")), "stats_source": stats.source}
        rep |= _means(got, ("baseline_position_error",)) if baseline is not None else {}
        checks["foot_sliding_ground_truth"] = metrics.foot_sliding(got["feet_gt"], F, height, generated, up)
    rep["checks"] = checks
    return rep


def _truth_blocks(
    gt: Clip, stats: metrics.PositionStats | None
) -> tuple[Iterator[tuple[slice, np.ndarray, np.ndarray]], metrics.PositionStats]:
    """The ground truth's :func:`global_blocks` and the position statistics (``stats``, else the
    ground truth's own): a clip of one block is put through forward kinematics once for both."""
    truths = global_blocks(gt)
    if stats is not None:
        return truths, stats
    if gt.num_frames > BLOCK_FRAMES:
        return truths, position_stats(global_positions(gt, b) for b in blocks(gt.num_frames))
    truths = list(truths)
    return iter(truths), position_stats(p for _, _, p in truths)


def _joint_error(pos: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Mean joint position error of each frame (frames, J, 3) -> (frames,)."""
    return np.linalg.norm(pos - truth, axis=-1).mean(axis=-1)


def _means(got: dict[str, np.ndarray], names: tuple[str, ...]) -> dict[str, float]:
    """The mean over the generated frames of each per-frame figure in ``names``."""
    return {name: float(got[name].mean()) for name in names}


class _BoneLengths:
    """Bone-length drift fed a block of global positions at a time: the keys' lengths (the reference,
    :func:`metrics.rigid_bones`) and each bone's shortest and longest over the generated frames, so the
    keys need no forward kinematics of their own."""

    def __init__(self, bones: int) -> None:
        self.keys: list[np.ndarray] = []
        self.low, self.high = np.full(bones, np.inf), np.full(bones, -np.inf)

    def add(self, pos: np.ndarray, generated: np.ndarray, keys: np.ndarray, parents: np.ndarray) -> None:
        if keys.any():
            self.keys.append(metrics.bone_lengths(pos[keys].astype(np.float64), parents))
        if generated.any():
            lengths = metrics.bone_lengths(pos[generated].astype(np.float64), parents)
            self.low, self.high = np.minimum(self.low, lengths.min(axis=0)), np.maximum(self.high, lengths.max(axis=0))

    def drift(self) -> float:
        """:func:`metrics.bone_length_drift` over the generated frames (0 without keys or generated frames)."""
        if not self.keys or not np.isfinite(self.low).all():
            return 0.0
        ref, rigid = metrics.rigid_bones(np.concatenate(self.keys))
        return metrics.bone_length_drift(np.stack([self.low, self.high]), ref, rigid)


def keyframe_error_deg(out: Clip, ground_truth: Clip | None, key_frames: np.ndarray) -> float:
    """The largest angle between an output key rotation and the input's (0 where they are the same bits)."""
    if ground_truth is None or not len(key_frames):
        return 0.0
    worst = 0.0
    for b in blocks(len(key_frames)):
        p, q = out.rotations[key_frames[b]], ground_truth.rotations[key_frames[b]]
        same = np.all(p == q, axis=-1) | np.all(
            p == -q, axis=-1
        )  # bit for bit (the angle of equal quaternions carries float dust)
        worst = max(worst, float(np.where(same, 0.0, np.degrees(quat.angle(p, q))).max()))
    return worst


def global_positions(clip: Clip, frames: slice = slice(None)) -> np.ndarray:
    """Global joint positions of ``frames`` (n, J, 3), float32."""
    return forward_kinematics(clip.rotations[frames], clip.positions[frames], clip.skeleton.parents)[1].astype(np.float32)


def global_blocks(clip: Clip, extra: int = 0) -> Iterator[tuple[slice, np.ndarray, np.ndarray]]:
    """A clip's global rotations (sign-continuous over the whole clip) and positions, float32, a block
    of frames at a time: (block, rotations, positions), each with ``extra`` frames past the block."""
    last = None
    for b in blocks(clip.num_frames):
        frames = slice(b.start, min(b.stop + extra, clip.num_frames))
        grot, gpos = forward_kinematics(clip.rotations[frames], clip.positions[frames], clip.skeleton.parents)
        grot = grot.astype(np.float32)
        if last is not None:  # go on from the last block's last frame
            grot = quat.make_continuous(np.concatenate([last[None], grot]), in_place=True)[1:]
        else:
            quat.make_continuous(grot, in_place=True)
        last = grot[b.stop - b.start - 1]
        yield b, grot, gpos.astype(np.float32)


def position_stats(position_blocks: Iterable[np.ndarray]) -> metrics.PositionStats:
    """:meth:`metrics.PositionStats.of` a clip's global positions (float32, a block of frames at a
    time: :func:`global_positions`), summed a block at a time (about the first frame, so the sums of
    squares keep their precision)."""
    n, total, squares, origin = 0, 0.0, 0.0, None
    for block in position_blocks:
        pos = block.astype(np.float64)
        origin = pos[0] if origin is None else origin
        d = pos - origin
        n, total, squares = n + len(d), total + d.sum(axis=0), squares + np.square(d).sum(axis=0)
    mean = total / n
    return metrics.PositionStats.floored(origin + mean, np.sqrt(np.maximum(squares / n - mean**2, 0.0)))


class _Runs:
    """NPSS over each run of generated frames, fed a block of global rotations at a time (a run that
    crosses blocks is put together first)."""

    def __init__(self) -> None:
        self.pool = metrics.NpssPool()
        self.pending: tuple[list, list] = ([], [])

    def add(self, gt: np.ndarray, out: np.ndarray, generated: np.ndarray, continues: bool) -> None:
        """A block's rotations, which of its frames were generated, and whether the next block's first was.
        The runs that end in the block are measured together, those of a length at once."""
        ended: dict[int, tuple[list, list]] = {}
        for run in metrics.runs(generated):
            self.pending[0].append(gt[run])
            self.pending[1].append(out[run])
            if not (run[-1] == len(generated) - 1 and continues):  # the run ends here
                g, o = np.concatenate(self.pending[0]), np.concatenate(self.pending[1])
                same = ended.setdefault(len(g), ([], []))
                same[0].append(g)
                same[1].append(o)
                self.pending = ([], [])
        for g, o in ended.values():
            self.pool.add_many(np.stack(g), np.stack(o))


_RIGS: dict[tuple, tuple[dict[str, int], int]] = {}  # per skeleton: a server or a batch measures the same rig again and again


def mapped_joints(clip: Clip) -> tuple[dict[str, int], int]:
    """The LaFAN1 joints the clip's retarget map finds in its skeleton (name -> joint index; empty where
    no map fits, by name or by shape, judged on the first clip of the skeleton) and its up axis
    (1: Y, 2: Z): the map's, except that a clip whose format fixes Y up (``clip.meta.up``) is Y up."""
    sk = clip.skeleton
    key = (tuple(sk.names), sk.parents.tobytes(), sk.offsets.tobytes(), clip.meta.up)
    if key not in _RIGS:
        if len(_RIGS) > 256:
            _RIGS.clear()
        try:
            rmap = find_map(sk, clip=clip)
            _RIGS[key] = rmap.source_indices(sk), up_axis(rmap, clip)
        except RetargetError:
            _RIGS[key] = {}, 1
    return _RIGS[key]


def up_axis(rmap: RetargetMap, clip: Clip) -> int:
    """The clip's up axis by its map (1: Y, 2: Z); Y where the clip's format fixes it."""
    return 2 if rmap.up == "Z" and clip.meta.up != "Y" else 1


def rig_of(clip: Clip, rmap: RetargetMap | None) -> tuple[dict[str, int], int]:
    """The LaFAN1 joints and up axis of ``clip`` by ``rmap`` (the map a completion used), else by
    the clip's own map (:func:`mapped_joints`)."""
    return (rmap.source_indices(clip.skeleton), up_axis(rmap, clip)) if rmap else mapped_joints(clip)


def feet_and_up(clip: Clip, rig: tuple[dict[str, int], int] | None = None) -> tuple[list[int], int]:
    """The clip's foot and toe joints and its up axis by ``rig`` (:func:`rig_of`; None: the clip's
    own map); where no map names them, the joints named foot, toe or ankle."""
    joints, up = rig or mapped_joints(clip)
    feet = [joints[n] for n in ("LeftFoot", "LeftToe", "RightFoot", "RightToe") if n in joints]
    return feet or metrics.foot_joints(clip.skeleton.names), up
