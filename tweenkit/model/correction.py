"""How much of the network's correction to keep, by gap: the checkpoint's calibration.

A calibrated checkpoint's ``config.json`` holds ``correction_weights``: for gaps after a run of
contiguous keys (``context``, the paper's layout) and for gaps between lone keys (``sparse``,
as ``--every`` gives), a weight in [0, 1] at a few gap lengths (network frames). A frame's
output is its input filling moved that fraction of the way to the network's (SLERP for
rotations, linear for the root): 1 is the network, 0 the interpolation. Weights are fitted on
validation windows (:mod:`tweenkit.tasks.calibrate`), never on the clips a model is judged on;
between the fitted lengths they are interpolated, beyond them held.
"""
from __future__ import annotations

import numpy as np

from tweenkit import quat
from tweenkit.model.features import next_known, previous_known

LAYOUTS = ("context", "sparse")


def gap_layout(known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each frame (B, T): the length of the gap between the keys around it, and whether a key
    directly before the gap's first key makes it a ``context`` gap (else ``sparse``)."""
    T = known.shape[1]
    prev, nxt = previous_known(known), next_known(known)
    gap = np.where((prev >= 0) & (nxt < T), nxt - prev, 0)
    before = np.take_along_axis(known, np.clip(prev - 1, 0, T - 1), axis=1) & (prev >= 1)
    return gap, before


def weights_for(table: dict, known: np.ndarray) -> np.ndarray:
    """The correction weight of every frame (B, T) from a ``correction_weights`` table."""
    gap, context = gap_layout(known)
    out = np.ones(known.shape)
    for name in LAYOUTS:
        if name in table:
            lengths, w = np.array(table[name]["gap"], float), np.array(table[name]["weight"], float)
            sel = context == (name == "context")
            out[sel] = np.interp(gap[sel], lengths, w)
    return out


def blend(in_rot: np.ndarray, in_root: np.ndarray, net_rot: np.ndarray, net_root: np.ndarray,
          w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The input filling moved ``w (B, T)`` of the way to the network's output."""
    rot = quat.slerp(in_rot, net_rot, np.broadcast_to(w[..., None], net_rot.shape[:-1]))
    return rot, in_root + w[..., None] * (net_root - in_root)
