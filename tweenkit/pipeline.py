"""``complete()``: read -> (retarget) -> fill -> (smooth) -> (retarget back) -> write + report.

The CLI's ``complete`` command is a thin wrapper over :func:`complete`; scripts call it
directly or use :func:`complete_clip` on a clip they already hold.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit import formats, metrics, quat
from tweenkit.clip import Clip
from tweenkit.errors import FormatError, UsageError, about
from tweenkit.keys import KeySpec
from tweenkit.methods import Keyframes, Method, get_method
from tweenkit.methods.base import key_output_frames, segments


KEY_SNAP_S = 1e-4  # seconds: closer than this to a key, a new frame would be a duplicate of it


@dataclass
class Completion:
    """A completed clip and what is known about it."""

    clip: Clip
    key_frames: np.ndarray  # (K,) output frame indices that are keys
    generated: np.ndarray  # (G,) output frame indices that were generated
    ground_truth: Clip | None  # the dense input, when there is one to compare with
    method: str
    seconds: float = 0.0
    report: dict[str, Any] = field(default_factory=dict)


def _output_times(clip: Clip, key_idx: np.ndarray, fps: float | None, exact_key_times: bool) -> tuple[np.ndarray, float]:
    """Times of the output frames: the input's frames, or a new grid at ``fps`` over the key range.

    With ``exact_key_times``, key times that fall between grid frames are added as frames of
    their own (formats with free sample times: USD, glTF), so every key is kept as it is."""
    if fps is None:
        return clip.frame_times, clip.fps
    if not fps > 0:
        raise UsageError("--fps must be positive")
    key_times = clip.frame_times[key_idx]
    t0, t1 = key_times[0], key_times[-1]
    if not exact_key_times:
        return t0 + np.arange(int(round((t1 - t0) * fps)) + 1) / fps, fps
    grid = t0 + np.arange(int(np.floor((t1 - t0) * fps + 1e-6)) + 1) / fps
    # A grid frame within KEY_SNAP_S of a key gives way to the key itself (files store times as float32).
    at = np.searchsorted(key_times, grid)
    after = key_times[np.clip(at, 0, len(key_times) - 1)]
    before = key_times[np.clip(at - 1, 0, len(key_times) - 1)]
    free = (np.abs(grid - after) > KEY_SNAP_S) & (np.abs(grid - before) > KEY_SNAP_S)
    return np.union1d(grid[free], key_times), fps


def fill(clip: Clip, key_idx: np.ndarray, method: Method, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run ``method`` on the keys of ``clip`` at ``times``; keys land exactly. Returns rot, pos, key output indices."""
    rotations = quat.make_continuous(clip.rotations)
    keys = Keyframes(clip.skeleton, clip.frame_times[key_idx], rotations[key_idx], clip.positions[key_idx],
                     _own_keys(clip, "rotation", key_idx), _own_keys(clip, "translation", key_idx))
    rot, pos = method.fill(keys, times)
    # Keys are sacred: output frames at key times take the input values bit for bit.
    out_idx = key_output_frames(keys.times, times)
    on_grid = np.abs(times[out_idx] - keys.times) < 1e-6
    out_idx, src = out_idx[on_grid], key_idx[on_grid]
    every = np.ones((len(keys.times), clip.skeleton.num_joints), dtype=bool)
    own_rot = (every if keys.mask is None else keys.mask)[on_grid][..., None]
    own_pos = (every if keys.position_mask is None else keys.position_mask)[on_grid][..., None]
    rot[out_idx] = np.where(own_rot, clip.rotations[src], rot[out_idx])  # each channel's own keys, as they were
    pos[out_idx] = np.where(own_pos, clip.positions[src], pos[out_idx])
    return rot, pos, out_idx


def _own_keys(clip: Clip, channel: str, key_idx: np.ndarray) -> np.ndarray | None:
    """Each joint's own ``channel`` keys among ``key_idx`` (``clip.meta["key_mask"][channel]``, (T, J));
    a joint with none among them counts every key as its own."""
    mask = clip.meta.get("key_mask", {}).get(channel)
    if mask is None or mask.shape != (clip.num_frames, clip.skeleton.num_joints):
        return None
    own = mask[key_idx].copy()
    own[:, ~own.any(axis=0)] = True
    return own


