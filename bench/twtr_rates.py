"""TWTR on the shared BVH characters at their own frame rate (60, 100, 120 fps), not resampled to 30.

The network runs at 30 fps whatever the file's (``tweenkit.methods.twtr``), so a 120 fps clip keyed
every 4 frames gives it gaps one network frame long, and keys every 10 frames two and a half. Each
clip (its first 20 seconds) is completed from keys spaced 1/30, 1/12, 1/6, 1/2 and 1 second apart,
in its own frames, by TWTR, by the cubic baseline (the curves TWTR's input is filled with) and by
SLERP; the table gives each spacing's geometric mean of TWTR / SLERP and cubic / SLERP over the
clips (``position_error``, the report's) and how many clips TWTR does worse than cubic on by over
1 %. Clips under 45 fps are left out (``bench/twtr_assets.py`` covers the 30 fps ones).

    .venv/bin/python bench/twtr_rates.py [--checkpoint DIR] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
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

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
SECONDS = (1 / 30, 1 / 12, 1 / 6, 1 / 2, 1.0)
METHODS = ("twtr", "cubic", "slerp")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = []
    for path in sorted((SHARED / "assets" / "bvh").glob("*.bvh")):
        clip = formats.read(path)
        try:
            skeleton_retargeter(clip.skeleton)
        except RetargetError:
            continue
        if clip.fps < 45:
            continue
        clip = clip.frames(slice(0, int(round(20 * clip.fps)) + 1))
        for sec in SECONDS:
            every = max(2, int(round(sec * clip.fps)))
            options = {
                m: CompletionOptions(KeySpec(every=every), m, checkpoint=args.checkpoint if m == "twtr" else None)
                for m in METHODS
            }
            err = {m: complete_clip(clip, o).report.to_json()["position_error"] for m, o in options.items()}
            if err["slerp"] > 0:
                rows.append(
                    {
                        "clip": path.stem,
                        "fps": clip.fps,
                        "seconds": sec,
                        "every": every,
                        **{f"error_{m}": e for m, e in err.items()},
                    }
                )
    table = Table(title=f"TWTR and cubic over SLERP on the shared BVH characters at their own rate ({platform.machine()})")
    for col in ("keys apart (s)", "clips", "twtr / slerp", "cubic / slerp", "twtr worse than cubic by > 1%"):
        table.add_column(col, justify="right")
    summary = {}
    for sec in SECONDS:
        sel = [r for r in rows if r["seconds"] == sec]
        twtr, cubic = (
            float(np.exp(np.mean([np.log(r[f"error_{m}"] / r["error_slerp"]) for r in sel]))) for m in ("twtr", "cubic")
        )
        worse = sum(r["error_twtr"] > 1.01 * r["error_cubic"] for r in sel)
        summary[f"{sec:.4g}"] = {"clips": len(sel), "twtr": twtr, "cubic": cubic, "twtr_worse_than_cubic": worse}
        table.add_row(f"{sec:.3g}", str(len(sel)), f"{twtr:.3f}", f"{cubic:.3f}", str(worse))
    Console(width=120).print(table)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
