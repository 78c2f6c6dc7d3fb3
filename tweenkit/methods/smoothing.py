"""Moving-average smoothing for any method's output, keys unchanged, no jump next to a key.

The moving average (window ``W`` frames, centred) runs over positions and over
sign-aligned quaternion components, renormalised. To keep every key exact without a
step beside it, the difference between a key and its smoothed value is spread back
linearly over the neighbouring generated frames (for rotations, as a rotation: the
correction ``q_key * inv(q_smoothed_key)`` is SLERPed between keys).
"""

from __future__ import annotations

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Clip
from tweenkit.core.timeline import segments
from tweenkit.errors import UsageError


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average along axis 0, edges padded by repetition."""
    pad = window // 2
    padded = np.concatenate([np.repeat(x[:1], pad, axis=0), x, np.repeat(x[-1:], window - 1 - pad, axis=0)])
    c = np.cumsum(padded, axis=0)
    c = np.concatenate([np.zeros_like(c[:1]), c])
    return (c[window:] - c[:-window]) / window


def smooth_clip(clip: Clip, key_frames: np.ndarray, window: int) -> Clip:
    """``clip`` with generated frames smoothed by a ``window``-frame moving average."""
    if window < 1:
        raise UsageError("--smooth must be at least 1 frame")
    if window == 1 or clip.num_frames < 3 or len(key_frames) == 0:
        return clip
    keys = np.asarray(key_frames)
    rot = quat.make_continuous(clip.rotations)
    s_rot = quat.normalize(moving_average(rot, window))
    s_pos = moving_average(clip.positions, window)
    t = np.arange(clip.num_frames, dtype=np.float64)
    kt = keys.astype(np.float64)
    i, a = segments(kt, t)
    # Rotation corrections at keys, spread between keys.
    corr = quat.mul(rot[keys], quat.conj(s_rot[keys]))
    if len(keys) > 1:
        c = quat.slerp(corr[i], corr[np.minimum(i + 1, len(keys) - 1)], np.broadcast_to(a[:, None], s_rot.shape[:2]))
        d = s_pos[keys]
        dp = clip.positions[keys] - d
        p_corr = dp[i] + a[:, None, None] * (dp[np.minimum(i + 1, len(keys) - 1)] - dp[i])
    else:
        c = np.broadcast_to(corr[0], s_rot.shape)
        p_corr = np.broadcast_to(clip.positions[keys[0]] - s_pos[keys[0]], s_pos.shape)
    out_rot = quat.normalize(quat.mul(c, s_rot))
    out_pos = s_pos + p_corr
    out_rot[keys] = clip.rotations[keys]
    out_pos[keys] = clip.positions[keys]
    return clip.replace(rotations=out_rot, positions=out_pos)
