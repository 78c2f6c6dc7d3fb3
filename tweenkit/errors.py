"""Typed exceptions; the CLI maps each to one line on stderr and an exit code."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class TweenkitError(Exception):
    """Base class. ``exit_code`` is what the CLI returns for it."""

    exit_code = 1

    def __init__(self, message: str, path: str | Path | None = None):
        super().__init__(message)
        self.message = message
        self.path = str(path) if path is not None else None

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class FormatError(TweenkitError):
    """An input file is missing, unreadable or malformed (exit 1)."""

    exit_code = 1


class RetargetError(TweenkitError):
    """No retarget map fits a skeleton, or a map file is invalid (exit 1)."""

    exit_code = 1


class CheckpointError(TweenkitError):
    """A model checkpoint is corrupt or does not match the model (exit 1)."""

    exit_code = 1


class UsageError(TweenkitError):
    """Options that do not make sense together or for this input (exit 2)."""

    exit_code = 2


class MissingExtraError(UsageError):
    """A command needs an optional dependency that is not installed (exit 2)."""


class InputWarning(UserWarning):
    """Input read leniently: what the reader assumed (``warnings.warn`` it; :func:`tweenkit.formats.load`
    gathers these into the document's ``info["warnings"]``, and the CLI prints them)."""


def require_extra(module: str, extra: str, what: str) -> None:
    """Raise :class:`MissingExtraError` naming the extra to install unless ``module`` can be imported."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise MissingExtraError(f"{what} needs {module}, which is not installed: pip install 'tweenkit[{extra}]'")


@contextmanager
def about(path: str | Path) -> Iterator[None]:
    """Errors raised inside without a file name get ``path``'s."""
    try:
        yield
    except TweenkitError as e:
        if e.path is None:
            e.path = str(path)
        raise
