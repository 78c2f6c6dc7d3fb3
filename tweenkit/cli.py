"""The ``tweenkit`` command line: a thin Typer layer over the library (the commands live in
:mod:`tweenkit.commands`, each parsing its options, calling one library function and printing).

Exit codes (decided here, in :func:`run`): 0 success, 1 bad input file (or a failed file in a
batch), 2 bad usage, 130 interrupted. Data goes to stdout, status and errors to stderr
(:mod:`tweenkit.console`); an error is one line, ``error: FILE: message``, with a traceback only
under ``--verbose``. The same flag means the same thing in every command (:mod:`tweenkit.commands.params`).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Annotated

import typer

from tweenkit.commands import files, model, web
from tweenkit.console import State, error
from tweenkit.core import heap
from tweenkit.errors import TweenkitError
from tweenkit.version import __version__

EXIT_HELP = "Exit codes: 0 success, 1 bad input file, 2 bad usage, 130 interrupted."

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help=f"Fill in the missing frames of skeletal animation.\n\n{EXIT_HELP}",
)
map_app = typer.Typer(no_args_is_help=True, help="Retarget maps: suggest one for a rig.")
export_app = typer.Typer(no_args_is_help=True, help="Export a dataset in another layout.")


def run(action: Callable[..., None]) -> Callable[..., None]:
    """A command body whose library errors become one line and the documented exit code. Libraries'
    warnings (numpy's on a malformed file, ...) are shown only with --verbose."""

    @functools.wraps(action)
    def command(*args, **kwargs) -> None:
        import warnings

        try:
            with warnings.catch_warnings():
                if not State.verbose:
                    warnings.simplefilter("ignore")
                action(*args, **kwargs)
        except TweenkitError as e:
            if State.verbose:
                import traceback

                traceback.print_exc()
            error(str(e))
            raise typer.Exit(e.exit_code) from None
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            raise typer.Exit(130) from None

    return command


def _version(shown: bool) -> None:
    if shown:
        print(f"tweenkit {__version__}")
        raise typer.Exit(0)


@app.callback()
def main_options(
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only errors.")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="More detail; tracebacks on errors.")] = False,
    no_color: Annotated[bool, typer.Option("--no-color", help="No colours (NO_COLOR is honoured too).")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    State.quiet, State.verbose, State.color = quiet, verbose, not no_color


for name, body in [
    ("complete", files.complete),
    ("convert", files.convert),
    ("check", files.check),
    ("retarget", files.retarget),
    ("benchmark", model.benchmark),
    ("train", model.train),
    ("average", model.average),
    ("calibrate", model.calibrate),
    ("export-onnx", model.export_onnx),
    ("view", web.view),
    ("serve", web.serve),
]:
    app.command(name)(run(body))
map_app.command("suggest")(run(files.map_suggest))
export_app.command("lafan1")(run(files.export_lafan1))
app.add_typer(map_app, name="map")
app.add_typer(export_app, name="export")

# Old spellings still accepted: (command, old flag) -> new flag. A value after benchmark's old
# `--json FILE` is a file name, which is what `--report` now takes.
DEPRECATED = {("train", "--out"): "--output", ("benchmark", "--json"): "--report"}


def _modernise(argv: list[str]) -> list[str]:
    """Rewrite deprecated flags in ``argv`` (with a note on stderr)."""
    command = next((a for a in argv if a in {c.name for c in app.registered_commands}), None)
    out = list(argv)
    for i, a in enumerate(argv):
        new = DEPRECATED.get((command, a))
        if new is None or (a == "--json" and (i + 1 >= len(argv) or argv[i + 1].startswith("-"))):
            continue
        out[i] = new
        print(f"note: {command} {a} is now {new}", file=sys.stderr)
    return out


def __getattr__(name: str):
    """``click_command``: the click command behind the Typer app, for the docs' generated CLI
    reference (mkdocs-click); built on demand, so the CLI's own start does not pay for it."""
    if name == "click_command":
        return typer.main.get_command(app)
    raise AttributeError(name)


def main() -> None:
    """Console-script entry point: usage errors are one line too (``error: No such option: --x``), exit 2."""
    heap.map_large_arrays()
    try:
        code = app(args=_modernise(sys.argv[1:]), prog_name="tweenkit", standalone_mode=False)
        sys.exit(code if isinstance(code, int) else 0)  # a command's typer.Exit comes back as its code here
    except typer.Exit as e:
        sys.exit(e.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        print("interrupted", file=sys.stderr)
        sys.exit(130)
    except Exception as e:
        if not (hasattr(e, "format_message") and hasattr(e, "exit_code")):  # click's usage errors (Typer's own copy of click)
            raise
        ctx = getattr(e, "ctx", None)
        path = ctx.command_path if ctx is not None else "tweenkit"
        print(f"error: {e.format_message()} (see '{path} --help')", file=sys.stderr)
        sys.exit(e.exit_code)


if __name__ == "__main__":
    sys.exit(main())
