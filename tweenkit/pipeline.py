"""``complete()``: read -> (retarget) -> fill -> (retarget back) -> (smooth) -> (lock feet) -> write + report.

The CLI's ``complete``, ``convert`` and ``retarget`` commands are thin wrappers over
:func:`complete`, :func:`convert` and :func:`retarget_file`; scripts call them directly or use
:func:`complete_clip` on a clip they already hold.
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit import cancel, formats, stages
from tweenkit.atomic import together, write_json, write_text
from tweenkit.core import metrics, quat
from tweenkit.core.clip import Clip, forward_kinematics
from tweenkit.core.meta import BvhLayout
from tweenkit.core.timeline import BetweenKeys, key_output_frames
from tweenkit.errors import FormatError, RetargetError, UsageError, about
from tweenkit.formats import ReadOptions, WriteOptions
from tweenkit.methods import AUTO, Keyframes, Method, get_method, preload
from tweenkit.methods.baselines import Slerp
from tweenkit.methods.foot_lock import keep_above_keys, legs_of, lock_feet
from tweenkit.options import CompletionOptions
from tweenkit.report.completion import completion_report, feet_and_up, rig_of
from tweenkit.report.html import Sheet, report_page
from tweenkit.report.records import ClipReport, CompletionReport
from tweenkit.retarget import Retargeter, RetargetMap, find_map, retargeter_for

KEY_SNAP_S = 1e-4  # seconds: closer than this to a key, a new frame would be a duplicate of it
CHECK_KEYS = 16  # held-out runs of keys the self-check of a method on LaFAN1 fills at most
ESTIMATE_MARGIN = 1.05  # a check on held-out keys (an estimate) calls a loss only this far above SLERP: a tie is none
MAX_OUTPUT_FRAMES = 2_000_000  # about 18 hours at 30 fps: more is a broken time, not an animation
SAME_RATE = 1e-4  # relative: an --fps this close to a clip's own rate is that rate (Frame Time 0.0333333 is 30 fps)


@dataclass
class Completion:
    """A completed clip and what is known about it."""

    clip: Clip
    key_frames: np.ndarray  # (K,) output frame indices that are keys
    generated: np.ndarray  # (G,) output frame indices that were generated
    ground_truth: Clip | None  # the dense input, when there is one to compare with
    method: str
    seconds: float = 0.0
    report: ClipReport | None = None
    notes: list[str] = field(default_factory=list)  # what the user should know: fallbacks, a failed self-check
    rig: tuple[dict[str, int], int] | None = None  # the LaFAN1 joints and up axis its feet were locked and measured by


def _output_times(clip: Clip, key_idx: np.ndarray, fps: float | None, exact_key_times: bool) -> tuple[np.ndarray, float]:
    """Times of the output frames: the input's frames, or a new grid at ``fps`` over the key range.

    With ``exact_key_times``, key times that fall between grid frames are added as frames of
    their own (formats with free sample times: USD, glTF), so every key is kept as it is."""
    if fps is None:
        return clip.frame_times, clip.fps
    if not 0 < fps < float("inf"):
        raise UsageError("--fps must be a positive number")
    key_times = clip.frame_times[key_idx]
    t0, t1 = key_times[0], key_times[-1]
    if (t1 - t0) * fps > MAX_OUTPUT_FRAMES:
        raise FormatError(
            f"the keys span {t1 - t0:.6g} s: at {fps:g} fps that is over {MAX_OUTPUT_FRAMES:,} frames (check the file's times, or give a lower --fps)"
        )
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
    keys = Keyframes(
        clip.skeleton,
        clip.frame_times[key_idx],
        quat.make_continuous(clip.rotations[key_idx]),
        clip.positions[key_idx],
        _own_keys(clip, "rotation", key_idx),
        _own_keys(clip, "translation", key_idx),
    )
    rot, pos = method.fill(keys, times)
    # Keys are sacred: output frames at key times take the input values bit for bit.
    out_idx = key_output_frames(keys.times, times)
    on_grid = np.abs(times[out_idx] - keys.times) < 1e-6
    out_idx, src = out_idx[on_grid], key_idx[on_grid]
    _put_keys(rot, out_idx, clip.rotations, src, None if keys.mask is None else keys.mask[on_grid])
    _put_keys(pos, out_idx, clip.positions, src, None if keys.position_mask is None else keys.position_mask[on_grid])
    return rot, pos, out_idx


def _put_keys(out: np.ndarray, out_idx: np.ndarray, values: np.ndarray, src: np.ndarray, own: np.ndarray | None) -> None:
    """``out[out_idx] = values[src]`` for each joint's own keys (``own`` (K, J); None: every joint's),
    as they were; without a mask no temporary of the keys' size is made (a long clip's peak)."""
    if own is None:
        out[out_idx] = values[src]
    else:
        out[out_idx] = np.where(own[..., None], values[src], out[out_idx])


def retargeted_fill(
    clip: Clip, key_idx: np.ndarray, method: Method, times: np.ndarray, rt: Retargeter
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fill on LaFAN1 with ``method`` and bring the result back onto the clip's skeleton with ``rt``
    (:func:`tweenkit.retarget.retargeter_for` the clip and its keys).

    Source joints without a LaFAN1 counterpart are filled between their own keys by the method's
    ``unmapped`` baseline (TWTR: the curves its input is filled with; SLERP if it names none);
    the output at every key is the user's own key pose.
    """
    lafan_keys = rt.to_lafan1(clip.frames(key_idx))  # only the keys: the method sees nothing else
    l_rot, l_pos, _ = fill(lafan_keys, np.arange(len(key_idx)), method, times)
    fb_rot, fb_pos, out_keys = fill(clip, key_idx, getattr(method, "unmapped", None) or Slerp(), times)
    # fill() put the user's key poses, bit for bit, at out_keys of the fallback: keep those.
    key_rot, key_pos = fb_rot[out_keys], fb_pos[out_keys]
    rot, pos = rt.from_lafan1(l_rot, l_pos, fb_rot, fb_pos, in_place=True)
    rot[out_keys], pos[out_keys] = key_rot, key_pos
    return rot, pos, out_keys


