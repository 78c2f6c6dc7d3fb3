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

from tweenkit.errors import TweenkitError, UsageError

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


# Options of the file formats, shared by `complete` and `convert`.
SkeletonOpt = typer.Option(None, "--skeleton", help="USD: the Skeleton prim path to read (default: the first with an animation).")
AnimationOpt = typer.Option(None, "--animation", help="glTF: the animation to read, by name or index (default: all).")
FirstOpt = typer.Option(False, "--first", help="glTF: read only the first animation.")
SkinOpt = typer.Option(None, "--skin", help="glTF: the skin (index) whose joints are animated (default: 0).")
NewAnimationOpt = typer.Option(None, "--new-animation", help="USD out: author a new SkelAnimation NAME instead of replacing the source's.")
AsLayerOpt = typer.Option(False, "--as-layer", help="USD out: write an override layer that sublayers the input instead of a whole stage.")
KeepOriginalOpt = typer.Option(False, "--keep-original", help="glTF out: keep the source animation and add the result as NAME-tweened.")


def _format_options(skeleton, animation, first, skin, new_animation, as_layer, keep_original) -> tuple[dict, dict]:
    read = {"skeleton": skeleton, "animation": animation, "first": first, "skin": skin}
    write = {"new_animation": new_animation, "as_layer": as_layer, "keep_original": keep_original}
    return read, write


