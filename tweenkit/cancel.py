"""Stopping work nobody waits for: a cancellation flag the long steps look at between stages.

A caller that may give up (the server, when a client goes away) runs the work inside
:func:`watching` with a ``threading.Event``; the pipeline and TWTR call :func:`check` between
stages and between chunks of windows, and :class:`Cancelled` unwinds the work from there.
Outputs are written through temporary files, so a cancelled run leaves nothing behind.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

from tweenkit.errors import TweenkitError

_FLAG: ContextVar[threading.Event | None] = ContextVar("tweenkit_cancel", default=None)


class Cancelled(TweenkitError):
    """The work was called off (exit 130, as an interrupt)."""

    exit_code = 130


@contextmanager
def watching(flag: threading.Event) -> Iterator[None]:
    """Work in this block stops at its next :func:`check` once ``flag`` is set."""
    token = _FLAG.set(flag)
    try:
        yield
    finally:
        _FLAG.reset(token)


def check() -> None:
    """Raise :class:`Cancelled` if the work this thread does has been called off."""
    flag = _FLAG.get()
    if flag is not None and flag.is_set():
        raise Cancelled("called off: nobody waits for the result any more")
