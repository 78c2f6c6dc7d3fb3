"""The options several commands share, as Annotated types: the same flag means the same thing everywhere."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from tweenkit.options import FIELDS

FORMATS = "Format options"
BATCH = "Many files"

Inputs = Annotated[
    list[Path],
    typer.Argument(
        metavar="INPUT...",
        show_default=False,
        help="Input clips (.bvh, .usd/.usda/.usdc/.usdz, .gltf/.glb, .fbx), folders (searched recursively) or quoted glob patterns.",
    ),
]
Output = Annotated[
    Path,
    typer.Option(
        "--output",
        "-o",
        metavar="PATH",
        help="Output file, its extension picks the format; with several inputs, a folder that mirrors the input tree.",
    ),
]
Force = Annotated[bool, typer.Option("--force", "-f", help="Overwrite existing outputs.")]
JsonOut = Annotated[bool, typer.Option("--json", help="Print the report as JSON on stdout.")]
ReportFile = Annotated[Optional[Path], typer.Option("--report", metavar="FILE", help="Write the JSON report here.")]
Checkpoint = Annotated[
    Optional[Path],
    typer.Option(
        "--checkpoint", metavar="PATH", help="TWTR model: a checkpoint folder or a .onnx file (default: the packaged model)."
    ),
]
Runtime = Annotated[
    str, typer.Option("--runtime", metavar="NAME", help="What runs TWTR: onnx (ONNX Runtime) or torch (needs tweenkit\\[train]).")
]
Data = Annotated[
    Path, typer.Option("--data", metavar="PATH", help="Folder or zip of BVH clips (LaFAN1 layout, or any with --split).")
]
Split = Annotated[
    Optional[Path], typer.Option("--split", metavar="FILE", help="Split JSON (not needed for LaFAN1's own layout).")
]
Workers = Annotated[int, typer.Option("--workers", metavar="N", help="Processes for loading and retargeting.")]


def _field(name: str, metavar: str | None = None) -> typer.models.OptionInfo:
    """A completion option's CLI flag, from :data:`tweenkit.options.FIELDS`."""
    f = FIELDS[name]
    flags = (f.flag, "-m") if name == "method" else (f.flag,)
    return typer.Option(*flags, metavar=metavar, help=f.help)


Method = Annotated[Optional[str], _field("method", "NAME")]
Keys = Annotated[Optional[str], _field("keys", "LIST")]
Every = Annotated[Optional[int], _field("every", "N")]
Context = Annotated[Optional[int], _field("context", "K")]
Gap = Annotated[Optional[int], _field("gap", "G")]
Fps = Annotated[Optional[float], _field("fps", "F")]
Smooth = Annotated[int, _field("smooth", "FRAMES")]
FootLock = Annotated[bool, _field("foot_lock")]
MapChoice = Annotated[Optional[str], _field("map", "NAME|FILE")]

# The formats' reading and writing choices (tweenkit.formats.ReadOptions / WriteOptions).
Skeleton = Annotated[
    Optional[str],
    typer.Option(
        "--skeleton",
        metavar="PRIM",
        rich_help_panel=FORMATS,
        help="USD: the Skeleton prim path to read (default: the first with an animation).",
    ),
]
World = Annotated[
    bool,
    typer.Option(
        "--world",
        rich_help_panel=FORMATS,
        help="USD: read the Skeleton in world space, its prims' placement baked in (default: skeleton space); written back, the placement is taken out again.",
    ),
]
Animation = Annotated[
    Optional[str],
    typer.Option(
        "--animation",
        metavar="NAME",
        rich_help_panel=FORMATS,
        help="glTF, FBX: the animation (FBX: stack) to read, by name or index (default: all).",
    ),
]
First = Annotated[
    bool, typer.Option("--first", rich_help_panel=FORMATS, help="glTF, FBX: read only the first animation (stack).")
]
Skin = Annotated[
    Optional[int],
    typer.Option(
        "--skin", metavar="INDEX", rich_help_panel=FORMATS, help="glTF: the skin (index) whose joints are animated (default: 0)."
    ),
]
NewAnimation = Annotated[
    Optional[str],
    typer.Option(
        "--new-animation",
        metavar="NAME",
        rich_help_panel=FORMATS,
        help="USD out: author a new SkelAnimation NAME instead of replacing the source's.",
    ),
]
AsLayer = Annotated[
    bool,
    typer.Option(
        "--as-layer",
        rich_help_panel=FORMATS,
        help="USD out: write an override layer that sublayers the input instead of a whole stage.",
    ),
]
KeepOriginal = Annotated[
    bool,
    typer.Option(
        "--keep-original", rich_help_panel=FORMATS, help="glTF out: keep the source animation and add the result as NAME-tweened."
    ),
]

# Many files (tweenkit.batch.BatchSettings).
To = Annotated[
    Optional[str],
    typer.Option(
        "--to",
        metavar="FORMAT",
        rich_help_panel=BATCH,
        help="Output format (bvh, usda, usdc, usdz, gltf, glb, fbx; default: each input's own).",
    ),
]
Jobs = Annotated[
    Optional[int],
    typer.Option("--jobs", "-j", metavar="N", rich_help_panel=BATCH, help="Worker processes (default: the CPU count)."),
]
Scheduler = Annotated[
    Optional[str],
    typer.Option(
        "--scheduler",
        metavar="ADDRESS",
        rich_help_panel=BATCH,
        help="Run on a Dask cluster: a scheduler's address (tcp://host:8786) or local:N (N worker processes for this command); needs tweenkit\\[dask].",
    ),
]
Summary = Annotated[
    Optional[Path],
    typer.Option(
        "--summary",
        metavar="FILE",
        rich_help_panel=BATCH,
        help="Write one JSON record per file (input, output, status, error, report, seconds).",
    ),
]
Junit = Annotated[
    Optional[Path],
    typer.Option(
        "--junit",
        metavar="FILE",
        rich_help_panel=BATCH,
        help="Write JUnit XML, one test case per file (for GitLab, Jenkins, GitHub Actions).",
    ),
]
Shard = Annotated[
    Optional[str],
    typer.Option(
        "--shard",
        metavar="I/N",
        rich_help_panel=BATCH,
        help="Only shard I/N of the inputs (the same files on every machine), for a CI matrix.",
    ),
]
SkipExisting = Annotated[
    bool, typer.Option("--skip-existing", rich_help_panel=BATCH, help="Skip outputs up to date with their input and options.")
]
FailOn = Annotated[
    Optional[list[str]],
    typer.Option(
        "--fail-on",
        metavar="GATE",
        rich_help_panel=BATCH,
        help="A quality gate, e.g. 'foot_sliding>2.0' (any report figure; repeatable): a file whose report breaks it fails.",
    ),
]
