"""The ``tweenkit`` command line: a thin Typer layer over the library.

Exit codes (decided here, in :func:`run`): 0 success, 1 bad input file (or a failed
file in a batch), 2 bad usage, 130 interrupted. Data goes to stdout, status and errors
to stderr; an error is one line, ``error: FILE: message``, with a traceback only under
``--verbose``.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Callable, Optional

import typer
from rich.console import Console
from rich.table import Table

from tweenkit.errors import TweenkitError

EXIT_HELP = "Exit codes: 0 success, 1 bad input file, 2 bad usage, 130 interrupted."

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help=f"Fill in the missing frames of skeletal animation.\n\n{EXIT_HELP}",
)


class State:
    quiet = False
    verbose = False
    color = True


def err_console() -> Console:
    return Console(stderr=True, no_color=not State.color or "NO_COLOR" in os.environ, highlight=False)


def out_console() -> Console:
    return Console(no_color=not State.color or "NO_COLOR" in os.environ, highlight=False)


def run(action: Callable[[], None]) -> None:
    """Run a command body; map library errors to one line and the documented exit code."""
    try:
        action()
    except TweenkitError as e:
        if State.verbose:
            import traceback

            traceback.print_exc()
        err_console().print(f"error: {e}", markup=False, soft_wrap=True)
        raise typer.Exit(e.exit_code) from None
    except KeyboardInterrupt:
        err_console().print("interrupted", markup=False)
        raise typer.Exit(130) from None


@app.callback()
def main_options(
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print only errors."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="More detail; tracebacks on errors."),
    no_color: bool = typer.Option(False, "--no-color", help="No colours (NO_COLOR is honoured too)."),
) -> None:
    State.quiet, State.verbose, State.color = quiet, verbose, not no_color


def _size(path: Path) -> str:
    n = path.stat().st_size
    return f"{n / 1e6:.2f} MB" if n >= 1e5 else f"{n / 1e3:.1f} kB"


@app.command()
def complete(
    input: Path = typer.Argument(..., help="Input clip (.bvh)."),
    output: Path = typer.Option(..., "--output", "-o", help="Output file; its extension picks the format."),
    method: str = typer.Option("slerp", "--method", "-m", help="zerovel, lerp, slerp or twtr."),
    keys: Optional[str] = typer.Option(None, "--keys", help="Key frame indices, e.g. 0,15,30."),
    every: Optional[int] = typer.Option(None, "--every", help="Every Nth frame is a key, plus the last."),
    context: Optional[int] = typer.Option(None, "--context", help="Benchmark style: K context keys ..."),
    gap: Optional[int] = typer.Option(None, "--gap", help="... then G unknown frames and one target key, repeated."),
    fps: Optional[float] = typer.Option(None, "--fps", help="Resample: output at F frames per second over the key range; with no key option every input frame is a key."),
    smooth: int = typer.Option(0, "--smooth", help="Moving-average window (frames) applied to generated frames; keys stay exact."),
    report: Optional[Path] = typer.Option(None, "--report", help="Write the JSON report here."),
    stats: Optional[Path] = typer.Option(None, "--stats", help="JSON with position mean/std for L2P (default: the clip's own)."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", help="TWTR weights (default: the packaged model)."),
    force: bool = typer.Option(False, "--force", "-f", help="Overwrite an existing output."),
    json_out: bool = typer.Option(False, "--json", help="Print the report as JSON on stdout."),
) -> None:
    """Complete a clip from its key frames and write it with a metrics report.

    Example: tweenkit complete walk.bvh -o walk_done.bvh --method slerp --every 10 --report r.json
    """

    def body() -> None:
        from tweenkit.keys import KeySpec, parse_keys
        from tweenkit.pipeline import complete as do_complete

        spec = KeySpec(parse_keys(keys) if keys is not None else None, every, context, gap)
        result = do_complete(input, output, spec, method, fps, smooth, report, stats, checkpoint, force)
        _print_report(result.report, json_out)
        if not State.quiet:
            err_console().print(f"{input} ({_size(input)}) -> {output} ({_size(output)})", markup=False)

    run(body)


def _print_report(rep: dict, as_json: bool) -> None:
    if as_json:
        import json

        print(json.dumps(rep, indent=2))
        return
    if State.quiet:
        return
    table = Table(title=f"{rep['method']}: {rep['frames_generated']} of {rep['frames']} frames generated")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for k in ("l2q", "l2p", "npss"):
        if k in rep:
            table.add_row(k, f"{rep[k]:.4f}")
    for k, v in rep["checks"].items():
        table.add_row(k, f"{v:.4g}")
    table.add_row("seconds", f"{rep['seconds']:.3f}")
    err_console().print(table)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    sys.exit(main())
