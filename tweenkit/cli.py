"""The ``tweenkit`` command line: a thin Typer layer over the library.

Exit codes (decided here, in :func:`run`): 0 success, 1 bad input file (or a failed
file in a batch), 2 bad usage, 130 interrupted. Data goes to stdout, status and errors
to stderr; an error is one line, ``error: FILE: message``, with a traceback only under
``--verbose``. The same flag means the same thing in every command: ``-o/--output``,
``-f/--force``, ``--json`` (the report on stdout), ``--report FILE`` (the report as a file).
"""
from __future__ import annotations

import contextlib
import functools
import inspect
import json
import os
import sys
import threading
from pathlib import Path
from typing import Annotated, Callable, Optional

import typer
from rich.console import Console
from rich.table import Table

from tweenkit.errors import TweenkitError, UsageError, require_extra
from tweenkit.version import __version__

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


def say(message: str) -> None:
    """A status line on stderr (not under --quiet)."""
    if not State.quiet:
        err_console().print(message, markup=False, soft_wrap=True)


def run(action: Callable[[], None]) -> None:
    """Run a command body; map library errors to one line and the documented exit code. Libraries'
    warnings (numpy's on a malformed file, ...) are shown only with --verbose."""
    import warnings

    try:
        with warnings.catch_warnings():
            if not State.verbose:
                warnings.simplefilter("ignore")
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
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only errors.")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="More detail; tracebacks on errors.")] = False,
    no_color: Annotated[bool, typer.Option("--no-color", help="No colours (NO_COLOR is honoured too).")] = False,
) -> None:
    State.quiet, State.verbose, State.color = quiet, verbose, not no_color


# --- options shared between commands -------------------------------------------------------

Inputs = Annotated[list[Path], typer.Argument(help="Input clips (.bvh, .usd/.usda/.usdc/.usdz, .gltf/.glb), folders (searched recursively) or quoted glob patterns.", show_default=False)]
Output = Annotated[Path, typer.Option("--output", "-o", help="Output file, its extension picks the format; with several inputs, a folder that mirrors the input tree.")]
Force = Annotated[bool, typer.Option("--force", "-f", help="Overwrite existing outputs.")]
JsonOut = Annotated[bool, typer.Option("--json", help="Print the report as JSON on stdout.")]
ReportFile = Annotated[Optional[Path], typer.Option("--report", help="Write the JSON report here.")]
MapChoice = Annotated[Optional[str], typer.Option("--map", help="Retarget map name, TOML path, or 'auto' (found from the skeleton's shape). Default: detected from the joint names, else from the shape.")]
Checkpoint = Annotated[Optional[Path], typer.Option("--checkpoint", help="TWTR model: a checkpoint folder or a .onnx file (default: the packaged model).")]
Runtime = Annotated[str, typer.Option("--runtime", help="What runs TWTR: onnx (ONNX Runtime) or torch (needs tweenkit[train]).")]
Data = Annotated[Path, typer.Option("--data", help="Folder or zip of BVH clips (LaFAN1 layout, or any with --split).")]
Split = Annotated[Optional[Path], typer.Option("--split", help="Split JSON (not needed for LaFAN1's own layout).")]
Workers = Annotated[int, typer.Option("--workers", help="Processes for loading and retargeting.")]

_FORMAT_OPTIONS = {  # name -> (annotation, default, read or write)
    "skeleton": (Annotated[Optional[str], typer.Option("--skeleton", help="USD: the Skeleton prim path to read (default: the first with an animation).")], None, "read"),
    "world": (Annotated[bool, typer.Option("--world", help="USD: read the Skeleton in world space, its prims' placement baked in (default: skeleton space); written back, the placement is taken out again.")], False, "read"),
    "animation": (Annotated[Optional[str], typer.Option("--animation", help="glTF: the animation to read, by name or index (default: all).")], None, "read"),
    "first": (Annotated[bool, typer.Option("--first", help="glTF: read only the first animation.")], False, "read"),
    "skin": (Annotated[Optional[int], typer.Option("--skin", help="glTF: the skin (index) whose joints are animated (default: 0).")], None, "read"),
    "new_animation": (Annotated[Optional[str], typer.Option("--new-animation", help="USD out: author a new SkelAnimation NAME instead of replacing the source's.")], None, "write"),
    "as_layer": (Annotated[bool, typer.Option("--as-layer", help="USD out: write an override layer that sublayers the input instead of a whole stage.")], False, "write"),
    "keep_original": (Annotated[bool, typer.Option("--keep-original", help="glTF out: keep the source animation and add the result as NAME-tweened.")], False, "write"),
}


