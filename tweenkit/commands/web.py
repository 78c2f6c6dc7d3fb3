"""Commands that open pages: view (the three.js viewer) and serve (the motion generator and the HTTP API)."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Annotated, Optional

import typer

from tweenkit.commands import params as p
from tweenkit.console import say
from tweenkit.errors import UsageError, about
from tweenkit.version import __version__
from tweenkit.web import MAX_UPLOAD_MB


def view(
    clips: Annotated[
        list[Path],
        typer.Argument(metavar="CLIP...", help="Clips to play in sync (any format tweenkit reads).", show_default=False),
    ],
    output: Annotated[
        Optional[Path],
        typer.Option(
            "--output", "-o", metavar="FILE", help="Write one self-contained HTML page (works offline) instead of serving it."
        ),
    ] = None,
    gt: Annotated[
        Optional[Path], typer.Option("--gt", metavar="CLIP", help="A ground-truth clip: per-frame error curves against it.")
    ] = None,
    methods: Annotated[
        str,
        typer.Option(
            "--methods", metavar="LIST", help="With one clip and a key option: the methods to show beside ground truth and keys."
        ),
    ] = "slerp,cubic,twtr",
    smooth: Annotated[
        int, typer.Option("--smooth", metavar="FRAMES", help="Also show the last method smoothed with this window.")
    ] = 0,
    keys: Annotated[Optional[str], typer.Option("--keys", metavar="LIST", help="Key frame indices, e.g. 0,15,30.")] = None,
    every: p.Every = None,
    checkpoint: p.Checkpoint = None,
    runtime: p.Runtime = "onnx",
    host: Annotated[str, typer.Option("--host", metavar="HOST", help="Without -o: address to serve the page on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", metavar="PORT", help="Without -o: port (0: a free one).")] = 0,
    no_browser: Annotated[bool, typer.Option("--no-browser", help="Without -o: do not open a browser.")] = False,
    force: p.Force = False,
) -> None:
    """Play clips side by side or overlaid in a browser page (three.js): timeline, key markers, error curves.

    Example: tweenkit view walk.bvh --every 10 --methods slerp,cubic,twtr --smooth 5 -o walk.html
    """
    from tweenkit.atomic import write_text
    from tweenkit.core.keys import KeySpec, parse_keys
    from tweenkit.web import viewer

    spec = KeySpec(keys=parse_keys(keys) if keys else None, every=every)
    notes: list[str] = []
    if spec.is_empty():
        shown = viewer.load_clips(clips, gt)
    elif len(clips) != 1 or gt is not None:
        raise UsageError("--keys/--every make the variants of one clip: give one clip and no --gt")
    else:
        from tweenkit import formats

        chosen = [m for m in methods.split(",") if m]
        with about(clips[0]):
            shown = viewer.variants(formats.load(clips[0]), spec, chosen, smooth, checkpoint, runtime, notes)
        for note in notes:
            say(f"note: {clips[0]}: {note}")
    html = viewer.view_page(shown, title=f"tweenkit view: {', '.join(c.name for c in clips)}", notes=notes)
    if output is not None:
        if output.exists() and not force:
            raise UsageError("output exists (use --force to overwrite)", output)
        write_text(html, output)
        say(f"{output} ({len(html) / 1e6:.1f} MB, {len(shown)} clips)")
        return
    server = viewer.serve_page(html, host, port)
    url = f"http://{host}:{server.server_address[1]}/"
    say(f"tweenkit view: {url} (Ctrl-C stops)")
    if not no_browser:
        import webbrowser

        webbrowser.open(url)
    try:
        threading.Event().wait()
    finally:
        server.shutdown()


def serve(
    host: Annotated[
        str, typer.Option("--host", metavar="HOST", help="Address to bind (default: this machine only).")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", metavar="PORT", help="Port to listen on.")] = 8000,
    root: Annotated[
        Optional[Path],
        typer.Option("--root", metavar="FOLDER", help="A folder whose files requests may name by path (besides uploads)."),
    ] = None,
    max_upload_mb: Annotated[
        float, typer.Option("--max-upload-mb", metavar="MB", help="Largest upload accepted (a larger one gets 413).")
    ] = MAX_UPLOAD_MB,
    workers: Annotated[
        Optional[int], typer.Option("--workers", metavar="N", help="Requests worked on at once (default: the CPU count).")
    ] = None,
    queue_depth: Annotated[
        int,
        typer.Option("--queue-depth", metavar="N", help="Requests that may wait for a worker; past them, 503 with Retry-After."),
    ] = 8,
    checkpoint: p.Checkpoint = None,
    runtime: p.Runtime = "onnx",
) -> None:
    """Serve the motion generator (the page at /: edit keys and key poses, generate, compare, undo, download) and the HTTP API (POST /api/complete; OpenAPI page at /docs).

    Example: tweenkit serve --port 8000   then open http://127.0.0.1:8000/ , or   curl -F file=@walk.bvh -F every=10 -o done.bvh http://127.0.0.1:8000/api/complete
    """
    from tweenkit.web.server import serve as run_server

    if root is not None and not root.is_dir():
        raise UsageError("not a folder", root)
    say(
        f"tweenkit {__version__}: the motion generator on http://{host}:{port}/ (API page: http://{host}:{port}/docs; Ctrl-C stops)"
    )
    run_server(
        host,
        port,
        root=root,
        max_upload_mb=max_upload_mb,
        checkpoint=checkpoint,
        runtime=runtime,
        workers=workers,
        queue_depth=queue_depth,
    )
