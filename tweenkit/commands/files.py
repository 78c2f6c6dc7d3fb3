"""Commands on clip files: complete, convert, check, retarget, map suggest, export lafan1."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Optional

import typer

from tweenkit import stages
from tweenkit.commands import params as p
from tweenkit.commands.report_table import print_report
from tweenkit.console import State, on_terminal, progress, say, warning
from tweenkit.errors import UsageError
from tweenkit.formats.options import ReadOptions, WriteOptions


def _batch(to, jobs, scheduler, summary, junit, shard, skip_existing):
    from tweenkit.batch import BatchSettings

    return BatchSettings(to, jobs, scheduler, summary, junit, shard, skip_existing)


def _files(force: bool, read_options: ReadOptions, write_options: WriteOptions) -> dict:
    """The per-file keywords of the pipeline's functions."""
    return {"force": force, "read_options": read_options, "write_options": write_options}


def _size(path: Path) -> str:
    n = path.stat().st_size
    return f"{n / 1e6:.2f} MB" if n >= 1e5 else f"{n / 1e3:.1f} kB"


def _warned(input: Path, report: dict) -> None:
    """The reader's warnings (input read leniently: ``report["source"]["warnings"]``), one line each, under --quiet too."""
    for w in report.get("source", {}).get("warnings", []):
        warning(f"{input}: {w}")


@contextlib.contextmanager
def _shown_stages() -> Iterator[None]:
    """One file's stages as progress bars on a terminal (reading, retargeting, TWTR's windows, writing); nothing otherwise."""
    if not on_terminal():
        yield
        return
    with progress() as update, stages.shown(update):
        yield


def _missing_folder(output: Path) -> Path | None:
    """The output's folder when it does not exist yet: writing creates it, and the done line says so."""
    return None if output.parent.exists() else output.parent


def _done_line(input: Path, output: Path, created: Path | None = None) -> None:
    """``in (size) -> out (size)``, with the files written beside the output (a .gltf's .bin), and a
    note of the folder the output's writing created."""
    if created is not None:
        say(f"note: created the folder {created}")
    from tweenkit import formats

    beside = "".join(f" + {b} ({_size(b)})" for b in formats.companions(output) if b.exists())
    say(f"{input} ({_size(input)}) -> {output} ({_size(output)}){beside}")


def _said(result, json_out: bool, created: Path | None) -> None:
    """What a one-file completion prints: the report, the reader's warnings, the notes, the map (with -v)
    and the done line."""
    print_report(result.to_json(), json_out)
    _warned(result.input, result.to_json())
    for note in (n for c in result.completions for n in c.notes):
        say(f"note: {result.input}: {note}")
    if State.verbose:
        for rt in (c.report.retarget for c in result.completions if c.report.retarget):
            say(f"retarget map: {rt['map']} ({rt['found']})")
    _done_line(result.input, result.output, created)


def complete(
    inputs: p.Inputs,
    output: p.Output,
    method: p.Method = None,
    keys: p.Keys = None,
    every: p.Every = None,
    context: p.Context = None,
    gap: p.Gap = None,
    fps: p.Fps = None,
    smooth: p.Smooth = 0,
    foot_lock: p.FootLock = False,
    map_choice: p.MapChoice = None,
    report: p.ReportFile = None,
    report_html: Annotated[
        Optional[Path],
        typer.Option(
            "--report-html",
            metavar="FILE",
            help="Also write a page of pictures: stills of ground truth / keys / output across the longest gap, error and foot-contact plots.",
        ),
    ] = None,
    stats: Annotated[
        Optional[Path],
        typer.Option("--stats", metavar="FILE", help="JSON with position mean/std for L2P (default: the clip's own)."),
    ] = None,
    checkpoint: p.Checkpoint = None,
    runtime: p.Runtime = "onnx",
    force: p.Force = False,
    json_out: p.JsonOut = False,
    skeleton: p.Skeleton = None,
    world: p.World = False,
    animation: p.Animation = None,
    first: p.First = False,
    skin: p.Skin = None,
    new_animation: p.NewAnimation = None,
    as_layer: p.AsLayer = False,
    keep_original: p.KeepOriginal = False,
    to: p.To = None,
    jobs: p.Jobs = None,
    scheduler: p.Scheduler = None,
    summary: p.Summary = None,
    junit: p.Junit = None,
    shard: p.Shard = None,
    skip_existing: p.SkipExisting = False,
    fail_on: p.FailOn = None,
) -> None:
    """Complete clips from their key frames and write them with a metrics report.

    Example: tweenkit complete walk.bvh -o walk_done.bvh --every 10 --report r.json    (default method: cubic)

    Batch: tweenkit complete mocap/ -o done/ --every 10 --jobs 4 --summary s.json --junit j.xml --fail-on 'foot_sliding>2'
    """
    from tweenkit import batch, pipeline
    from tweenkit.options import CompletionOptions

    fields = dict(fps=fps, smooth=smooth, foot_lock=foot_lock, stats=stats, checkpoint=checkpoint, runtime=runtime)
    completion = CompletionOptions.from_fields(method, keys, every, context, gap, map_choice, **fields)
    files = _files(
        force, ReadOptions(skeleton, world, animation, first, skin), WriteOptions(new_animation, as_layer, keep_original)
    )
    settings = _batch(to, jobs, scheduler, summary, junit, shard, skip_existing)
    if not batch.is_single(inputs, output, settings) or fail_on:
        if report_html:
            raise UsageError("--report-html takes one input file (a batch writes --summary and --junit)")
        return batch.run_files("complete", inputs, output, settings, {"options": completion, **files}, fail_on or [])
    created = _missing_folder(output)
    with _shown_stages():
        done = pipeline.complete(inputs[0], output, completion, report_path=report, report_html_path=report_html, **files)
    _said(done, json_out, created)