_BATCH_OPTIONS = {  # name -> (annotation, default)
    "to": (Annotated[Optional[str], typer.Option("--to", help="Batch: output format (bvh, usda, usdc, usdz, gltf, glb; default: each input's own).")], None),
    "jobs": (Annotated[Optional[int], typer.Option("--jobs", "-j", help="Batch: worker processes (default: the CPU count).")], None),
    "scheduler": (Annotated[Optional[str], typer.Option("--scheduler", help="Batch on a Dask cluster: a scheduler's address (tcp://host:8786) or local:N (N worker processes for this command); needs tweenkit[dask].")], None),
    "summary": (Annotated[Optional[Path], typer.Option("--summary", help="Write one JSON record per file (input, output, status, error, report, seconds).")], None),
    "junit": (Annotated[Optional[Path], typer.Option("--junit", help="Write JUnit XML, one test case per file (for GitLab, Jenkins, GitHub Actions).")], None),
    "shard": (Annotated[Optional[str], typer.Option("--shard", help="Only shard I/N of the inputs (the same files on every machine), for a CI matrix.")], None),
    "skip_existing": (Annotated[bool, typer.Option("--skip-existing", help="Batch: skip outputs up to date with their input and options.")], False),
}



def _with_options(table: dict[str, tuple], pack: Callable[[dict], dict]) -> Callable[[Callable], Callable]:
    """A decorator giving a command the keyword options of ``table`` (name -> (annotation, default, ...));
    the values given are handed to ``pack``, and the command receives what it returns instead."""

    def decorate(command: Callable) -> Callable:
        @functools.wraps(command)
        def wrapper(**kwargs):
            chosen = {name: kwargs.pop(name) for name in table}
            return command(**kwargs, **pack(chosen))

        packed = pack({name: spec[1] for name, spec in table.items()})  # the names the command takes instead
        own = [p for p in inspect.signature(command, eval_str=True).parameters.values() if p.name not in packed]
        added = [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=spec[1], annotation=spec[0]) for n, spec in table.items()]
        wrapper.__signature__ = inspect.Signature(own + added)
        return wrapper

    return decorate


def _pack_formats(chosen: dict) -> dict:
    from tweenkit.formats.options import ReadOptions, WriteOptions

    side = {k: _FORMAT_OPTIONS[k][2] for k in chosen}
    return {"read_options": ReadOptions(**{k: v for k, v in chosen.items() if side[k] == "read"}),
            "write_options": WriteOptions(**{k: v for k, v in chosen.items() if side[k] == "write"})}


# The formats' options (--skeleton ... --keep-original), received as ``read_options`` / ``write_options``;
# the batch options (--to ... --skip-existing), received as one dict, ``batch``.
format_options = _with_options(_FORMAT_OPTIONS, _pack_formats)
batch_options = _with_options(_BATCH_OPTIONS, lambda chosen: {"batch": chosen})


def _single_file(inputs: list[Path], output: Path | None, batch: dict) -> bool:
    """One input file to one output file, with no batch option: the plain path (no pool, the full report)."""
    from tweenkit.batch import is_pattern

    plain = len(inputs) == 1 and not inputs[0].is_dir() and not is_pattern(inputs[0])
    return plain and (output is None or not output.is_dir()) and not any(batch.values())


