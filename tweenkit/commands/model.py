"""Commands on the model and the benchmark: benchmark, train, average, calibrate, export-onnx."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from tweenkit.commands import params as p
from tweenkit.commands.report_table import print_benchmark
from tweenkit.console import progress, say
from tweenkit.errors import UsageError, require_extra


def benchmark(
    data: p.Data,
    split: p.Split = None,
    methods: Annotated[
        str, typer.Option("--methods", metavar="LIST", help="Comma-separated methods, any that complete accepts.")
    ] = "zerovel,slerp",
    lengths: Annotated[str, typer.Option("--lengths", metavar="LIST", help="Transition lengths.")] = "5,15,30,45",
    checkpoint: p.Checkpoint = None,
    runtime: p.Runtime = "onnx",
    report: p.ReportFile = None,
    json_out: p.JsonOut = False,
    workers: p.Workers = 2,
) -> None:
    """The LaFAN1 benchmark (the paper's Table 1): L2Q, L2P and NPSS per method and transition length.

    Example: tweenkit benchmark --data bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json --report bench.json
    """
    from tweenkit.atomic import write_json
    from tweenkit.core.keys import parse_keys
    from tweenkit.tasks.benchmark import run_benchmark

    with progress() as update:
        result = run_benchmark(
            data,
            split,
            [m.strip() for m in methods.split(",") if m.strip()],
            parse_keys(lengths),
            checkpoint=checkpoint,
            runtime=runtime,
            progress=update,
            workers=workers,
        )
    if report:
        write_json(result.to_json(), report)
    if json_out:
        print(json.dumps(result.to_json(), indent=2))
    else:
        print_benchmark(result)


def train(
    data: p.Data,
    output: Annotated[
        Path, typer.Option("--output", "-o", metavar="FOLDER", help="Checkpoint folder; an existing one is resumed.")
    ],
    split: p.Split = None,
    config: Annotated[
        Optional[Path],
        typer.Option(
            "--config",
            metavar="FILE",
            help="TOML with \\[train], \\[model], \\[mix], \\[augment] and \\[sources] (one table, or one per layout) settings.",
        ),
    ] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", metavar="N", help="Override the number of training steps.")] = None,
    init: Annotated[
        Optional[Path],
        typer.Option(
            "--init",
            metavar="FOLDER",
            help="Start a new run from this checkpoint's weights (fine-tuning); ignored when resuming.",
        ),
    ] = None,
    workers: p.Workers = 2,
) -> None:
    """Train TWTR (resumable; CUDA when present; DDP under torchrun).

    Example: tweenkit train --data bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json -o runs/twtr
    """
    require_extra("torch", "train", "tweenkit train")
    from tweenkit.tasks.train import TrainConfig
    from tweenkit.tasks.train import train as do_train

    cfg = TrainConfig.from_file(config)
    if steps is not None:
        cfg.steps = steps
    with progress() as update:
        last = do_train(data, split, output, cfg, lambda s, n, rec: update("training", s, n), workers=workers, init=init)
    shown = ", ".join(f"{k} {v:.4g}" for k, v in last.items() if isinstance(v, float))
    say(f"{output}: step {last.get('step')}: {shown}")


def average(
    checkpoints: Annotated[
        list[Path],
        typer.Argument(
            metavar="CHECKPOINT...", help="Two or more checkpoint folders, fine-tunes of one model.", show_default=False
        ),
    ],
    output: Annotated[Path, typer.Option("--output", "-o", metavar="FOLDER", help="The new checkpoint folder.")],
    force: p.Force = False,
) -> None:
    """Average checkpoints' weights into a new checkpoint (a model soup of fine-tunes of one model), uncalibrated.

    Example: tweenkit average runs/a runs/b -o runs/ab   then   tweenkit calibrate --data bandai-namco-motion-2.zip -c runs/ab
    """
    require_extra("torch", "train", "tweenkit average")
    from tweenkit.model.checkpoint import WEIGHTS
    from tweenkit.model.checkpoint import average as do_average

    if (output / WEIGHTS).exists() and not force:
        raise UsageError("output holds a checkpoint (use --force to overwrite)", output)
    do_average(checkpoints, output)
    say(f"{output}: the mean of {len(checkpoints)} checkpoints' weights (uncalibrated: tweenkit calibrate it next)")


def calibrate(
    data: p.Data,
    output: Annotated[
        Path,
        typer.Option(
            "--checkpoint", "-c", metavar="FOLDER", help="The checkpoint folder to calibrate (its config.json is rewritten)."
        ),
    ],
    split: p.Split = None,
    windows: Annotated[int, typer.Option("--windows", metavar="N", help="Validation windows per gap length.")] = 256,
    posture: Annotated[
        bool, typer.Option("--posture", help="Give every window another posture first (the checkpoint's training settings).")
    ] = False,
    unfamiliar: Annotated[
        float,
        typer.Option(
            "--unfamiliar",
            min=0.0,
            max=1.0,
            metavar="SHARE",
            help="With --posture: this share of the windows also gets another window's upper body and a speed swinging along it (motion unlike the training actions).",
        ),
    ] = 0.0,
    varied: Annotated[
        Optional[Path],
        typer.Option(
            "--varied",
            metavar="PACK",
            help="Also the varied-motion pack's validation takes: half the windows, its five categories alike.",
        ),
    ] = None,
    workers: p.Workers = 2,
) -> None:
    """Fit how much of TWTR's correction to keep per gap length, on the validation split.

    Example: tweenkit calibrate --data bandai-namco-motion-2.zip --split bandai-namco-motion-2.split.json -c runs/twtr
    """
    require_extra("torch", "train", "tweenkit calibrate")
    from tweenkit.model.checkpoint import load
    from tweenkit.tasks.calibrate import calibrate as do_calibrate
    from tweenkit.tasks.calibrate import describe, window_parts
    from tweenkit.tasks.datasets import open_dataset
    from tweenkit.tasks.lafan1_cache import load_split

    _, info = load(output)  # a bad checkpoint (or options it cannot take) is said before the split is read
    window_parts(info, output, windows, posture, unfamiliar)
    ds = open_dataset(data, split)
    if "val" not in ds.splits:
        raise UsageError("the split has no val clips to calibrate on", split or data)
    val = load_split(ds, "val", workers)
    shares = None
    if varied:
        from tweenkit.tasks import varied as pack
        from tweenkit.tasks.calibrate import VARIED_SHARES

        val, shares = val + pack.load(str(varied), "val"), VARIED_SHARES
    with progress() as update:
        table = do_calibrate(
            output,
            val,
            windows,
            progress=lambda i, n: update("calibrating", i, n),
            posture=posture,
            unfamiliar_share=unfamiliar,
            shares=shares,
        )
    say(f"{output}: correction weights by gap: {describe(table)}")


def export_onnx(
    checkpoint: Annotated[
        Path,
        typer.Argument(metavar="CHECKPOINT", help="A checkpoint folder (model.safetensors + config.json).", show_default=False),
    ],
    output: Annotated[
        Optional[Path],
        typer.Option("--output", "-o", metavar="FILE", help="The ONNX file (default: model.onnx in the checkpoint's folder)."),
    ] = None,
    force: p.Force = False,
) -> None:
    """Export a TWTR checkpoint as one ONNX file (dynamic batch and window length; config, calibration and version in its metadata), the model completing runs by default.

    Example: tweenkit export-onnx runs/twtr -o twtr.onnx   then   tweenkit complete walk.bvh -o done.bvh --method twtr --checkpoint twtr.onnx
    """
    require_extra("torch", "train", "tweenkit export-onnx")
    require_extra("onnxscript", "train", "tweenkit export-onnx")
    from tweenkit.model.checkpoint import onnx_path
    from tweenkit.model.export import export_checkpoint

    target = output or onnx_path(checkpoint)
    if target.exists() and not force and output is not None:
        raise UsageError("output exists (use --force to overwrite)", target)
    written = export_checkpoint(checkpoint, target)
    say(f"{written}: {written.stat().st_size / 1e6:.1f} MB")