def convert(
    inputs: p.Inputs,
    output: p.Output,
    force: p.Force = False,
    json_out: Annotated[bool, typer.Option("--json", help="Print what was converted as JSON on stdout.")] = False,
    skeleton: p.Skeleton = None,
    world: p.World = False,
    animation: p.Animation = None,
    first: p.First = False,
    skin: p.Skin = None,
    new_animation: p.NewAnimation = None,
    as_layer: p.AsLayer = False,
    keep_original: p.KeepOriginal = False,
    to: p.To = None,
    jobs: p.Jobs = None,
    scheduler: p.Scheduler = None,
    summary: p.Summary = None,
    junit: p.Junit = None,
    shard: p.Shard = None,
    skip_existing: p.SkipExisting = False,
) -> None:
    """Convert between BVH, USD, glTF and FBX, frame for frame (no in-betweening).

    Example: tweenkit convert walk.bvh -o walk.usdz    (batch: tweenkit convert mocap/ -o glb/ --to glb)
    """
    from tweenkit import batch, pipeline

    files = _files(
        force, ReadOptions(skeleton, world, animation, first, skin), WriteOptions(new_animation, as_layer, keep_original)
    )
    settings = _batch(to, jobs, scheduler, summary, junit, shard, skip_existing)
    if not batch.is_single(inputs, output, settings):
        return batch.run_files("convert", inputs, output, settings, files)
    created = _missing_folder(output)
    result = pipeline.convert(inputs[0], output, **files)
    if json_out:
        print(json.dumps(result.report, indent=2))
    _warned(inputs[0], result.report)
    _done_line(inputs[0], output, created)


def check(
    inputs: p.Inputs,
    json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON on stdout.")] = False,
    strict: Annotated[bool, typer.Option("--strict", help="Fail a file on warnings too, not only on errors.")] = False,
    skeleton: p.Skeleton = None,
    world: p.World = False,
    animation: p.Animation = None,
    first: p.First = False,
    skin: p.Skin = None,
    jobs: p.Jobs = None,
    scheduler: p.Scheduler = None,
    summary: p.Summary = None,
    junit: p.Junit = None,
    shard: p.Shard = None,
) -> None:
    """Report what is wrong with files, writing nothing. Errors fail a file; warnings are reported and fail it only with --strict.

    Errors: the file cannot be read; non-finite values; sample times that do not increase; the root jumping
    more than 0.5 of the character's size in one frame. Warnings: a joint turning more than 90 degrees in one
    frame; samples whose spacing varies by more than 1%; what the reader read leniently (a BVH with more rows
    than its Frames:). Frame-to-frame checks apply to dense clips (a median step of at most 0.1 s).
    Zero-length bones are a note.

    Example: tweenkit check assets/ --junit preflight.xml
    """
    from tweenkit import batch

    settings = _batch(None, jobs, scheduler, summary, junit, shard, False)
    options = {"read_options": ReadOptions(skeleton, world, animation, first, skin), "strict": strict}
    batch.run_files("check", inputs, None, settings, options, json_out=json_out)


