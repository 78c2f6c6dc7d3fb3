"""What the command line prints: status lines and errors on stderr (:func:`say`, :func:`error`), data
on stdout, progress bars on a terminal. ``State`` holds the global ``--quiet``, ``--verbose`` and
``--no-color`` flags, so the CLI and the batch runner it calls print the same way."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

from rich.console import Console


class State:
    quiet = False
    verbose = False
    color = True


def err_console() -> Console:
    return Console(stderr=True, no_color=not State.color or "NO_COLOR" in os.environ, highlight=False)


def out_console() -> Console:
    return Console(no_color=not State.color or "NO_COLOR" in os.environ, highlight=False)


def say(message: str) -> None:
    """A status line on stderr (not under --quiet)."""
    if not State.quiet:
        err_console().print(message, markup=False, soft_wrap=True)


def error(message: str) -> None:
    """An error line on stderr (under --quiet too)."""
    err_console().print(f"error: {message}", markup=False, soft_wrap=True)


def warning(message: str) -> None:
    """A warning line on stderr (under --quiet too): the input was read, leniently."""
    err_console().print(f"warning: {message}", markup=False, soft_wrap=True)


def on_terminal() -> bool:
    """Whether stderr is a terminal that shows progress bars (and not under --quiet)."""
    return sys.stderr.isatty() and not State.quiet


class progress:
    """Rich progress bars on a terminal (done/total, items per second, time left), one plain line
    per stage otherwise. ``with progress() as update: update(stage, done, total)``."""

    def __enter__(self) -> Callable[[str, int, int], None]:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        columns = (
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
            TimeRemainingColumn(),
        )
        self.bar = Progress(*columns, console=err_console(), transient=True) if on_terminal() else None
        self.tasks: dict[str, int] = {}
        if self.bar:
            self.bar.start()
        return self.update

    def update(self, stage: str, done: int, total: int) -> None:
        if self.bar:
            if stage not in self.tasks:
                self.tasks[stage] = self.bar.add_task(stage, total=total, rate="")
            task = self.tasks[stage]
            self.bar.update(task, completed=done)
            speed = next(t.speed for t in self.bar.tasks if t.id == task)
            self.bar.update(task, rate=f"{speed:.1f}/s" if speed else "")
        elif done == total:
            say(f"{stage}: {total} done")

    def __exit__(self, *exc) -> None:
        if self.bar:
            self.bar.stop()
