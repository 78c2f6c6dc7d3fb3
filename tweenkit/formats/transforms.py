"""Transform helpers shared by the scene formats (USD, glTF): scales and placements.

tweenkit's clips carry rotations and translations only; scene formats also have joint
scales and a placement above the skeleton. These helpers fold both into the clip on
reading and take them out again on writing, exactly inverse to each other.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Clip, Skeleton
from tweenkit.core.timeline import segments
from tweenkit.errors import FormatError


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
    if len(sample_times) < 2:
        return np.repeat(values[:1], len(times), axis=0)
    i, a = segments(sample_times, times)
    a = a.reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i] + a * (values[i + 1] - values[i])


Place = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def clip_from_trs(
    names: list[str],
    parents: np.ndarray,
    rotations: np.ndarray,
    translations: np.ndarray,
    scales: np.ndarray,
    rest: tuple[np.ndarray, np.ndarray, np.ndarray],
    place: Place,
):
    """A format's local joint TRS as a tweenkit skeleton and clip arrays.

    rotations (T, J, 4) w first, translations and scales (T, J, 3); rest: (J, 3), (J, 4), (J, 3)
    translations, rotations, scales. ``place(rot, pos)`` turns local rotations/translations
    into tweenkit's frame (axis, units, placement). Scales are folded into the translations
    below them. Returns (skeleton, rotations, positions, translated (J,) bool)."""
    rest_t, rest_r, rest_s = rest
    for what, s in (("scales", scales), ("rest scales", rest_s)):
        tiny = np.abs(np.prod(s, axis=-1)) < 1e-12
        if tiny.any() or not np.all(np.isfinite(s)):
            j = int(np.nonzero(tiny | ~np.all(np.isfinite(s), axis=-1))[-1][0])
            raise FormatError(
                f"joint {names[j]!r}: its {what} are zero or not finite (a joint scaled to nothing cannot be animated)"
            )
    rot, pos = place(rotations, translations * parent_scale(scales, parents)[..., None])
    rest_rot, rest_pos = place(rest_r[None], (rest_t * parent_scale(rest_s[None], parents)[0, :, None])[None])
    skeleton = Skeleton(names, parents, rest_pos[0], rest_rotations=rest_rot[0])
    translated = np.abs(pos - rest_pos[0]).max(axis=0).max(axis=-1) > 1e-6 * max(1.0, float(np.abs(rest_pos).max()))
    translated[np.asarray(parents) < 0] = True
    return skeleton, rot, pos, translated


def trs_from_clip(clip: Clip, scales: np.ndarray, unplace: Place) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`clip_from_trs` for a clip's frames: local rotations and translations.

    scales : (T, J, 3) the joints' scales at the clip's frames."""
    rot, pos = unplace(clip.rotations, clip.positions)
    return rot, pos / parent_scale(scales, clip.skeleton.parents)[..., None]


@dataclass
class Placement:
    """A similarity transform (rotation, uniform scale, translation) above a skeleton's roots.

    ``fold`` applies it to local root rotations/translations and scales every other
    translation, giving the clip in world space; ``unfold`` undoes exactly that."""

    rotation: np.ndarray  # (4,) w first
    scale: float
    translation: np.ndarray  # (3,)

    @classmethod
    def from_matrix(cls, m: np.ndarray) -> Placement:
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


def place_roots(
    placement: dict[int, Placement], rot: np.ndarray, pos: np.ndarray, parents: np.ndarray, unit: float, undo: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Fold each root joint's placement (``placement[root]``) into its subtree, lengths times
    ``unit`` (world space, cm); with ``undo`` take it out again."""
    rot, pos = rot.copy(), pos.copy()
    for j in np.nonzero(np.asarray(parents) < 0)[0]:
        subtree = _subtree(parents, j)
        root = subtree == j
        place = placement[int(j)]
        r, p = (place.unfold if undo else place.fold)(rot[..., subtree, :], pos[..., subtree, :], root, unit)
        rot[..., subtree, :], pos[..., subtree, :] = r, p
    return rot, pos


def _subtree(parents: np.ndarray, root: int) -> np.ndarray:
    inside = np.zeros(len(parents), dtype=bool)
    inside[root] = True
    for j in range(root + 1, len(parents)):
        if parents[j] >= 0 and inside[parents[j]]:
            inside[j] = True
    return np.nonzero(inside)[0]