def _own_keys(clip: Clip, channel: str, key_idx: np.ndarray) -> np.ndarray | None:
    """Each joint's own ``channel`` keys among ``key_idx`` (from ``clip.meta.key_mask``, (T, J));
    a joint with none among them counts every key as its own."""
    if clip.meta.key_mask is None:
        return None
    mask = clip.meta.key_mask.of(channel)
    if mask.shape != (clip.num_frames, clip.skeleton.num_joints):
        return None
    own = mask[key_idx].copy()
    own[:, ~own.any(axis=0)] = True
    return own


def _own_rate(clip: Clip) -> float:
    """The output rate of a key-only file completed without --fps: when its keys lie on a regular
    grid (the shortest step between them, a gap allowed), a multiple of that grid's rate near the
    format's default, so every key is a frame of an evenly spaced output; else the default (the
    keys are then frames of their own)."""
    default = float(clip.meta.default_fps or clip.fps)
    t = clip.frame_times
    if len(t) < 3:  # two keys make no grid
        return default
    step = float(np.diff(t).min())
    on_grid = np.abs((t - t[0]) / step - np.round((t - t[0]) / step)) < 1e-3
    if step <= 0 or not on_grid.all():
        return default
    rate = 1.0 / step
    return rate * max(1, round(default / rate))


def heldout_check(clip: Clip, key_idx: np.ndarray, methods: list[Method], rt: Retargeter | None) -> dict[str, Any] | None:
    """How each of ``methods`` does on this very clip, with no ground truth: every other run of
    consecutive keys (a lone key is a run; up to CHECK_KEYS runs) is left out, filled from the keys
    around it, and compared with the real key poses (mean joint position error, the clip's units).
    Whole runs, so that with ``--context K --gap G`` the check fills long gaps, as the clip's own are,
    not the one-frame holes between context keys; in a key-only file (``meta.keyed``: frames far
    apart in time) every key is a run of its own. SLERP is measured too when not among them;
    ``ratio`` is the first method's error over SLERP's, ``best`` the method with the lowest error.
    ``rt`` retargets the methods on LaFAN1. None with fewer than 3 runs."""
    held, kept = held_out_runs(key_idx, lone=clip.meta.keyed)
    if not len(held):
        return None
    times = clip.frame_times[held]
    _, truth = clip.frames(held).global_transforms()
    error = {}
    for m in methods + ([] if any(m.name == "slerp" for m in methods) else [Slerp()]):
        rot, pos, _ = retargeted_fill(clip, kept, m, times, rt) if m.needs_lafan1 else fill(clip, kept, m, times)
        _, got = forward_kinematics(rot, pos, clip.skeleton.parents)
        error[m.name] = float(np.linalg.norm(got - truth, axis=-1).mean())
    ratio = error[methods[0].name] / max(error["slerp"], 1e-12)
    best = min((m.name for m in methods), key=error.__getitem__)
    return {"held_out_keys": int(len(held)), "position_error": error, "ratio": round(ratio, 4), "best": best}