def run_batch(task: str, inputs: list[Path], output: Path | None, batch: dict, options: dict, gates: list[str] = (),
              json_out: bool = False) -> None:
    """Many files: the pool, progress on stderr, a summary line, --summary/--junit, exit 1 when any failed."""
    from tweenkit import batch as b

    if task == "check" and (batch.get("to") or batch.get("skip_existing")):
        raise UsageError("check writes nothing: --to and --skip-existing do not apply")
    if batch.get("scheduler") and batch.get("jobs"):
        raise UsageError("--jobs is for worker processes on this machine; with --scheduler the cluster's workers do the files")
    parsed_gates = [b.Gate.parse(g) for g in gates]
    found = b.shard(b.find_inputs(inputs), batch.get("shard"))
    if task == "check":
        jobs, out_dir = b.plan(task, found, None), None
    elif len(found) == 1 and output is not None and not output.is_dir() and not str(output).endswith(os.sep) and not inputs[0].is_dir():
        jobs = [b.Job(0, found[0][0], output, str(found[0][1]))]  # one file, a file name given: that is the output
        out_dir = output.parent
    else:
        jobs = b.plan(task, found, output, batch.get("to"))
        out_dir = output
    tty = sys.stderr.isatty() and not State.quiet
    with _progress() as update:
        def progress(record, done: int, total: int) -> None:
            if record.status == "failed":
                err_console().print(f"error: {record.error}", markup=False, soft_wrap=True)
            elif not tty:
                say(f"{'ok' if record.status == 'completed' else record.status}: {record.input}" + (f" -> {record.output}" if record.output else ""))
            if tty:
                update("files", done, total)

        with _cluster(batch.get("scheduler")) as client:
            result = b.run(task, jobs, options=options, gates=parsed_gates, workers=batch.get("jobs"),
                           skip_existing=bool(batch.get("skip_existing")), out_dir=out_dir, progress=progress, client=client)
    if batch.get("summary"):
        result.write_summary(batch["summary"])
    if batch.get("junit"):
        result.write_junit(batch["junit"])
    if json_out:
        print(json.dumps(result.to_json(), indent=2))
    say(result.summary_line())
    if result.failed:
        raise typer.Exit(1)


@contextlib.contextmanager
def _cluster(scheduler: str | None):
    """The Dask client of ``--scheduler`` (None without it)."""
    if not scheduler:
        yield None
        return
    from tweenkit.cluster import connect

    with connect(scheduler) as client:
        yield client


# --- commands ------------------------------------------------------------------------------


