"""Format registry: one module per format, each exporting ``readers`` and ``writers`` dicts.

``read(path)`` and ``write(clip, path)`` dispatch on the file extension. ``write`` is
atomic: it writes a temporary file beside the target and renames it, so a failure never
leaves a half-written output.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable

from tweenkit.clip import Clip
from tweenkit.errors import FormatError, UsageError
from tweenkit.formats import bvh

READERS: dict[str, Callable[[Path], Clip]] = {**bvh.readers}
WRITERS: dict[str, Callable[[Clip, Path], None]] = {**bvh.writers}


def publish(tmp: str | Path, path: Path) -> None:
    """Give a finished temporary file the usual permissions (umask) and move it into place."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, path)


def extension(path: str | Path) -> str:
    return Path(path).suffix.lower().lstrip(".")


def read(path: str | Path) -> Clip:
    """Read any supported file into a :class:`Clip`."""
    path = Path(path)
    ext = extension(path)
    if ext not in READERS:
        raise FormatError(f"unsupported format {ext!r} (supported: {', '.join(sorted(READERS))})", path)
    if not path.exists():
        raise FormatError("no such file", path)
    if path.is_dir():
        raise FormatError("is a folder, not a file", path)
    return READERS[ext](path)


def write(clip: Clip, path: str | Path, force: bool = True) -> None:
    """Write ``clip`` in the format named by ``path``'s extension, atomically."""
    path = Path(path)
    ext = extension(path)
    if ext not in WRITERS:
        raise UsageError(f"cannot write format {ext!r} (supported: {', '.join(sorted(WRITERS))})", path)
    if path.exists() and not force:
        raise UsageError("output exists (use --force to overwrite)", path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        WRITERS[ext](clip, Path(tmp))
        publish(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
