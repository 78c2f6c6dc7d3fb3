"""Format registry: one module per format, each exporting ``readers`` and ``writers`` dicts.

``load(path)`` reads a :class:`Document` (the clips in a file, plus what its writer needs to
write the file back); ``save(doc, path)`` writes one in the format named by ``path``'s
extension. A writer given a document read from its own format rewrites that file with the
new animation; given another format's, it builds a file from scratch. ``save`` is atomic: it
writes a temporary file beside the target and renames it, so a failure never leaves a
half-written output. ``read``/``write`` are the one-clip shorthands.
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit.atomic import atomic_path, together
from tweenkit.core.clip import Clip
from tweenkit.errors import FormatError, InputWarning, TweenkitError, UsageError, about
from tweenkit.formats import bvh, fbx, gltf, usd
from tweenkit.formats.character import carried
from tweenkit.formats.document import Document
from tweenkit.formats.options import ReadOptions, WriteOptions

Reader = Callable[..., Document]
Writer = Callable[..., None]
READERS: dict[str, Reader] = {**bvh.readers, **usd.readers, **gltf.readers, **fbx.readers}
WRITERS: dict[str, Writer] = {**bvh.writers, **usd.writers, **gltf.writers, **fbx.writers}
# Options a format understands, for reading and for writing; any other given option is a usage error.
READ_OPTIONS = {
    **{e: usd.READ_OPTIONS for e in usd.readers},
    **{e: gltf.READ_OPTIONS for e in gltf.readers},
    **{e: fbx.READ_OPTIONS for e in fbx.readers},
}
WRITE_OPTIONS = {**{e: usd.WRITE_OPTIONS for e in usd.writers}, **{e: gltf.WRITE_OPTIONS for e in gltf.writers}}


def extension(path: str | Path) -> str:
    return Path(path).suffix.lower().lstrip(".")


def companions(path: str | Path) -> list[Path]:
    """The files a writer may put beside ``path`` (a .gltf's .bin), which an overwrite check and a
    clean-up after a killed writer must see too."""
    path = Path(path)
    return gltf.companions(path) if extension(path) in gltf.writers else []


def evenly_spaced(path: str | Path) -> bool:
    """Whether the format of ``path`` stores evenly spaced frames only (BVH), so keys between grid
    frames cannot be frames of their own."""
    return extension(path) in bvh.writers and bvh.EVEN_FRAMES


def skinned_mesh(doc: Document) -> tuple[bytes, list[int]] | None:
    """The bytes of a GLB a viewer can draw ``doc``'s skinned mesh from, and the node of each clip
    joint: a glTF's own file, or for USD and FBX their character written as a GLB; None where the
    document has no mesh to offer."""
    if doc.format == "gltf":
        return gltf.skinned_mesh(doc)
    if doc.character is None:
        return None
    with warnings.catch_warnings():  # what the mesh lacks is said when the file is converted, not here
        warnings.simplefilter("ignore", InputWarning)
        character = carried(doc, Path("view.glb"))
    if character is None or not character.meshes:
        return None
    clip = doc.clips[0].frames(slice(0, 1))
    with tempfile.TemporaryDirectory() as folder:
        glb = Path(folder) / "character.glb"
        gltf.write_character_glb(clip, character, glb)
        return glb.read_bytes(), list(range(clip.skeleton.num_joints))


def _check_options(table: dict[str, set[str]], ext: str, options: ReadOptions | WriteOptions, path: Path) -> dict[str, Any]:
    given = options.given()
    unknown = sorted(set(given) - table.get(ext, set()))
    if unknown:
        flags = ", ".join("--" + k.replace("_", "-") for k in unknown)
        raise UsageError(f"{flags} does not apply to .{ext} files", path)
    return given


def load(path: str | Path, options: ReadOptions | None = None, **choices: Any) -> Document:
    """Read any supported file with the format's reading choices (``ReadOptions``, or as keywords: ``skeleton=`` for USD)."""
    options = options or ReadOptions(**choices)
    path = Path(path)
    ext = extension(path)
    if ext not in READERS:
        raise FormatError(f"unsupported format {ext!r} (supported: {', '.join(sorted(READERS))})", path)
    if not path.exists():
        raise FormatError("no such file", path)
    if path.is_dir():
        raise FormatError("is a folder, not a file", path)
    given = _check_options(READ_OPTIONS, ext, options, path)
    with about(path), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        try:
            doc = READERS[ext](path, **given)
        except TweenkitError:
            raise
        except Exception as e:  # a malformed file the reader's own checks did not foresee: still one clean line
            raise FormatError(f"cannot be read as .{ext} ({_describe(e)})") from e
        for clip in doc.clips:
            _check_finite(clip)
    _gather(doc, caught)
    return doc


def _describe(e: Exception) -> str:
    """An exception in a few words, whatever its message holds (usd-core's may not even decode)."""
    try:
        text = str(e).strip().splitlines()[-1].strip() if str(e).strip() else ""
    except Exception:
        text = ""
    return f"{type(e).__name__}: {text}"[:200] if text else type(e).__name__


MIN_RATE, MAX_RATE = 1 / 3600, 1e5  # a frame an hour to 100,000 fps: past either, the times are no motion's
LARGEST = 1e30  # a length beyond this (cm) overflows the 32-bit floats files store once units are converted


def _check_finite(clip: Clip) -> None:
    """Every number that becomes a pose, a rest pose or a time must be finite (no NaN, no inf), and
    every length small enough for a file's 32-bit floats."""
    where = f" ({clip.meta.name})" if clip.meta.name else ""
    for what, values in (
        ("rotations", clip.rotations),
        ("translations", clip.positions),
        ("rest offsets", clip.skeleton.offsets),
        ("sample times", clip.frame_times),
    ):
        if not np.all(np.isfinite(values)):
            raise FormatError(f"{what}{where} hold values that are not finite numbers (NaN or infinity)")
    for what, values in (("translations", clip.positions), ("rest offsets", clip.skeleton.offsets)):
        if values.size and np.abs(values).max() > LARGEST:
            raise FormatError(f"{what}{where} reach {np.abs(values).max():.3g} cm, beyond what a file's 32-bit floats can hold")
    if not MIN_RATE <= clip.fps <= MAX_RATE:
        raise FormatError(
            f"a rate of {clip.fps:.3g} frames per second{where} is not plausible ({MIN_RATE:.2g} to {MAX_RATE:,.0f})"
        )


def read(path: str | Path, options: ReadOptions | None = None, **choices: Any) -> Clip:
    """Read the (first) clip of any supported file."""
    return load(path, options, **choices).clips[0]


def save(doc: Document, path: str | Path, options: WriteOptions | None = None, *, force: bool = True, **choices: Any) -> None:
    """Write ``doc`` in the format named by ``path``'s extension, atomically (``WriteOptions``, or as keywords)."""
    options = options or WriteOptions(**choices)
    path = Path(path)
    ext = extension(path)
    if ext not in WRITERS:
        raise UsageError(f"cannot write format {ext!r} (supported: {', '.join(sorted(WRITERS))})", path)
    if path.exists() and not force:
        raise UsageError("output exists (use --force to overwrite)", path)
    given = _check_options(WRITE_OPTIONS, ext, options, path)
    with about(path), together(), atomic_path(path, suffix=f".{ext}") as tmp, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        try:
            WRITERS[ext](doc, tmp, final=path, **given)
        except TweenkitError:
            raise
        except Exception as e:  # nothing is published: the temporary file goes
            raise FormatError(f"cannot be written as .{ext} ({_describe(e)})") from e
    _gather(doc, caught)


def _gather(doc: Document, caught: list) -> None:
    """The reader's or writer's InputWarnings into ``doc.info["warnings"]`` (others passed on)."""
    for w in caught:
        if issubclass(w.category, InputWarning):
            doc.info.setdefault("warnings", []).append(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def write(clip: Clip, path: str | Path, *, force: bool = True) -> None:
    """Write one clip (from scratch, or back into its source file's document when it has one)."""
    save(Document(None, "clip", [clip]), path, force=force)