@app.command()
@format_options
@batch_options
def complete(
    inputs: Inputs,
    output: Output,
    method: Annotated[Optional[str], typer.Option("--method", "-m", help="zerovel, lerp, slerp, cubic, twtr, or auto: whichever of twtr (where a retarget map fits), cubic and slerp fills the clip's own held-out keys best (said on stderr). Default: slerp.")] = None,
    keys: Annotated[Optional[str], typer.Option("--keys", help="Key frame indices, e.g. 0,15,30 (USD/glTF: every sample is a key unless this says otherwise).")] = None,
    every: Annotated[Optional[int], typer.Option("--every", help="Every Nth frame is a key, plus the last.")] = None,
    context: Annotated[Optional[int], typer.Option("--context", help="Benchmark style: K context keys ...")] = None,
    gap: Annotated[Optional[int], typer.Option("--gap", help="... then G unknown frames and one target key, repeated.")] = None,
    fps: Annotated[Optional[float], typer.Option("--fps", help="Resample: output at F frames per second over the key range; with no key option every input frame is a key (USD default: the stage's rate; glTF: 30).")] = None,
    smooth: Annotated[int, typer.Option("--smooth", help="Moving-average window (frames) applied to generated frames; keys stay exact.")] = 0,
    foot_lock: Annotated[bool, typer.Option("--foot-lock", help="Hold feet that rest on the ground in place between keys (leg IK on the retarget map's legs); keys stay exact.")] = False,
    map_choice: MapChoice = None,
    report: ReportFile = None,
    report_html: Annotated[Optional[Path], typer.Option("--report-html", help="Also write a page of pictures: stills of ground truth / keys / output across the longest gap, error and foot-contact plots.")] = None,
    stats: Annotated[Optional[Path], typer.Option("--stats", help="JSON with position mean/std for L2P (default: the clip's own).")] = None,
    checkpoint: Checkpoint = None,
    runtime: Runtime = "onnx",
    fail_on: Annotated[Optional[list[str]], typer.Option("--fail-on", help="A quality gate, e.g. 'foot_sliding>2.0' (any report figure; repeatable): a file whose report breaks it fails.")] = None,
    force: Force = False,
    json_out: JsonOut = False,
    read_options=None,
    write_options=None,
    batch=None,
) -> None:
    """Complete clips from their key frames and write them with a metrics report.

    Example: tweenkit complete walk.bvh -o walk_done.bvh --method slerp --every 10 --report r.json

    Batch: tweenkit complete mocap/ -o done/ --every 10 --jobs 4 --summary s.json --junit j.xml --fail-on 'foot_sliding>2'
    """

    def body() -> None:
        from tweenkit.keys import KeySpec, parse_keys
        from tweenkit.pipeline import complete as do_complete

        spec = KeySpec(parse_keys(keys) if keys is not None else None, every, context, gap)
        options = dict(keys=spec, method=method, map_choice=map_choice, fps=fps, smooth=smooth, foot_lock=foot_lock, stats_path=stats,
                       checkpoint=checkpoint, runtime=runtime, force=force, read_options=read_options, write_options=write_options)
        if not _single_file(inputs, output, batch) or fail_on:
            if report_html:
                raise UsageError("--report-html takes one input file (a batch writes --summary and --junit)")
            return run_batch("complete", inputs, output, batch, options, fail_on or [])
        result = do_complete(inputs[0], output, report_path=report, report_html_path=report_html, **options)
        _print_report(result.report, json_out)
        for note in (n for c in result.completions for n in c.notes):
            say(f"note: {inputs[0]}: {note}")
        if State.verbose:
            for rt in (c.report["retarget"] for c in result.completions if "retarget" in c.report):
                say(f"retarget map: {rt['map']} ({rt['found']})")
        _done_line(inputs[0], output)

    run(body)


@app.command()
@format_options
@batch_options
def convert(
    inputs: Inputs,
    output: Output,
    force: Force = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print what was converted as JSON on stdout.")] = False,
    read_options=None,
    write_options=None,
    batch=None,
) -> None:
    """Convert between BVH, USD and glTF, frame for frame (no in-betweening).

    Example: tweenkit convert walk.bvh -o walk.usdz    (batch: tweenkit convert mocap/ -o glb/ --to glb)
    """

    def body() -> None:
        from tweenkit.pipeline import convert as do_convert

        options = dict(force=force, read_options=read_options, write_options=write_options)
        if not _single_file(inputs, output, batch):
            return run_batch("convert", inputs, output, batch, options)
        result = do_convert(inputs[0], output, **options)
        if json_out:
            print(json.dumps(result.report, indent=2))
        _done_line(inputs[0], output)

    run(body)


def _size(path: Path) -> str:
    n = path.stat().st_size
    return f"{n / 1e6:.2f} MB" if n >= 1e5 else f"{n / 1e3:.1f} kB"


def _done_line(input: Path, output: Path) -> None:
    say(f"{input} ({_size(input)}) -> {output} ({_size(output)})")


def _print_report(rep: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(rep, indent=2))
        return
    if State.quiet:
        return
    source = rep.get("source", {})
    if "skeleton" in source and len(source.get("skeletons", [])) > 1:
        say(f"skeleton {source['skeleton']} ({source['skeleton_choice']}; the stage has {len(source['skeletons'])})")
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
@batch_options
def check(
    inputs: Inputs,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON on stdout.")] = False,
    batch=None,
) -> None:
    """Report what is wrong with files (unreadable, non-finite values, jumps, uneven sampling), writing nothing.

    Example: tweenkit check assets/ --junit preflight.xml
    """

    run(lambda: run_batch("check", inputs, None, batch, {}, json_out=json_out))