def complete_clip(
    clip: Clip,
    keys: KeySpec | np.ndarray,
    method: str | Method = "slerp",
    fps: float | None = None,
    smooth: int = 0,
    stats: metrics.PositionStats | None = None,
    checkpoint: str | Path | None = None,
    exact_key_times: bool = True,
) -> Completion:
    """Complete ``clip`` from its key frames. ``keys`` is a KeySpec or an index array.

    A clip whose every frame is a key (``clip.meta["keyed"]``: USD samples, glTF keys) needs no
    key option; its output is sampled at ``fps``, by default the file's own rate."""
    start = time.perf_counter()
    keyed = bool(clip.meta.get("keyed"))
    if isinstance(keys, KeySpec):
        if keys.is_empty() and fps is None and not keyed:
            raise UsageError("say which frames are keys: --keys, --every or --context/--gap (or --fps to resample a key-only file)")
        key_idx = keys.resolve(clip.num_frames)
        if keys.is_empty() and keyed and fps is None:
            fps = float(clip.meta.get("default_fps", clip.fps))
    else:
        key_idx = np.asarray(keys, dtype=np.int64)
    m = get_method(method, checkpoint) if isinstance(method, str) else method
    times, out_fps = _output_times(clip, key_idx, fps, exact_key_times)
    if m.needs_lafan1:
        from tweenkit.retarget import retargeted_fill

        rot, pos, out_keys = retargeted_fill(clip, key_idx, m, times)
    else:
        rot, pos, out_keys = fill(clip, key_idx, m, times)
    meta = {k: v for k, v in clip.meta.items() if k not in ("keyed", "key_mask")}
    if "bvh" in meta:
        meta["bvh"] = _bvh_reference(meta["bvh"], key_idx, clip.frame_times[key_idx], times)
    out = clip.replace(rotations=rot, positions=pos, fps=out_fps, meta=meta, times=times)
    if smooth:
        from tweenkit.methods.smoothing import smooth_clip

        out = smooth_clip(out, out_keys, smooth)
    generated = np.setdiff1d(np.arange(out.num_frames), out_keys)
    dense = fps is None and len(key_idx) < clip.num_frames
    result = Completion(out, out_keys, generated, clip if dense else None, m.name, time.perf_counter() - start)
    result.report = report(result, stats)
    return result


def _bvh_reference(bvh_meta: dict, key_idx: np.ndarray, key_times: np.ndarray, times: np.ndarray) -> dict:
    """Euler angles the BVH writer should stay near: the keys' own values, interpolated between keys."""
    ref = bvh_meta.get("euler_reference")
    if ref is None:
        return bvh_meta
    ref_k = ref[key_idx]
    i, a = segments(key_times, times)
    interp = ref_k[i] + a[:, None, None] * (ref_k[np.minimum(i + 1, len(ref_k) - 1)] - ref_k[i])
    return {**bvh_meta, "euler_reference": interp}


def report(result: Completion, stats: metrics.PositionStats | None = None) -> dict[str, Any]:
    """Metrics of a completion: benchmark metrics against the ground truth when there is one, and checks."""
    out = result.clip
    g_rot, g_pos = out.global_transforms()
    sk = out.skeleton
    height = _character_size(g_pos)
    rep: dict[str, Any] = {
        "method": result.method,
        "frames": int(out.num_frames),
        "keys": int(len(result.key_frames)),
        "frames_generated": int(len(result.generated)),
        "fps": float(out.fps),
        "seconds": round(result.seconds, 4),
    }
    checks = {
        "keyframe_error_deg": 0.0,
        "bone_length_drift": metrics.bone_length_drift(g_pos, sk.parents, result.key_frames, result.generated),
        "foot_sliding": metrics.foot_sliding(g_pos, metrics.foot_joints(sk.names), height, result.generated),
        "jerk": metrics.jerk(g_pos, out.fps, result.generated),
    }
    gt = result.ground_truth
    if gt is not None:
        gt_rot = quat.make_continuous(gt.rotations)
        key = result.key_frames
        checks["keyframe_error_deg"] = float(np.degrees(quat.angle(out.rotations[key], gt_rot[key])).max()) if len(key) else 0.0
        if len(result.generated):
            gt_grot, gt_gpos = forward_global(gt_rot, gt.positions, sk.parents)
            p_grot, _ = forward_global(quat.make_continuous(out.rotations), out.positions, sk.parents)
            stats = stats or metrics.PositionStats.of(gt_gpos, source="clip")
            gen = result.generated
            rep["l2q"] = metrics.l2q(gt_grot[gen], p_grot[gen])
            rep["l2p"] = metrics.l2p(gt_gpos[gen], g_pos[gen], stats)
            rep["position_error"] = float(np.linalg.norm(g_pos[gen] - gt_gpos[gen], axis=-1).mean())
            spans = metrics.runs(np.isin(np.arange(out.num_frames), gen))
            rep["npss"] = metrics.npss_ragged([gt_grot[s] for s in spans], [p_grot[s] for s in spans])
            rep["stats_source"] = stats.source
            checks["foot_sliding_ground_truth"] = metrics.foot_sliding(gt_gpos, metrics.foot_joints(sk.names), height, gen)
    rep["checks"] = checks
    return rep