@app.command()
def complete(
    input: Path = typer.Argument(..., help="Input clip (.bvh, .usd/.usda/.usdc/.usdz, .gltf/.glb)."),
    output: Path = typer.Option(..., "--output", "-o", help="Output file; its extension picks the format."),
    method: str = typer.Option("slerp", "--method", "-m", help="zerovel, lerp, slerp or twtr."),
    keys: Optional[str] = typer.Option(None, "--keys", help="Key frame indices, e.g. 0,15,30 (USD/glTF: every sample is a key unless this says otherwise)."),
    every: Optional[int] = typer.Option(None, "--every", help="Every Nth frame is a key, plus the last."),
    context: Optional[int] = typer.Option(None, "--context", help="Benchmark style: K context keys ..."),
    gap: Optional[int] = typer.Option(None, "--gap", help="... then G unknown frames and one target key, repeated."),
    fps: Optional[float] = typer.Option(None, "--fps", help="Resample: output at F frames per second over the key range; with no key option every input frame is a key (USD default: the stage's rate; glTF: 30)."),
    smooth: int = typer.Option(0, "--smooth", help="Moving-average window (frames) applied to generated frames; keys stay exact."),
    report: Optional[Path] = typer.Option(None, "--report", help="Write the JSON report here."),
    stats: Optional[Path] = typer.Option(None, "--stats", help="JSON with position mean/std for L2P (default: the clip's own)."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", help="TWTR weights (default: the packaged model)."),
    force: bool = typer.Option(False, "--force", "-f", help="Overwrite an existing output."),
    json_out: bool = typer.Option(False, "--json", help="Print the report as JSON on stdout."),
    skeleton: Optional[str] = SkeletonOpt,
    animation: Optional[str] = AnimationOpt,
    first: bool = FirstOpt,
    skin: Optional[int] = SkinOpt,
    new_animation: Optional[str] = NewAnimationOpt,
    as_layer: bool = AsLayerOpt,
    keep_original: bool = KeepOriginalOpt,
) -> None:
    """Complete a clip from its key frames and write it with a metrics report.

    Example: tweenkit complete walk.bvh -o walk_done.bvh --method slerp --every 10 --report r.json
    """

    def body() -> None:
        from tweenkit.keys import KeySpec, parse_keys
        from tweenkit.pipeline import complete as do_complete

        spec = KeySpec(parse_keys(keys) if keys is not None else None, every, context, gap)
        read, write = _format_options(skeleton, animation, first, skin, new_animation, as_layer, keep_original)
        result = do_complete(input, output, spec, method, fps, smooth, report, stats, checkpoint, force, read, write)
        _print_report(result.report, json_out)
        _done_line(input, output)

    run(body)


@app.command()
def convert(
    input: Path = typer.Argument(..., help="Input file (.bvh, .usd/.usda/.usdc/.usdz, .gltf/.glb)."),
    output: Path = typer.Option(..., "--output", "-o", help="Output file; its extension picks the format."),
    force: bool = typer.Option(False, "--force", "-f", help="Overwrite an existing output."),
    json_out: bool = typer.Option(False, "--json", help="Print what was converted as JSON on stdout."),
    skeleton: Optional[str] = SkeletonOpt,
    animation: Optional[str] = AnimationOpt,
    first: bool = FirstOpt,
    skin: Optional[int] = SkinOpt,
    new_animation: Optional[str] = NewAnimationOpt,
    as_layer: bool = AsLayerOpt,
    keep_original: bool = KeepOriginalOpt,
) -> None:
    """Convert between BVH, USD and glTF, frame for frame (no in-betweening).

    Example: tweenkit convert walk.bvh -o walk.usdz
    """

    def body() -> None:
        from tweenkit.pipeline import convert as do_convert

        read, write = _format_options(skeleton, animation, first, skin, new_animation, as_layer, keep_original)
        result = do_convert(input, output, force, read, write)
        if json_out:
            import json

            print(json.dumps(result.report, indent=2))
        _done_line(input, output)

    run(body)


def _done_line(input: Path, output: Path) -> None:
    if not State.quiet:
        err_console().print(f"{input} ({_size(input)}) -> {output} ({_size(output)})", markup=False, soft_wrap=True)


def _print_report(rep: dict, as_json: bool) -> None:
    if as_json:
        import json

        print(json.dumps(rep, indent=2))
        return
    if State.quiet:
        return
    source = rep.get("source", {})
    if "skeleton" in source and len(source.get("skeletons", [])) > 1:
        err_console().print(f"skeleton {source['skeleton']} ({source['skeleton_choice']}; the stage has {len(source['skeletons'])})", markup=False)
    for clip in rep.get("clips", [rep]):
        name = f"{clip['name']}: " if clip.get("name") and "clips" in rep else ""
        table = Table(title=f"{name}{clip['method']}: {clip['frames_generated']} of {clip['frames']} frames generated")
        table.add_column("metric")
        table.add_column("value", justify="right")
        for k in ("l2q", "l2p", "npss"):
            if k in clip:
                table.add_row(k, f"{clip[k]:.4f}")
        for k, v in clip["checks"].items():
            table.add_row(k, f"{v:.4g}")
        table.add_row("seconds", f"{clip['seconds']:.3f}")
        err_console().print(table)


@app.command()
def benchmark(
    data: Path = typer.Option(..., "--data", help="Folder or zip of BVH clips (LaFAN1 layout, or any with --split)."),
    split: Optional[Path] = typer.Option(None, "--split", help="Split JSON (not needed for LaFAN1's own layout)."),
    methods: str = typer.Option("zerovel,slerp", "--methods", help="Comma-separated methods, any that complete accepts."),
    lengths: str = typer.Option("5,15,30,45", "--lengths", help="Transition lengths."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", help="TWTR weights (default: the packaged model)."),
    json_path: Optional[Path] = typer.Option(None, "--json", help="Write every number here."),
    workers: int = typer.Option(2, "--workers", help="Processes for loading and retargeting."),
) -> None:
    """The LaFAN1 benchmark (the paper's Table 1): L2Q, L2P and NPSS per method and transition length.

    Example: tweenkit benchmark --data bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json --json bench.json
    """

    def body() -> None:
        from tweenkit.benchmark import run_benchmark
        from tweenkit.keys import parse_keys
        from tweenkit.pipeline import write_json

        with _progress() as update:
            result = run_benchmark(data, split, [m.strip() for m in methods.split(",") if m.strip()], parse_keys(lengths), checkpoint, update, workers)
        if json_path:
            write_json(result.to_json(), json_path)
        _print_table(result)

    run(body)


def _print_table(result) -> None:
    table = Table(title=f"LaFAN1 benchmark on {Path(result.dataset).name} ({result.windows['test']} test windows)")
    table.add_column("Length")
    for metric in ("L2Q", "L2P", "NPSS"):
        for n in result.lengths:
            table.add_column(f"{metric} {n}", justify="right")
    for m, by_len in result.table.items():
        row = [m]
        for metric, fmt in (("l2q", "{:.2f}"), ("l2p", "{:.2f}"), ("npss", "{:.4f}")):
            row += [fmt.format(by_len[n][metric]) for n in result.lengths]
        table.add_row(*row)
    out_console().print(table)


class _progress:
    """Rich progress bars on a terminal, one plain line per stage otherwise."""

    def __enter__(self):
        from rich.progress import Progress

        self.tty = sys.stderr.isatty() and not State.quiet
        self.bar = Progress(console=err_console(), transient=True) if self.tty else None
        self.tasks: dict[str, int] = {}
        if self.bar:
            self.bar.start()
        return self.update

    def update(self, stage: str, done: int, total: int) -> None:
        if self.bar:
            if stage not in self.tasks:
                self.tasks[stage] = self.bar.add_task(stage, total=total)
            self.bar.update(self.tasks[stage], completed=done)
        elif done == total and not State.quiet:
            err_console().print(f"{stage}: {total} done", markup=False)

    def __exit__(self, *exc) -> None:
        if self.bar:
            self.bar.stop()


@app.command()
def retarget(
    input: Path = typer.Argument(..., help="A clip, or a folder/zip of clips with --layout lafan1."),
    output: Path = typer.Option(..., "--output", "-o", help="Output BVH (or folder with --layout lafan1)."),
    map_choice: Optional[str] = typer.Option(None, "--map", help="Retarget map name or TOML path (default: detected)."),
    layout: Optional[str] = typer.Option(None, "--layout", help="'lafan1': write a whole dataset as {action}_{subject}.bvh."),
    split: Optional[Path] = typer.Option(None, "--split", help="Split JSON for --layout lafan1 (train -> subject1-4, test -> subject5)."),
    force: bool = typer.Option(False, "--force", "-f", help="Overwrite existing outputs."),
    workers: int = typer.Option(2, "--workers", help="Processes for a dataset."),
) -> None:
    """Retarget a clip (or a dataset) onto the 22-joint LaFAN1 skeleton.

    Example: tweenkit retarget mixamo_walk.bvh -o walk_lafan1.bvh
    """

    def body() -> None:
        from tweenkit import formats
        from tweenkit.retarget import retargeter_for

        if layout is None:
            if output.exists() and not force:
                raise UsageError("output exists (use --force to overwrite)", output)
            clip = formats.read(input)
            rt = retargeter_for(clip, map_choice, input)
            formats.write(rt.to_lafan1(clip), output)
            if not State.quiet:
                err_console().print(f"{input} ({rt.map.name} map) -> {output} (LaFAN1, {clip.num_frames} frames)", markup=False)
            return
        from tweenkit.export import export_lafan1_layout

        if layout != "lafan1":
            raise UsageError(f"unknown layout {layout!r} (only 'lafan1')")
        with _progress() as update:
            summary = export_lafan1_layout(input, output, split, map_choice, workers, force, update)
        if not State.quiet:
            err_console().print(f"{summary['written']} clips written to {output}, {summary['failed']} failed", markup=False)
        if summary["failed"]:
            raise typer.Exit(1)

    run(body)


@app.command()
def train(
    data: Path = typer.Option(..., "--data", help="Folder or zip of BVH clips (retargeted to LaFAN1 with the maps)."),
    split: Optional[Path] = typer.Option(None, "--split", help="Split JSON (not needed for LaFAN1's own layout)."),
    out: Path = typer.Option(..., "--out", help="Checkpoint folder; an existing one is resumed."),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML with [train], [model], [mix] settings."),
    steps: Optional[int] = typer.Option(None, "--steps", help="Override the number of training steps."),
    workers: int = typer.Option(2, "--workers", help="Processes for loading and retargeting."),
) -> None:
    """Train TWTR (resumable; CUDA when present; DDP under torchrun).

    Example: tweenkit train --data bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json --out runs/twtr
    """

    def body() -> None:
        from tweenkit.model.train import TrainConfig, train as do_train

        cfg = TrainConfig.from_file(config)
        if steps is not None:
            cfg.steps = steps
        with _progress() as update:
            last = do_train(data, split, out, cfg, lambda s, n, rec: update("training", s, n))
        if not State.quiet:
            shown = ", ".join(f"{k} {v:.4g}" for k, v in last.items() if isinstance(v, float))
            err_console().print(f"{out}: step {last.get('step')}: {shown}", markup=False)

    run(body)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    sys.exit(main())