@app.command()
def benchmark(
    data: Data,
    split: Split = None,
    methods: Annotated[str, typer.Option("--methods", help="Comma-separated methods, any that complete accepts.")] = "zerovel,slerp",
    lengths: Annotated[str, typer.Option("--lengths", help="Transition lengths.")] = "5,15,30,45",
    checkpoint: Checkpoint = None,
    runtime: Runtime = "onnx",
    report: ReportFile = None,
    json_out: JsonOut = False,
    workers: Workers = 2,
) -> None:
    """The LaFAN1 benchmark (the paper's Table 1): L2Q, L2P and NPSS per method and transition length.

    Example: tweenkit benchmark --data bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json --report bench.json
    """

    def body() -> None:
        from tweenkit.atomic import write_json
        from tweenkit.keys import parse_keys
        from tweenkit.tasks.benchmark import run_benchmark

        with _progress() as update:
            result = run_benchmark(data, split, [m.strip() for m in methods.split(",") if m.strip()], parse_keys(lengths),
                                   checkpoint=checkpoint, runtime=runtime, progress=update, workers=workers)
        if report:
            write_json(result.to_json(), report)
        if json_out:
            print(json.dumps(result.to_json(), indent=2))
        else:
            _print_table(result)

    run(body)


def _print_table(result) -> None:
    """The benchmark table: drawn on a terminal, as a whole Markdown table otherwise (CI logs, files)."""
    title = f"LaFAN1 benchmark on {Path(result.dataset).name} ({result.windows['test']} test windows)"
    header = ["method"] + [f"{metric} {n}" for metric in ("L2Q", "L2P", "NPSS") for n in result.lengths]
    rows = [[m] + [fmt.format(by_len[n][metric]) for metric, fmt in (("l2q", "{:.3f}"), ("l2p", "{:.3f}"), ("npss", "{:.4f}"))
                   for n in result.lengths] for m, by_len in result.table.items()]
    if not sys.stdout.isatty():
        print(f"{title}\n")
        for line in [header, ["---"] * len(header)] + rows:
            print("| " + " | ".join(line) + " |")
        return
    table = Table(title=title)
    for i, col in enumerate(header):
        table.add_column(col, justify="left" if i == 0 else "right")
    for row in rows:
        table.add_row(*row)
    out_console().print(table)


class _progress:
    """Rich progress bars on a terminal (done/total, items per second, time left), one plain line
    per stage otherwise."""

    def __enter__(self):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.tty = sys.stderr.isatty() and not State.quiet
        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[rate]}"), TimeRemainingColumn())
        self.bar = Progress(*columns, console=err_console(), transient=True) if self.tty else None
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