def forward_global(rotations: np.ndarray, positions: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global rotations (sign-continuous over time) and positions."""
    from tweenkit.clip import forward_kinematics

    grot, gpos = forward_kinematics(rotations, positions, parents)
    return quat.make_continuous(grot), gpos


def _character_size(global_pos: np.ndarray) -> float:
    """A length scale for contact thresholds: the character's tallest vertical extent in the clip.

    (Not the rest pose's extent: rigs such as Bandai-Namco's place the hips hundreds of cm from an
    extra root in their rest offsets.)"""
    return float(max(np.ptp(global_pos[..., 1], axis=-1).max(), 1e-6))


def load_stats(path: str | Path) -> metrics.PositionStats:
    """Read ``--stats FILE`` (JSON with ``mean`` and ``std``, each (J, 3))."""
    path = Path(path)
    try:
        return metrics.PositionStats.from_json(json.loads(path.read_text()), source=str(path))
    except FileNotFoundError:
        raise FormatError("no such file", path) from None
    except (ValueError, KeyError, TypeError) as e:
        raise FormatError(f"not a statistics file ({e})", path) from None


@dataclass
class FileResult:
    """What :func:`complete` or :func:`convert` did to one file."""

    input: Path
    output: Path
    completions: list[Completion]
    report: dict[str, Any]


def _check_paths(input: Path, output: Path, force: bool) -> None:
    if output.exists() and not force:
        raise UsageError("output exists (use --force to overwrite)", output)
    if output.exists() and output.resolve() == input.resolve():
        raise UsageError("output would overwrite the input", output)


def complete(
    input: str | Path,
    output: str | Path,
    keys: KeySpec | None = None,
    method: str = "slerp",
    fps: float | None = None,
    smooth: int = 0,
    report_path: str | Path | None = None,
    stats_path: str | Path | None = None,
    checkpoint: str | Path | None = None,
    force: bool = False,
    read_options: dict[str, Any] | None = None,
    write_options: dict[str, Any] | None = None,
) -> FileResult:
    """Read ``input``, complete each clip in it, write ``output`` (format from its extension) and the JSON report.

    ``read_options``/``write_options`` are the formats' choices (``skeleton``, ``animation``,
    ``first``, ``skin``; ``new_animation``, ``as_layer``, ``keep_original``)."""
    input, output = Path(input), Path(output)
    _check_paths(input, output, force)
    stats = load_stats(stats_path) if stats_path else None
    doc = formats.load(input, **(read_options or {}))
    exact = formats.extension(output) != "bvh"  # BVH frames are evenly spaced; other formats keep off-grid keys
    spec = keys or KeySpec()
    with about(input):
        done = [complete_clip(c, spec, method, fps, smooth, stats, checkpoint, exact) for c in doc.clips]
    formats.save(doc.with_clips([d.clip for d in done]), output, **(write_options or {}))
    head = {"input": str(input), "output": str(output), "key_spec": spec.describe(), "source": doc.info}
    if len(done) == 1:
        report = {**head, **done[0].report}
    else:
        report = {**head, "clips": [{"name": c.meta.get("name"), **d.report} for c, d in zip(doc.clips, done)]}
    if report_path:
        write_json(report, report_path)
    return FileResult(input, output, done, report)


def convert(input: str | Path, output: str | Path, force: bool = False,
            read_options: dict[str, Any] | None = None, write_options: dict[str, Any] | None = None) -> FileResult:
    """Write ``input``'s clips in ``output``'s format, frame for frame, with no in-betweening."""
    input, output = Path(input), Path(output)
    _check_paths(input, output, force)
    doc = formats.load(input, **(read_options or {}))
    formats.save(doc, output, **(write_options or {}))
    clips = [{"name": c.meta.get("name"), "frames": c.num_frames, "joints": c.skeleton.num_joints} for c in doc.clips]
    return FileResult(input, output, [], {"input": str(input), "output": str(output), "source": doc.info, "clips": clips})


def write_json(data: dict, path: str | Path) -> None:
    """Write JSON atomically."""
    import os
    import tempfile

    from tweenkit.formats import publish

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=2)
    publish(tmp, path)
