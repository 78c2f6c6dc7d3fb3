"""All-or-nothing file writes: every file tweenkit writes goes through :func:`atomic_path`.

A temporary file is made beside the target (same folder, so the rename cannot cross file
systems); the caller writes it; only when that succeeds is it given the usual permissions
(umask) and renamed over the target. On any failure the temporary file is removed and the
target is untouched.

Inside :func:`together`, temporary files are published only when the outermost ``together``
block succeeds, all of them at once: an output, its sidecar ``.bin`` and its report appear
together or not at all.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any

from tweenkit.errors import UsageError


def publish(tmp: str | Path, path: str | Path) -> None:
    """Give a finished temporary file the usual permissions (umask) and move it into place."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, path)


_PENDING: ContextVar[list[tuple[Path, Path]] | None] = ContextVar("pending_publications", default=None)


@contextmanager
def together() -> Iterator[None]:
    """Hold back every file :func:`atomic_path` finishes in this block; publish them all when it succeeds."""
    if _PENDING.get() is not None:  # an outer block publishes
        yield
        return
    pending: list[tuple[Path, Path]] = []
    token = _PENDING.set(pending)
    try:
        yield
    except BaseException:
        for tmp, _ in pending:
            tmp.unlink(missing_ok=True)
        raise
    finally:
        _PENDING.reset(token)
    for tmp, path in pending:
        publish(tmp, path)


@contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yields a temporary path beside ``path`` (ending in ``suffix``); publishes it when the block
    succeeds (inside :func:`together`: when that does)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=path.parent)
    except OSError as e:
        raise UsageError(f"cannot write here ({e.strerror or e})", path) from None
    os.close(fd)
    try:
        yield Path(tmp)
        pending = _PENDING.get()
        if pending is None:
            publish(tmp, path)
        else:
            pending.append((Path(tmp), path))
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes(data: bytes, path: str | Path) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(text: str, path: str | Path) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json(data: Any, path: str | Path) -> None:
    write_text(json.dumps(data, indent=2), path)