@app.command()
@batch_options
def retarget(
    inputs: Annotated[list[Path], typer.Argument(help="Clips, folders or glob patterns; or one folder/zip of clips with --layout lafan1.", show_default=False)],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="Output clip (its extension picks the format), or a folder (several inputs, --layout lafan1).")] = None,
    suggest_map: Annotated[bool, typer.Option("--suggest-map", help="Print a retarget map for the input's skeleton, found from its shape, as TOML on stdout (to review, edit and pass back with --map).")] = False,
    map_choice: MapChoice = None,
    layout: Annotated[Optional[str], typer.Option("--layout", help="'lafan1': write a whole dataset as {action}_{subject}.bvh.")] = None,
    split: Annotated[Optional[Path], typer.Option("--split", help="Split JSON for --layout lafan1 (train -> subject1-4, test -> subject5).")] = None,
    force: Force = False,
    workers: Annotated[int, typer.Option("--workers", help="Processes for a dataset.")] = 2,
    batch=None,
) -> None:
    """Retarget clips (or a dataset) onto the 22-joint LaFAN1 skeleton.

    Example: tweenkit retarget mixamo_walk.bvh -o walk_lafan1.bvh    (a map to edit: tweenkit retarget rig.glb --suggest-map > my_rig.toml)
    """

    def body() -> None:
        if suggest_map:
            from tweenkit.pipeline import suggest_map as suggest

            if len(inputs) != 1 or output is not None:
                raise UsageError("--suggest-map takes one input and prints the map (no -o)")
            print(suggest(inputs[0]), end="")
            return
        if output is None:
            raise UsageError("say where to write: -o/--output")
        if layout is None:
            from tweenkit.pipeline import retarget_file

            if not _single_file(inputs, output, batch):
                return run_batch("retarget", inputs, output, batch, dict(map_choice=map_choice, force=force))
            rep = retarget_file(inputs[0], output, map_choice=map_choice, force=force).report
            say(f"{inputs[0]} ({rep['map']} map, {rep['found']}) -> {output} (LaFAN1, {rep['frames']} frames)")
            return
        from tweenkit.tasks.lafan1_layout import export_lafan1_layout

        if layout != "lafan1":
            raise UsageError(f"unknown layout {layout!r} (only 'lafan1')")
        if len(inputs) != 1:
            raise UsageError("--layout lafan1 takes one dataset (a folder or zip of clips)")
        with _progress() as update:
            summary = export_lafan1_layout(inputs[0], output, split, map_choice, workers, force, update)
        say(f"{summary['written']} clips written to {output}, {summary['failed']} failed")
        if summary["failed"]:
            raise typer.Exit(1)

    run(body)


@app.command()
def train(
    data: Data,
    output: Annotated[Path, typer.Option("--output", "-o", help="Checkpoint folder; an existing one is resumed.")],
    split: Split = None,
    config: Annotated[Optional[Path], typer.Option("--config", help="TOML with \\[train], \\[model], \\[mix] and \\[augment] settings.")] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", help="Override the number of training steps.")] = None,
    init: Annotated[Optional[Path], typer.Option("--init", help="Start a new run from this checkpoint's weights (fine-tuning); ignored when resuming.")] = None,
    workers: Workers = 2,
) -> None:
    """Train TWTR (resumable; CUDA when present; DDP under torchrun).

    Example: tweenkit train --data bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json -o runs/twtr
    """

    def body() -> None:
        require_extra("torch", "train", "tweenkit train")
        from tweenkit.tasks.train import TrainConfig, train as do_train

        cfg = TrainConfig.from_file(config)
        if steps is not None:
            cfg.steps = steps
        with _progress() as update:
            last = do_train(data, split, output, cfg, lambda s, n, rec: update("training", s, n), workers=workers, init=init)
        shown = ", ".join(f"{k} {v:.4g}" for k, v in last.items() if isinstance(v, float))
        say(f"{output}: step {last.get('step')}: {shown}")

    run(body)


@app.command()
def calibrate(
    data: Data,
    output: Annotated[Path, typer.Option("--checkpoint", "-c", help="The checkpoint folder to calibrate (its config.json is rewritten).")],
    split: Split = None,
    windows: Annotated[int, typer.Option("--windows", help="Validation windows per gap length.")] = 256,
    posture: Annotated[bool, typer.Option("--posture", help="Give every window another posture first (the checkpoint's training settings).")] = False,
    unfamiliar: Annotated[float, typer.Option("--unfamiliar", min=0.0, max=1.0, help="With --posture: this share of the windows also gets another window's upper body and a speed swinging along it (motion unlike the training actions).")] = 0.0,
    workers: Workers = 2,
) -> None:
    """Fit how much of TWTR's correction to keep per gap length, on the validation split.

    Example: tweenkit calibrate --data bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json -c runs/twtr
    """

    def body() -> None:
        require_extra("torch", "train", "tweenkit calibrate")
        from tweenkit.model.checkpoint import load
        from tweenkit.tasks.calibrate import calibrate as do_calibrate, describe, window_parts
        from tweenkit.tasks.datasets import open_dataset
        from tweenkit.tasks.lafan1_cache import load_split

        _, info = load(output)  # a bad checkpoint (or options it cannot take) is said before the split is read
        window_parts(info, output, windows, posture, unfamiliar)
        ds = open_dataset(data, split)
        if "val" not in ds.splits:
            raise UsageError("the split has no val clips to calibrate on", split or data)
        val = load_split(ds, "val", workers)
        with _progress() as update:
            table = do_calibrate(output, val, windows, progress=lambda i, n: update("calibrating", i, n), posture=posture,
                                 unfamiliar_share=unfamiliar)
        say(f"{output}: correction weights by gap: {describe(table)}")

    run(body)