def truth_check(name: str, in_between_frames: int, error: float, slerp_error: float) -> dict[str, Any]:
    """The self-check where the input has the frames between the keys (keys picked from a dense
    clip): no estimate needed, the report's mean joint position error of the completion (method
    ``name``) and of SLERP against those frames (its ``baseline``). Same fields as
    :func:`heldout_check`, with ``in_between_frames`` for ``held_out_keys``."""
    errors = {name: error, "slerp": slerp_error}
    return {
        "in_between_frames": int(in_between_frames),
        "position_error": errors,
        "ratio": round(error / max(slerp_error, 1e-12), 4),
        "best": min(errors, key=errors.get),
    }


def _slerp_at(clip: Clip, key_idx: np.ndarray, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SLERP's local rotations and positions at ``frames`` of ``clip`` from its keys ``key_idx``
    (the report's baseline for :func:`truth_check`)."""
    return fill(clip, key_idx, Slerp(), clip.frame_times[frames])[:2]


def lost_to_slerp(check: dict[str, Any]) -> bool:
    """Whether a self-check says its method did worse than SLERP: on the input's own frames
    (:func:`truth_check`) by any amount; on held-out keys (:func:`heldout_check`, an estimate from
    gaps twice the clip's own) by more than ``ESTIMATE_MARGIN``."""
    return check["ratio"] > (1.0 if "in_between_frames" in check else ESTIMATE_MARGIN)


def _lost_note(name: str, check: dict[str, Any]) -> str:
    """The note of a self-check (:func:`heldout_check`, :func:`truth_check`) that ``name`` lost to SLERP."""
    e = check["position_error"]
    where = (
        f"this clip's own {check['in_between_frames']} in-between frames"
        if "in_between_frames" in check
        else f"{check['held_out_keys']} held-out keys of this clip"
    )
    return (
        f"{name} did worse than slerp on {where} (joint position error {e[name]:.3g} vs {e['slerp']:.3g}): "
        "the retarget map may not suit this character; --method slerp may be better"
    )


def held_out_runs(key_idx: np.ndarray, lone: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The keys :func:`heldout_check` leaves out (every other run of consecutive keys, the first
    and last runs kept; with ``lone`` every key a run) and the keys it fills them from, among the
    first 2 * CHECK_KEYS + 1 runs."""
    breaks = np.arange(1, len(key_idx)) if lone else np.flatnonzero(np.diff(key_idx) > 1) + 1
    runs = np.split(key_idx, breaks)[: 2 * CHECK_KEYS + 1]
    if len(runs) < 3:
        return np.zeros(0, dtype=np.int64), key_idx
    last = len(runs) - 1
    held = [r for i, r in enumerate(runs) if i % 2 and i != last]
    kept = [r for i, r in enumerate(runs) if not i % 2 or i == last]
    return np.concatenate(held), np.concatenate(kept)


def _auto(
    clip: Clip, key_idx: np.ndarray, checkpoint: str | Path | None, runtime: str, map_choice: str | Path | None, notes: list[str]
) -> tuple[Method, dict[str, Any] | None, Retargeter | None]:
    """``--method auto``: TWTR (where a map fits), cubic or SLERP, whichever fills the clip's held-out
    keys best; TWTR, or cubic where no map fits, when there are too few keys to hold any out.
    Returns the method, the check, and the clip's retargeter (None where no map fits)."""
    candidates: list[Method] = [get_method("cubic"), Slerp()]
    rt = None
    try:
        rt = retargeter_for(clip, map_choice, frames=key_idx)
        candidates.insert(0, get_method("twtr", checkpoint, runtime))
    except RetargetError as e:
        notes.append(f"twtr needs a retarget map and {e.message}: chose between cubic and slerp")
    check = heldout_check(clip, key_idx, candidates, rt)
    if check is None:
        return candidates[0], None, rt
    e = check["position_error"]
    notes.append(
        f"auto: {check['best']} filled {check['held_out_keys']} held-out keys best (joint position error "
        + ", ".join(f"{name} {v:.3g}" for name, v in e.items())
        + ")"
    )
    return next(m for m in candidates if m.name == check["best"]), check, rt


def complete_clip(
    clip: Clip,
    options: CompletionOptions,
    *,
    method: Method | None = None,
    key_frames: np.ndarray | None = None,
    stats: metrics.PositionStats | None = None,
    exact_key_times: bool = True,
) -> Completion:
    """Complete ``clip`` as ``options`` say (:class:`tweenkit.options.CompletionOptions`).

    A clip whose every frame is a key (``clip.meta.keyed``: USD samples, glTF keys) needs no
    key option; its output is sampled at ``options.fps``, by default the file's own rate.
    Method "auto" is whichever of TWTR (where a retarget map fits), cubic and SLERP fills the
    clip's held-out keys best (:func:`_auto`, said in ``notes``). A method on LaFAN1 is checked
    against SLERP: on the clip's own in-between frames where the input has them (:func:`truth_check`, from the report),
    else on held-out keys (:func:`heldout_check`); a loss is in ``notes``. ``method`` (a
    :class:`Method` object) and ``key_frames`` (frame indices) stand in for the options' own;
    ``stats`` are position statistics for L2P (read from ``options.stats`` when not given)."""
    start = time.perf_counter()
    key_idx, fps = _key_frames(clip, options, key_frames)
    clip = _named_keys_for_all(clip, options, key_frames)
    stats = stats or (load_stats(options.stats) if options.stats else None)
    notes: list[str] = []
    check = rt = None
    auto = method is None and options.method == AUTO
    if auto:
        m, check, rt = _auto(clip, key_idx, options.checkpoint, options.runtime, options.map_choice, notes)
    else:
        m = method or get_method(options.method, options.checkpoint, options.runtime)
    map_choice, smooth, foot_lock = options.map_choice, options.smooth, options.foot_lock
    times, out_fps = _output_times(clip, key_idx, fps, exact_key_times)
    dense = fps is None and len(key_idx) < clip.num_frames  # the input has the frames to fill: a ground truth
    checked = m.needs_lafan1 and not auto  # checked against SLERP (auto's own check chose it)
    cancel.check()
    if m.needs_lafan1:
        stages.reached("retargeting", 0)
        rt = rt or retargeter_for(clip, map_choice, frames=key_idx)
        stages.reached("retargeting")
        rot, pos, out_keys = retargeted_fill(clip, key_idx, m, times, rt)
        cancel.check()
        if checked and not dense:
            check = heldout_check(clip, key_idx, [m], rt)
    else:
        rot, pos, out_keys = fill(clip, key_idx, m, times)
    bvh = _bvh_reference(clip.meta.bvh, key_idx, clip.frame_times[key_idx], times) if clip.meta.bvh else None
    meta = clip.meta.replace(keyed=False, key_mask=None, bvh=bvh)
    out = clip.replace(rotations=rot, positions=pos, fps=out_fps, meta=meta, times=times)
    if smooth:
        from tweenkit.methods.smoothing import smooth_clip

        out = smooth_clip(out, out_keys, smooth)
    # Feet are locked and measured on the map the method used, else the one asked for, else the clip's own.
    rig = rig_of(clip, rt.map if rt else _asked_map(clip, map_choice, strict=foot_lock))
    floored = _on_legs(keep_above_keys, out, out_keys, rig) if m.floor else None  # first: a foot is locked on the floor
    out = floored[0] if floored else out
    locked = _on_legs(lock_feet, out, out_keys, rig) if foot_lock else None
    if foot_lock and not locked:
        notes.append("--foot-lock needs the legs a retarget map names, and none fits this skeleton: feet left as generated")
    out = locked[0] if locked else out
    generated = np.setdiff1d(np.arange(out.num_frames), out_keys)
    if not len(generated) and key_frames is None and options.keys.is_empty():
        notes.append("nothing generated: every frame is a key (pick keys with --every or --keys, or resample with --fps)")
    result = Completion(
        out, out_keys, generated, clip if dense else None, m.name, time.perf_counter() - start, notes=notes, rig=rig
    )
    against_truth = checked and dense and len(generated)
    slerp_at = functools.partial(_slerp_at, clip, key_idx) if against_truth else None
    rep = result.report = report(result, stats, slerp_at)
    if against_truth:
        slerp_error = rep.accuracy.pop("baseline_position_error")
        check = truth_check(m.name, len(generated), rep.accuracy["position_error"], slerp_error)
    if checked and check and lost_to_slerp(check):
        notes.append(_lost_note(m.name, check))
    rep.name, rep.method_requested, rep.heldout_check, rep.notes = clip.meta.name, AUTO if auto else None, check or None, notes
    rep.foot_lock = {"legs": locked[1], "frames_changed": locked[2]} if locked else None
    rep.floor = {"legs": floored[1], "frames_changed": floored[2]} if floored and floored[2] else None
    if rt is not None:
        rep.retarget = {"map": rt.map.name, "found": rt.map.found, "twist_deg": rt.twist_deg, "missing": rt.missing}
    return result


def _named_keys_for_all(clip: Clip, options: CompletionOptions, key_frames: np.ndarray | None) -> Clip:
    """A keyed file completed without key options keeps each joint's own keys (a glTF channel's, an
    FBX curve's); keys the options or ``key_frames`` name are keys of every joint."""
    if key_frames is None and options.keys.is_empty():
        return clip
    return clip.replace(meta=clip.meta.replace(key_mask=None))


def _key_frames(clip: Clip, options: CompletionOptions, key_frames: np.ndarray | None) -> tuple[np.ndarray, float | None]:
    """The key frame indices and the output rate: a key-only file completed without ``--fps`` keeps
    its own rate (:func:`_own_rate`), and an ``--fps`` that is the clip's own rate (within
    ``SAME_RATE``) is as none."""
    fps, keys = options.fps, options.keys
    keyed = clip.meta.keyed
    if key_frames is None and keys.is_empty() and fps is None and not keyed:
        raise UsageError("say which frames are keys: --keys, --every or --context/--gap (or --fps to resample a key-only file)")
    if fps is not None and 0 < fps < float("inf") and clip.evenly_spaced() and abs(fps * clip.frame_step() - 1.0) <= SAME_RATE:
        fps = None
    if key_frames is not None:
        return np.asarray(key_frames, dtype=np.int64), fps
    key_idx = keys.resolve(clip.num_frames)
    if keys.is_empty() and keyed and fps is None:
        fps = _own_rate(clip)
    return key_idx, fps


def _asked_map(clip: Clip, map_choice: str | Path | None, strict: bool) -> RetargetMap | None:
    """The user's ``--map`` for a completion that did not retarget: for foot locking it must fit
    (``strict``: its error is the user's), for measuring feet the clip's own map stands in."""
    if not map_choice:
        return None
    try:
        return find_map(clip.skeleton, map_choice, clip=clip)
    except RetargetError:
        if strict:
            raise
        return None


def _on_legs(fix: Callable, clip: Clip, key_frames: np.ndarray, rig: tuple[dict[str, int], int]) -> tuple[Clip, int, int] | None:
    """``fix`` (:func:`lock_feet` or :func:`keep_above_keys`) on the legs ``rig``
    (:func:`tweenkit.report.completion.rig_of`) names: the clip, how many legs and how many frames
    were changed; None where no map names any legs."""
    joints, up = rig
    legs = legs_of(joints)
    if not legs:
        return None
    out, changed = fix(clip, key_frames, legs, up, in_place=True)  # the clip's arrays are complete_clip's own
    return out, len(legs), changed


def _bvh_reference(layout: BvhLayout, key_idx: np.ndarray, key_times: np.ndarray, times: np.ndarray) -> BvhLayout:
    """Euler angles the BVH writer should stay near: the keys' own values, interpolated between keys
    (worked out a block at a time as the writer asks for them)."""
    ref = layout.euler_reference
    if ref is None:
        return layout
    return layout.replace(euler_reference=BetweenKeys(np.asarray(ref[key_idx]), key_times, times))


def report(result: Completion, stats: metrics.PositionStats | None = None, baseline: Callable | None = None) -> ClipReport:
    """A completion's report: what was done, and the metrics of :func:`tweenkit.report.completion.completion_report`
    (``baseline`` as there)."""
    out = result.clip
    figures = completion_report(out, result.key_frames, result.generated, result.ground_truth, stats, result.rig, baseline)
    checks = figures.pop("checks")
    return ClipReport(
        result.method,
        int(out.num_frames),
        int(len(result.key_frames)),
        int(len(result.generated)),
        float(out.fps),
        round(result.seconds, 4),
        checks,
        figures,
    )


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
    report: CompletionReport | dict[str, Any]  # a completion's typed report; convert's and retarget's records

    def to_json(self) -> dict[str, Any]:
        """The report as JSON (for a completion, the schema of docs/report.md)."""
        return self.report.to_json() if isinstance(self.report, CompletionReport) else self.report


def _check_paths(input: Path, output: Path, force: bool) -> None:
    if output.exists() and output.resolve() == input.resolve():
        raise UsageError("output would overwrite the input", output)
    if output.exists() and not force:
        raise UsageError("output exists (use --force to overwrite)", output)
    for beside in formats.companions(output):
        if beside.exists() and not force:
            raise UsageError(f"{beside.name} exists beside it (use --force to overwrite)", output)
    if output.parent.exists() and not output.parent.is_dir():
        raise UsageError("cannot write here: the output's folder is a file", output)


def complete(
    input: str | Path,
    output: str | Path,
    options: CompletionOptions | None = None,
    *,
    report_path: str | Path | None = None,
    report_html_path: str | Path | None = None,
    force: bool = False,
    read_options: ReadOptions | None = None,
    write_options: WriteOptions | None = None,
) -> FileResult:
    """Read ``input``, complete each clip in it as ``options`` say (default: every frame of a key-only
    file, SLERP), write ``output`` (format from its extension), the JSON report and, with
    ``report_html_path``, a page of pictures of it (:mod:`tweenkit.report.html`)."""
    input, output = Path(input), Path(output)
    options = options or CompletionOptions()
    _check_paths(input, output, force)
    preload(options.method, options.checkpoint, options.runtime)
    stats = load_stats(options.stats) if options.stats else None
    stages.reached("reading", 0)
    doc = formats.load(input, read_options)
    stages.reached("reading")
    exact = not formats.evenly_spaced(output)  # other formats keep keys between grid frames as frames of their own
    spec = options.keys
    with about(input):
        done = [complete_clip(c, options, stats=stats, exact_key_times=exact) for c in doc.clips]
    report = CompletionReport(str(input), str(output), spec.describe(), doc.info, [d.report for d in done])
    cancel.check()
    stages.reached("writing", 0)
    with together():  # the output, its sidecar and the report appear together or not at all
        formats.save(doc.with_clips([d.clip for d in done]), output, write_options)
        if report_path:
            write_json(report.to_json(), report_path)
        if report_html_path:
            sheets = [
                Sheet(
                    c.meta.name or input.name,
                    d.clip,
                    d.key_frames,
                    d.generated,
                    d.ground_truth,
                    *feet_and_up(d.clip, d.rig),
                    d.report.to_json(),
                )
                for c, d in zip(doc.clips, done)
            ]
            write_text(report_page(f"tweenkit: {input.name}", sheets), report_html_path)
    stages.reached("writing")
    return FileResult(input, output, done, report)


def convert(
    input: str | Path,
    output: str | Path,
    *,
    force: bool = False,
    read_options: ReadOptions | None = None,
    write_options: WriteOptions | None = None,
) -> FileResult:
    """Write ``input``'s clips in ``output``'s format, frame for frame, with no in-betweening."""
    input, output = Path(input), Path(output)
    _check_paths(input, output, force)
    doc = formats.load(input, read_options)
    formats.save(doc, output, write_options)
    clips = [{"name": c.meta.name, "frames": c.num_frames, "joints": c.skeleton.num_joints} for c in doc.clips]
    return FileResult(input, output, [], {"input": str(input), "output": str(output), "source": doc.info, "clips": clips})


def retarget_file(
    input: str | Path,
    output: str | Path,
    *,
    map_choice: str | Path | None = None,
    force: bool = False,
    read_options: ReadOptions | None = None,
) -> FileResult:
    """Write ``input``'s (first) clip retargeted onto the LaFAN1 skeleton, in ``output``'s format."""
    input, output = Path(input), Path(output)
    _check_paths(input, output, force)
    doc = formats.load(input, read_options)
    clip = doc.clips[0]
    with about(input):
        rt = retargeter_for(clip, map_choice, input)
        lafan = rt.to_lafan1(clip)
    formats.write(lafan, output)
    report = {
        "input": str(input),
        "output": str(output),
        "source": doc.info,
        "map": rt.map.name,
        "found": rt.map.found,
        "frames": clip.num_frames,
    }
    return FileResult(input, output, [], report)


def suggest_map(input: str | Path, *, name: str | None = None, read_options: ReadOptions | None = None) -> str:
    """A retarget-map TOML file for ``input``'s skeleton, found from its shape, to review and pass back with ``--map``."""
    from tweenkit.retarget import auto_map

    input = Path(input)
    clip = formats.read(input, read_options)
    with about(input):
        rmap = auto_map(clip.skeleton, clip, input)
    rmap.name = name or input.stem
    comment = (
        f"Retarget map for {input.name}, made by tweenkit: {rmap.description}.\n"
        "Every joint below was guessed from the geometry: review it, edit what is wrong, then use it with --map FILE.toml."
    )
    return rmap.to_toml(comment)
