"""What a long piece of work is doing now, for whoever shows it (the CLI's progress bars on a terminal).

The pipeline and TWTR call :func:`reached` as they go (reading, retargeting, windows done of the
total, writing); a caller that shows progress runs the work inside :func:`shown` with its
``update(stage, done, total)``. Without one, :func:`reached` does nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

_SHOW: ContextVar[Callable[[str, int, int], None] | None] = ContextVar("tweenkit_stages", default=None)


@contextmanager
def shown(update: Callable[[str, int, int], None]) -> Iterator[None]:
    """Work in this block reports its stages to ``update``."""
    token = _SHOW.set(update)
    try:
        yield
    finally:
        _SHOW.reset(token)


def reached(stage: str, done: int = 1, total: int = 1) -> None:
    """``done`` of ``total`` steps of ``stage`` are done (1 of 1: the stage is over)."""
    update = _SHOW.get()
    if update is not None:
        update(stage, done, total)