def retarget(
    inputs: Annotated[
        list[Path], typer.Argument(metavar="INPUT...", show_default=False, help="Clips, folders or glob patterns.")
    ],
    output: Annotated[
        Optional[Path],
        typer.Option(
            "--output",
            "-o",
            metavar="PATH",
            help="Output clip (its extension picks the format), or a folder (several inputs). Required.",
        ),
    ] = None,
    map_choice: p.MapChoice = None,
    force: p.Force = False,
    suggest_map: Annotated[bool, typer.Option("--suggest-map", hidden=True)] = False,
    layout: Annotated[Optional[str], typer.Option("--layout", hidden=True)] = None,
    split: Annotated[Optional[Path], typer.Option("--split", hidden=True)] = None,
    workers: Annotated[int, typer.Option("--workers", hidden=True)] = 2,
    skeleton: p.Skeleton = None,
    world: p.World = False,
    animation: p.Animation = None,
    first: p.First = False,
    skin: p.Skin = None,
    to: p.To = None,
    jobs: p.Jobs = None,
    scheduler: p.Scheduler = None,
    summary: p.Summary = None,
    junit: p.Junit = None,
    shard: p.Shard = None,
    skip_existing: p.SkipExisting = False,
) -> None:
    """Retarget clips onto the 22-joint LaFAN1 skeleton.

    Example: tweenkit retarget mixamo_walk.bvh -o walk_lafan1.bvh    (a map to edit: tweenkit map suggest rig.glb > my_rig.toml)
    """
    from tweenkit import batch, pipeline

    if suggest_map:  # the old spellings, kept: tweenkit map suggest, tweenkit export lafan1
        say("note: retarget --suggest-map is now: tweenkit map suggest")
        if len(inputs) != 1 or output is not None:
            raise UsageError("--suggest-map takes one input and prints the map (no -o)")
        return map_suggest(inputs[0], skeleton, world, animation, first, skin)
    if layout is not None:
        say("note: retarget --layout lafan1 is now: tweenkit export lafan1")
        if layout != "lafan1":
            raise UsageError(f"unknown layout {layout!r} (only 'lafan1')")
        if len(inputs) != 1 or output is None:
            raise UsageError("export lafan1 takes one dataset (a folder or zip of clips) and -o FOLDER")
        return export_lafan1(inputs[0], output, split, map_choice, workers, force)
    if output is None:
        raise UsageError("say where to write: -o/--output")
    read_options = ReadOptions(skeleton, world, animation, first, skin)
    settings = _batch(to, jobs, scheduler, summary, junit, shard, skip_existing)
    if not batch.is_single(inputs, output, settings):
        return batch.run_files(
            "retarget", inputs, output, settings, dict(map_choice=map_choice, force=force, read_options=read_options)
        )
    created = _missing_folder(output)
    rep = pipeline.retarget_file(inputs[0], output, map_choice=map_choice, force=force, read_options=read_options).report
    _warned(inputs[0], rep)
    if created is not None:
        say(f"note: created the folder {created}")
    say(f"{inputs[0]} ({rep['map']} map, {rep['found']}) -> {output} (LaFAN1, {rep['frames']} frames)")


def map_suggest(
    input: Annotated[
        Path, typer.Argument(metavar="INPUT", show_default=False, help="A clip of the rig (any format tweenkit reads).")
    ],
    skeleton: p.Skeleton = None,
    world: p.World = False,
    animation: p.Animation = None,
    first: p.First = False,
    skin: p.Skin = None,
) -> None:
    """Print a retarget map for a clip's skeleton, found from its shape, as TOML on stdout (to review, edit and pass back with --map).

    Example: tweenkit map suggest rig.glb > my_rig.toml   then   tweenkit complete rig.glb -o done.glb --map my_rig.toml
    """
    from tweenkit.pipeline import suggest_map

    print(suggest_map(input, read_options=ReadOptions(skeleton, world, animation, first, skin)), end="")


def export_lafan1(
    data: Annotated[Path, typer.Argument(metavar="DATASET", show_default=False, help="A folder or zip of clips.")],
    output: Annotated[Path, typer.Option("--output", "-o", metavar="FOLDER", help="Where to write {action}_{subject}.bvh.")],
    split: Annotated[
        Optional[Path], typer.Option("--split", metavar="FILE", help="Split JSON (train -> subject1-4, test -> subject5).")
    ] = None,
    map_choice: p.MapChoice = None,
    workers: Annotated[int, typer.Option("--workers", metavar="N", help="Processes for the dataset.")] = 2,
    force: p.Force = False,
) -> None:
    """Write a whole dataset retargeted onto LaFAN1, in LaFAN1's own layout ({action}_{subject}.bvh).

    Example: tweenkit export lafan1 bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json -o lafan1_layout/
    """
    from tweenkit.tasks.lafan1_layout import export_lafan1_layout

    with progress() as update:
        summary = export_lafan1_layout(data, output, split, map_choice, workers, force, update)
    say(f"{summary['written']} clips written to {output}, {summary['failed']} failed")
    if summary["failed"]:
        raise typer.Exit(1)
