"""Metrics of the LaFAN1 benchmark (Harvey et al. 2020) and checks that need no ground truth.

Benchmark metrics take global quantities of the generated (transition) frames:

* ``l2q`` : mean over sequences and frames of the L2 norm, over all joints and
  components, of the global-quaternion difference.
* ``l2p`` : the same for global positions after normalising every coordinate
  (joint x axis) by a mean and standard deviation.
* ``npss`` : power-weighted earth mover's distance between the normalised power spectra
  (real part of the FFT over time, squared) of ground truth and prediction, over all
  joint-quaternion components.

Arrays are ``(N, T, J, 4)`` / ``(N, T, J, 3)``: N sequences of T transition frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PositionStats:
    """Per-coordinate statistics of global positions: mean, std of shape (J, 3)."""

    mean: np.ndarray
    std: np.ndarray
    source: str = "clip"

    @classmethod
    def of(cls, global_positions: np.ndarray, source: str = "clip") -> PositionStats:
        """Statistics of one clip's global positions (..., J, 3)."""
        flat = global_positions.reshape(-1, *global_positions.shape[-2:])
        return cls.floored(flat.mean(axis=0), flat.std(axis=0), source)

    @classmethod
    def floored(cls, mean: np.ndarray, std: np.ndarray, source: str = "clip") -> PositionStats:
        """A clip's mean and std, each std floored at the clip's median std: a coordinate that barely
        moves in it (a foot planted flat for the whole clip has a height std of 1e-5 cm) would
        otherwise dominate L2P."""
        return cls(mean, np.maximum(std, np.median(std)), source)

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) / np.where(self.std > 1e-8, self.std, 1.0)

    def to_json(self) -> dict:
        return {"mean": self.mean.tolist(), "std": self.std.tolist(), "source": self.source}

    @classmethod
    def from_json(cls, data: dict, source: str) -> PositionStats:
        return cls(np.asarray(data["mean"], dtype=np.float64), np.asarray(data["std"], dtype=np.float64), source)


def l2q_frames(gt_global_rot: np.ndarray, pred_global_rot: np.ndarray) -> np.ndarray:
    """Per-frame L2Q of ``(..., T, J, 4)`` arrays: shape ``(..., T)``."""
    diff = (pred_global_rot - gt_global_rot).reshape(*gt_global_rot.shape[:-2], -1)
    return np.linalg.norm(diff, axis=-1)


def l2q(gt_global_rot: np.ndarray, pred_global_rot: np.ndarray) -> float:
    """L2Q over ``(..., T, J, 4)`` arrays."""
    return float(np.mean(l2q_frames(gt_global_rot, pred_global_rot)))


def l2p_frames(gt_global_pos: np.ndarray, pred_global_pos: np.ndarray, stats: PositionStats) -> np.ndarray:
    """Per-frame L2P of ``(..., T, J, 3)`` arrays, normalised by ``stats``: shape ``(..., T)``."""
    diff = stats.normalize(pred_global_pos) - stats.normalize(gt_global_pos)
    return np.linalg.norm(diff.reshape(*diff.shape[:-2], -1), axis=-1)


def l2p(gt_global_pos: np.ndarray, pred_global_pos: np.ndarray, stats: PositionStats) -> float:
    """L2P over ``(..., T, J, 3)`` arrays, normalised by ``stats``."""
    return float(np.mean(l2p_frames(gt_global_pos, pred_global_pos, stats)))


