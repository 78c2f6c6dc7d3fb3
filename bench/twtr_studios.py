"""TWTR against its own curves on other studios' motion: the studios-dev pack, by source and kind (issue #45).

Every clip of ``../shared/data/studios-dev.zip`` that a map fits is resampled to 30 fps (as
``bench/twtr_assets.py`` does), cut to its first ``--frames`` frames and completed from keys every
5, 10, 15 and 30 frames by TWTR (the packaged model, or ``--checkpoint``), cubic, SLERP and auto.
The pack's README gives each clip's source repository and kind (everyday, idle, locomotion,
sports, dance). Printed: per clip and spacing TWTR / cubic and TWTR / SLERP; per kind, source and
spacing the geometric means; the validation sources' summary (the sources the gate was not tuned
on, ``VALIDATION``); and the runs where TWTR is furthest above cubic.

    .venv/bin/python bench/twtr_studios.py [--checkpoint DIR] [--frames 900] [--part dev|validation|all] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import zipfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit import formats
from tweenkit.core.keys import KeySpec
from tweenkit.errors import RetargetError
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip
from tweenkit.retarget import skeleton_retargeter
from tweenkit.tasks.studios import VALIDATION, catalogue  # whole sources held out of every choice made for #45

ROOT = Path(__file__).resolve().parents[1]
PACK = ROOT.parent / "shared" / "data" / "studios-dev.zip"
SPACINGS = (5, 10, 15, 30)
METHODS = ("twtr", "cubic", "slerp", "auto")


def at_30_fps(clip, frames: int):
    if abs(clip.fps - 30.0) > 1e-3 * 30.0:
        clip = complete_clip(clip, CompletionOptions(KeySpec(), "slerp", fps=30.0), exact_key_times=False).clip
    return clip.frames(np.arange(min(frames, clip.num_frames)))


def geomean(values) -> float:
    return float(np.exp(np.mean(np.log(values)))) if len(values) else float("nan")


def pack_clips(part: str, frames: int):
    """(name, source, kind, clip at 30 fps cut to ``frames``) of every clip of ``part`` ("dev",
    "validation" or "all") that a map fits."""
    with zipfile.ZipFile(PACK) as z, tempfile.TemporaryDirectory() as tmp:
        kinds = catalogue(z.read("README.md").decode())
        for name, (source, kind) in sorted(kinds.items()):
            if part != "all" and (source in VALIDATION) != (part == "validation"):
                continue
            path = Path(tmp) / f"{name}.bvh"
            path.write_bytes(z.read(f"clips/{name}.bvh"))
            clip = formats.read(path)
            try:
                skeleton_retargeter(clip.skeleton)
            except RetargetError:
                print(f"skipped {name}: no map fits")
                continue
            yield name, source, kind, at_30_fps(clip, frames)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--frames", type=int, default=900, help="the first N frames of each clip at 30 fps")
    ap.add_argument("--json", default=None)
    ap.add_argument("--part", choices=("dev", "validation", "all"), default="all", help="the sources to run")
    args = ap.parse_args()
    rows = []
    for name, source, kind, clip in pack_clips(args.part, args.frames):
        for every in SPACINGS:
            opts = {m: CompletionOptions(KeySpec(every=every), m, checkpoint=args.checkpoint) for m in METHODS}
            done = {m: complete_clip(clip, o) for m, o in opts.items()}
            row = {"clip": name, "source": source, "kind": kind, "every": every, "frames": clip.num_frames}
            row |= {m: d.report.accuracy["position_error"] for m, d in done.items()}
            row["auto_chose"] = done["auto"].method
            rows.append(row)
    # A run whose SLERP error is 0 (a clip that stands still throughout) has nothing to judge.
    rows = [r for r in rows if r["slerp"] > 0 and r["cubic"] > 0]
    for r in rows:
        r["twtr_cubic"], r["twtr_slerp"] = r["twtr"] / r["cubic"], r["twtr"] / r["slerp"]
        r["cubic_slerp"], r["auto_cubic"] = r["cubic"] / r["slerp"], r["auto"] / r["cubic"]
        r["validation"] = r["source"] in VALIDATION
    console = Console(width=170)
    clips = Table(title=f"studios-dev, TWTR / cubic per clip ({platform.machine()}, {len(rows)} runs)")
    for col in ("clip", "kind", "val", *(f"@{e}" for e in SPACINGS), *(f"cubic/slerp @{e}" for e in SPACINGS)):
        clips.add_column(col, justify="right")
    for name in sorted({r["clip"] for r in rows}):
        mine = {r["every"]: r for r in rows if r["clip"] == name}
        first = next(iter(mine.values()))
        clips.add_row(
            name[:36],
            first["kind"],
            "yes" if first["validation"] else "",
            *(f"{mine[e]['twtr_cubic']:.3f}" if e in mine else "-" for e in SPACINGS),
            *(f"{mine[e]['cubic_slerp']:.3f}" if e in mine else "-" for e in SPACINGS),
        )
    console.print(clips)
    summary: dict = {"machine": platform.machine(), "runs": len(rows), "validation_sources": VALIDATION}
    for group in ("kind", "source"):
        table = Table(title=f"geometric means by {group}: TWTR / cubic, cubic / SLERP, auto / cubic")
        table.add_column(group)
        for e in SPACINGS:
            table.add_column(f"@{e} twtr/cubic  cubic/slerp  auto/cubic", justify="right")
        for value in sorted({r[group] for r in rows}):
            sel = [r for r in rows if r[group] == value]
            cells = []
            for e in SPACINGS:
                at = [r for r in sel if r["every"] == e]
                figs = [geomean([r[f] for r in at]) for f in ("twtr_cubic", "cubic_slerp", "auto_cubic")]
                summary.setdefault(f"by_{group}", {}).setdefault(value, {})[e] = figs
                cells.append("  ".join(f"{f:.3f}" for f in figs))
            table.add_row(value, *cells)
        console.print(table)
    for part, sel in (("validation", [r for r in rows if r["validation"]]), ("all", rows)):
        summary[part] = {
            e: {
                "twtr_cubic": geomean([r["twtr_cubic"] for r in sel if r["every"] == e]),
                "twtr_slerp": geomean([r["twtr_slerp"] for r in sel if r["every"] == e]),
                "cubic_slerp": geomean([r["cubic_slerp"] for r in sel if r["every"] == e]),
                "auto_cubic": geomean([r["auto_cubic"] for r in sel if r["every"] == e]),
                "worst_twtr_cubic": max((r["twtr_cubic"] for r in sel if r["every"] == e), default=float("nan")),
            }
            for e in SPACINGS
        }
    worst = sorted(rows, key=lambda r: -r["twtr_cubic"])[:10]
    summary["worst"] = [(r["clip"], r["every"], round(r["twtr_cubic"], 3)) for r in worst]
    console.print(summary)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