@app.command("export-onnx")
def export_onnx(
    checkpoint: Annotated[Path, typer.Argument(help="A checkpoint folder (model.safetensors + config.json).", show_default=False)],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="The ONNX file (default: model.onnx in the checkpoint's folder).")] = None,
    force: Force = False,
) -> None:
    """Export a TWTR checkpoint as one ONNX file (dynamic batch and window length; config, calibration and version in its metadata), the model completing runs by default.

    Example: tweenkit export-onnx runs/twtr -o twtr.onnx   then   tweenkit complete walk.bvh -o done.bvh --method twtr --checkpoint twtr.onnx
    """

    def body() -> None:
        require_extra("torch", "train", "tweenkit export-onnx")
        require_extra("onnxscript", "train", "tweenkit export-onnx")
        from tweenkit.model.checkpoint import onnx_path
        from tweenkit.model.export import export_checkpoint

        target = output or onnx_path(checkpoint)
        if target.exists() and not force and output is not None:
            raise UsageError("output exists (use --force to overwrite)", target)
        written = export_checkpoint(checkpoint, target)
        say(f"{written}: {written.stat().st_size / 1e6:.1f} MB")

    run(body)


@app.command()
def view(
    clips: Annotated[list[Path], typer.Argument(help="Clips to play in sync (any format tweenkit reads).", show_default=False)],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="Write one self-contained HTML page (works offline) instead of serving it.")] = None,
    gt: Annotated[Optional[Path], typer.Option("--gt", help="A ground-truth clip: per-frame error curves against it.")] = None,
    methods: Annotated[str, typer.Option("--methods", help="With one clip and a key option: the methods to show beside ground truth and keys.")] = "slerp,twtr",
    smooth: Annotated[int, typer.Option("--smooth", help="Also show the last method smoothed with this window.")] = 0,
    keys: Annotated[Optional[str], typer.Option("--keys", help="Key frame indices, e.g. 0,15,30.")] = None,
    every: Annotated[Optional[int], typer.Option("--every", help="Every Nth frame is a key, plus the last.")] = None,
    checkpoint: Checkpoint = None,
    runtime: Runtime = "onnx",
    host: Annotated[str, typer.Option("--host", help="Without -o: address to serve the page on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="Without -o: port (0: a free one).")] = 0,
    no_browser: Annotated[bool, typer.Option("--no-browser", help="Without -o: do not open a browser.")] = False,
    force: Force = False,
) -> None:
    """Play clips side by side or overlaid in a browser page (three.js): timeline, key markers, error curves.

    Example: tweenkit view walk.bvh --every 10 --methods slerp,twtr --smooth 5 -o walk.html
    """

    def body() -> None:
        from tweenkit import viewer
        from tweenkit.atomic import write_text
        from tweenkit.keys import KeySpec, parse_keys

        spec = KeySpec(keys=parse_keys(keys) if keys else None, every=every)
        if spec.is_empty():
            shown = viewer.load_clips(clips, gt)
        elif len(clips) != 1 or gt is not None:
            raise UsageError("--keys/--every make the variants of one clip: give one clip and no --gt")
        else:
            from tweenkit import formats

            shown = viewer.variants(formats.load(clips[0]), spec, [m for m in methods.split(",") if m], smooth, checkpoint, runtime)
        html = viewer.view_page(shown, title=f"tweenkit view: {', '.join(c.name for c in clips)}")
        if output is not None:
            if output.exists() and not force:
                raise UsageError("output exists (use --force to overwrite)", output)
            write_text(html, output)
            print(f"{output} ({len(html) / 1e6:.1f} MB, {len(shown)} clips)", file=sys.stderr)
            return
        server = viewer.serve_page(html, host, port)
        url = f"http://{host}:{server.server_address[1]}/"
        print(f"tweenkit view: {url} (Ctrl-C stops)", file=sys.stderr, flush=True)
        if not no_browser:
            import webbrowser

            webbrowser.open(url)
        try:
            threading.Event().wait()
        finally:
            server.shutdown()

    run(body)


@app.command()
def serve(
    host: Annotated[str, typer.Option("--host", help="Address to bind (default: this machine only).")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="Port to listen on.")] = 8000,
    root: Annotated[Optional[Path], typer.Option("--root", help="A folder whose files requests may name by path (besides uploads).")] = None,
    max_upload_mb: Annotated[float, typer.Option("--max-upload-mb", help="Largest upload accepted (a larger one gets 413).")] = 64.0,
    workers: Annotated[Optional[int], typer.Option("--workers", help="Requests worked on at once (default: the CPU count).")] = None,
    queue_depth: Annotated[int, typer.Option("--queue-depth", help="Requests that may wait for a worker; past them, 503 with Retry-After.")] = 8,
    checkpoint: Checkpoint = None,
    runtime: Runtime = "onnx",
) -> None:
    """Serve the motion generator (the page at /: edit keys and key poses, generate, compare, undo, download) and the HTTP API (POST /api/complete; OpenAPI page at /docs).

    Example: tweenkit serve --port 8000   then open http://127.0.0.1:8000/ , or   curl -F file=@walk.bvh -F every=10 -o done.bvh http://127.0.0.1:8000/api/complete
    """

    def body() -> None:
        from tweenkit.server import serve as run_server

        if root is not None and not root.is_dir():
            raise UsageError("not a folder", root)
        print(f"tweenkit {__version__}: the motion generator on http://{host}:{port}/ (API page: http://{host}:{port}/docs; Ctrl-C stops)", file=sys.stderr)
        run_server(host, port, root=root, max_upload_mb=max_upload_mb, checkpoint=checkpoint, runtime=runtime,
                   workers=workers, queue_depth=queue_depth)

    run(body)


