"""A character's skinned meshes and materials, format-neutral: what one format's reader hands
another format's writer so a conversion keeps the whole character, not only its skeleton.

Everything is in the clip's space (tweenkit's Y-up centimetres, the root placement folded in),
bound to the clip's joints: a vertex at ``points`` moves with the joints as linear blend skinning
puts it, ``sum_k weights[v, k] * world(joints[v, k]) * bind[joints[v, k]]^-1 * point``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit.core import quat
from tweenkit.errors import InputWarning

EXTENSIONS = {"image/png": ".png", "image/jpeg": ".jpg", "image/webp": ".webp"}


def mime_of(name: str) -> str:
    """An image file's MIME type from its name (PNG where the name does not say)."""
    suffix = Path(name).suffix.lower()
    return "image/jpeg" if suffix == ".jpeg" else next((m for m, e in EXTENSIONS.items() if e == suffix), "image/png")


@dataclass
class Texture:
    """An image file's bytes, with its MIME type and a file name to store it under."""

    name: str
    data: bytes
    mime: str

    @property
    def extension(self) -> str:
        return EXTENSIONS.get(self.mime, ".png")


@dataclass
class Material:
    """A metallic-roughness material (glTF's PBR; USD's UsdPreviewSurface holds the same)."""

    name: str
    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    metallic: float = 1.0
    roughness: float = 1.0
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    alpha_mode: str = "OPAQUE"  # OPAQUE, MASK or BLEND
    alpha_cutoff: float = 0.5
    # slot -> texture: base_color (RGBA), metallic_roughness (G roughness, B metallic), normal, emissive
    textures: dict[str, Texture] = field(default_factory=dict)


@dataclass
class SkinnedMesh:
    """Triangles bound to a skeleton. ``uvs`` follow glTF's convention (v down from the image's top).
    A mesh with no joints (K = 0) is static: placed in the clip's space and bound to nothing."""

    name: str
    points: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3) int
    joints: np.ndarray  # (V, K) int, clip joint indices
    weights: np.ndarray  # (V, K) float, each row summing to 1
    normals: np.ndarray | None = None  # (V, 3)
    uvs: np.ndarray | None = None  # (V, 2)
    material: int | None = None  # index into Character.materials

    @property
    def static(self) -> bool:
        return self.joints.shape[1] == 0

    def problem(self, joints: int) -> str | None:
        """Why the mesh cannot be carried (values that are not finite, indices out of range), or None."""
        arrays = [self.points, self.weights] + [a for a in (self.normals, self.uvs) if a is not None]
        if not all(np.all(np.isfinite(a)) for a in arrays):
            return "values that are not finite"
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.points)):
            return "triangle indices past its vertices"
        if self.joints.size and (self.joints.min() < 0 or self.joints.max() >= joints):
            return "joint indices past the skeleton"
        return None


@dataclass
class Character:
    """The meshes bound to a clip's skeleton, the bind pose they were bound in (a world matrix per
    joint, (J, 4, 4)), the materials, and what could not be carried (said as warnings)."""

    meshes: list[SkinnedMesh]
    bind: np.ndarray
    materials: list[Material] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)

    def skinned(self, world: np.ndarray) -> list[np.ndarray]:
        """Each mesh's points posed by the joints' world matrices ``world`` (J, 4, 4): linear blend skinning."""
        skin = world @ np.linalg.inv(self.bind)
        out = []
        for mesh in self.meshes:
            if mesh.static:
                out.append(mesh.points.copy())
                continue
            homo = np.concatenate([mesh.points, np.ones((len(mesh.points), 1))], axis=1)
            moved = np.einsum("vkij,vj->vki", skin[mesh.joints], homo)[..., :3]
            out.append(np.einsum("vk,vki->vi", mesh.weights, moved))
        return out


def rigid(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(J, 4, 4) column-vector matrices of joint rotations (J, 4) and positions (J, 3)."""
    out = np.tile(np.eye(4), (len(rotations), 1, 1))
    out[:, :3, :3], out[:, :3, 3] = quat.to_matrix(rotations), positions
    return out


def placed(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(V, 3) points moved by a 4x4 column-vector matrix."""
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def placed_normals(normals: np.ndarray, linear: np.ndarray) -> np.ndarray:
    """(V, 3) normals of a surface moved by the 3x3 ``linear`` (its inverse transpose), unit length."""
    out = normals @ np.linalg.inv(linear)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


def flip_v(uvs: np.ndarray) -> np.ndarray:
    """UVs between glTF's convention (v down from the image's top) and USD's and FBX's (v up)."""
    return np.stack([uvs[:, 0], 1.0 - uvs[:, 1]], axis=1)


def normalised(weights: np.ndarray) -> np.ndarray:
    """(V, K) skin weights scaled to sum to 1 (a vertex with none: all on its first joint)."""
    total = weights.sum(axis=1, keepdims=True)
    return np.where(total > 0, weights / np.where(total > 0, total, 1.0), np.eye(1, weights.shape[1]))


def fan_triangles(counts: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Polygons (``counts`` corners each, their vertex indices in order in ``corners``) as (F, 3)
    triangles, a fan from each polygon's first corner."""
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    per = np.maximum(counts - 2, 0)
    polygon = np.repeat(np.arange(len(counts)), per)
    k = np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per, per) + 1
    first = starts[polygon]
    return np.asarray(corners, dtype=np.int64)[np.stack([first, first + k, first + k + 1], axis=1)].reshape(-1, 3)


def carried(doc: Any, final: Path) -> Character | None:
    """The document's character for a writer of another format to carry into ``final``, with what
    cannot be carried said as warnings; a mesh that cannot be read is said too, and the skeleton and
    its animation are written without it."""
    if doc.character is None:
        return None
    try:
        character = doc.character()
    except Exception as e:  # a malformed mesh or material: the animation still converts
        warnings.warn(
            f"not carried into {final.name}: the meshes ({type(e).__name__}: {str(e)[:160]})", InputWarning, stacklevel=2
        )
        return None
    for what in character.dropped if character else []:
        warnings.warn(f"not carried into {final.name}: {what}", InputWarning, stacklevel=2)
    return character