def npss_terms(gt: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per (sequence, feature) EMD and weight for ``(N, T, D)`` arrays."""
    gt_power = np.square(np.real(np.fft.fft(gt, axis=1)))
    pred_power = np.square(np.real(np.fft.fft(pred, axis=1)))
    gt_total = gt_power.sum(axis=1)
    pred_total = pred_power.sum(axis=1)
    gt_cdf = np.cumsum(gt_power / np.where(gt_total > 0, gt_total, 1.0)[:, None, :], axis=1)
    pred_cdf = np.cumsum(pred_power / np.where(pred_total > 0, pred_total, 1.0)[:, None, :], axis=1)
    emd = np.sum(np.abs(pred_cdf - gt_cdf), axis=1)
    return emd, gt_total


def npss(gt_global_rot: np.ndarray, pred_global_rot: np.ndarray) -> float:
    """NPSS over ``(N, T, J, 4)`` arrays (joints and components flattened into features)."""
    N, T = gt_global_rot.shape[:2]
    emd, weight = npss_terms(gt_global_rot.reshape(N, T, -1), pred_global_rot.reshape(N, T, -1))
    return float(np.average(emd, weights=weight)) if weight.sum() > 0 else 0.0


class NpssPool:
    """NPSS of many sequences, their weights pooled, added one sequence at a time (no list of them kept)."""

    def __init__(self) -> None:
        self.weighted = self.total = 0.0

    def add(self, gt: np.ndarray, pred: np.ndarray) -> None:
        """One sequence of ground truth and prediction, ``(T, ...)``."""
        self.add_many(gt[None], pred[None])

    def add_many(self, gt: np.ndarray, pred: np.ndarray) -> None:
        """Sequences of the same length, ``(N, T, ...)``, at once."""
        N, T = gt.shape[:2]
        e, w = npss_terms(gt.reshape(N, T, -1), pred.reshape(N, T, -1))
        self.weighted += float(np.sum(e * w))
        self.total += float(np.sum(w))

    def value(self) -> float:
        return self.weighted / self.total if self.total > 0 else 0.0


# --- checks without ground truth ------------------------------------------------------


def runs(mask: np.ndarray) -> list[np.ndarray]:
    """Maximal runs of True in a 1-D mask, as index arrays."""
    idx = np.nonzero(mask)[0]
    if idx.size == 0:
        return []
    breaks = np.nonzero(np.diff(idx) > 1)[0] + 1
    return np.split(idx, breaks)


def foot_joints(names: list[str]) -> list[int]:
    """Joints whose names say foot, ankle or toe."""
    keys = ("foot", "toe", "ankle")
    return [j for j, n in enumerate(names) if any(k in n.lower() for k in keys) and "end" not in n.lower()]


def foot_sliding(global_pos: np.ndarray, feet: list[int], height: float, frames: np.ndarray | None = None, up: int = 1) -> float:
    """Mean horizontal foot speed (units per frame) while a foot is in ground contact.

    A foot is in contact when it is within ``0.03 * height`` of its lowest point in the clip
    along axis ``up`` (1: Y, 2: Z). ``height`` is the character's size (e.g. leg length).
    ``frames`` limits the average to those frame indices (the generated ones).
    """
    if not feet or global_pos.shape[0] < 2:
        return 0.0
    f = global_pos[:, feet]  # (T, F, 3)
    y = f[..., up]
    contact = (y - y.min(axis=0, keepdims=True)) < 0.03 * height
    step = np.linalg.norm(np.diff(f[..., [a for a in range(3) if a != up]], axis=0), axis=-1)  # (T-1, F)
    both = contact[1:] & contact[:-1]
    if frames is not None:
        sel = np.zeros(len(step), dtype=bool)
        sel[np.clip(frames[frames > 0] - 1, 0, len(step) - 1)] = True
        both &= sel[:, None]
    return float(step[both].mean()) if both.any() else 0.0


def jerk(third_differences: np.ndarray, fps: float, frames: np.ndarray | None = None) -> float:
    """Mean magnitude of the third time derivative of joint positions (units / s^3), from the norms
    of the positions' third differences over frames, (T-3, J), or their mean over the joints,
    (T-3,) (every frame has all joints, so the mean is the same); ``frames`` limits it to those."""
    j = third_differences * fps**3
    if len(j) == 0:
        return 0.0
    if frames is not None:
        sel = np.zeros(len(j), dtype=bool)
        sel[np.clip(frames - 2, 0, len(j) - 1)] = True
        j = j[sel]
    return float(j.mean()) if j.size else 0.0


def bone_lengths(global_pos: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """The length of every bone (from each non-first joint to its parent) per frame: (T, J-1)."""
    return np.linalg.norm(global_pos[:, 1:] - global_pos[:, parents[1:]], axis=-1)


def rigid_bones(key_lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's mean length over the key frames (``key_lengths`` (K, J-1) from :func:`bone_lengths`),
    and which bones are rigid: their length varies by under 1% over the keys (bones that carry a
    trajectory, such as an extra root above the hips, are left out)."""
    ref = key_lengths.mean(axis=0)
    return ref, (ref > 1e-6) & (key_lengths.std(axis=0) < 0.01 * np.maximum(ref, 1e-6))


def bone_length_drift(lengths: np.ndarray, ref: np.ndarray, rigid: np.ndarray) -> float:
    """Largest relative change, over the frames of ``lengths`` (n, J-1), of a rigid bone from its
    length at the keys (:func:`rigid_bones`)."""
    if not len(lengths) or not rigid.any():
        return 0.0
    return float(np.max(np.abs(lengths[:, rigid] - ref[rigid]) / ref[rigid]))