# Old spellings still accepted: (command, old flag) -> new flag. A value after benchmark's old
# `--json FILE` is a file name, which is what `--report` now takes.
DEPRECATED = {("train", "--out"): "--output", ("benchmark", "--json"): "--report"}


def _modernise(argv: list[str]) -> list[str]:
    """Rewrite deprecated flags in ``argv`` (with a note on stderr)."""
    command = next((a for a in argv if a in {c.name or c.callback.__name__ for c in app.registered_commands}), None)
    out = list(argv)
    for i, a in enumerate(argv):
        new = DEPRECATED.get((command, a))
        if new is None or (a == "--json" and (i + 1 >= len(argv) or argv[i + 1].startswith("-"))):
            continue
        out[i] = new
        print(f"note: {command} {a} is now {new}", file=sys.stderr)
    return out


def _return_freed_memory() -> None:
    """glibc raises its mmap threshold each time a big array is freed, until arrays of up to 32 MB
    come from a heap that seldom shrinks; a fixed threshold gives freed temporaries back to the
    system (a long clip's TWTR run peaked 8 % lower, about 20 % slower). Elsewhere than glibc: nothing."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallopt(-3, 4 << 20)  # M_MMAP_THRESHOLD: arrays from 4 MB up are mapped and unmapped whole
        libc.mallopt(-1, 4 << 20)  # M_TRIM_THRESHOLD: the heap's free top goes back past 4 MB
    except (OSError, AttributeError):
        pass


def main() -> None:
    """Console-script entry point: usage errors are one line too (``error: No such option: --x``), exit 2."""
    _return_freed_memory()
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
