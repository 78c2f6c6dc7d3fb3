"""Reports and result tables as the command line shows them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rich.table import Table

from tweenkit.console import State, err_console, out_console, say


def print_report(rep: dict, as_json: bool) -> None:
    """A completion report: JSON on stdout with ``as_json``, else a table per clip on stderr."""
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


def print_benchmark(result) -> None:
    """The benchmark table: drawn on a terminal, as a whole Markdown table otherwise (CI logs, files)."""
    title = f"LaFAN1 benchmark on {Path(result.dataset).name} ({result.windows['test']} test windows)"
    header = ["method"] + [f"{metric} {n}" for metric in ("L2Q", "L2P", "NPSS") for n in result.lengths]
    rows = [
        [m]
        + [
            fmt.format(by_len[n][metric])
            for metric, fmt in (("l2q", "{:.3f}"), ("l2p", "{:.3f}"), ("npss", "{:.4f}"))
            for n in result.lengths
        ]
        for m, by_len in result.table.items()
    ]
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
