"""Transform helpers shared by the scene formats (USD, glTF): scales and placements.

tweenkit's clips carry rotations and translations only; scene formats also have joint
scales and a placement above the skeleton. These helpers fold both into the clip on
reading and take them out again on writing, exactly inverse to each other.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit import quat


def parent_scale(scales: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(T, J) the accumulated uniform scale of each joint's parent (1 for roots).

    scales : (T, J, 3) local joint scales. A joint's translation is stored multiplied by this
    factor, so that joint positions match the format's own (mirroring scales of -1 included)."""
    prod = np.prod(scales, axis=-1)
    uniform = np.sign(prod) * np.abs(prod) ** (1.0 / 3.0)
    acc = np.ones_like(uniform)
    out = np.ones_like(uniform)
    for j, p in enumerate(parents):
        out[:, j] = acc[:, p] if p >= 0 else 1.0
        acc[:, j] = out[:, j] * uniform[:, j]
    return out


def interp_samples(sample_times: np.ndarray, values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of (T, ...) ``values`` at ``times``, held outside the samples."""
    flat = values.reshape(len(sample_times), -1)
    out = np.empty((len(times), flat.shape[1]))
    for c in range(flat.shape[1]):
        out[:, c] = np.interp(times, sample_times, flat[:, c])
    return out.reshape((len(times),) + values.shape[1:])


@dataclass
class Placement:
    """A similarity transform (rotation, uniform scale, translation) above a skeleton's roots.

    ``fold`` applies it to local root rotations/translations and scales every other
    translation, giving the clip in world space; ``unfold`` undoes exactly that."""

    rotation: np.ndarray  # (4,) w first
    scale: float
    translation: np.ndarray  # (3,)

    @classmethod
    def from_matrix(cls, m: np.ndarray) -> "Placement":
        """From a 4x4 column-vector matrix; shear and non-uniform scale are approximated."""
        linear = np.asarray(m, dtype=np.float64)[:3, :3]
        det = np.linalg.det(linear)
        scale = float(np.sign(det) * abs(det) ** (1.0 / 3.0)) if abs(det) > 1e-12 else 1.0
        u, _, vt = np.linalg.svd(linear / scale)
        return cls(quat.from_matrix(u @ vt), scale, np.asarray(m, dtype=np.float64)[:3, 3].copy())

    def fold(self, rot: np.ndarray, pos: np.ndarray, roots: np.ndarray, unit: float) -> tuple[np.ndarray, np.ndarray]:
        """rot (..., J, 4), pos (..., J, 3) local; ``roots`` (J,) bool; ``unit`` converts lengths (e.g. m -> cm)."""
        rot, pos = rot.copy(), pos * (self.scale * unit)
        rot[..., roots, :] = quat.mul(self.rotation, rot[..., roots, :])
        pos[..., roots, :] = quat.rotate(self.rotation, pos[..., roots, :]) + self.translation * unit
        return rot, pos

    def unfold(self, rot: np.ndarray, pos: np.ndarray, roots: np.ndarray, unit: float) -> tuple[np.ndarray, np.ndarray]:
        rot, pos = rot.copy(), pos.copy()
        back = quat.conj(self.rotation)
        rot[..., roots, :] = quat.mul(back, rot[..., roots, :])
        pos[..., roots, :] = quat.rotate(back, pos[..., roots, :] - self.translation * unit)
        return rot, pos / (self.scale * unit)
