"""Completion time against clip length: SLERP, cubic and TWTR on the same clips, in one run.

Run: .venv/bin/python bench/speed_lengths.py [--lengths 250,1000,4000,16000] [--json docs/results/speed_lengths.json]
A real BVH (ganimator Joe's walk, 65 joints) repeated to each length is completed in process
(reading and writing left out) from keys every 10 frames; the best of 3 runs of each method.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit import formats
from tweenkit.core.keys import KeySpec
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "assets" / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"
METHODS = ("slerp", "cubic", "twtr")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lengths", default="250,1000,4000,16000")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    base = formats.read(SOURCE)
    rows = []
    for frames in (int(x) for x in args.lengths.split(",")):
        clip = base.frames(np.tile(np.arange(base.num_frames), frames // base.num_frames + 1)[:frames]).replace(times=None)
        clip.meta.bvh = None
        for method in METHODS:
            options = CompletionOptions(method=method, keys=KeySpec(every=10))
            complete_clip(clip, options)  # warm: the model loaded, the map found
            best = min(_timed(clip, options) for _ in range(3))
            rows.append({"frames": frames, "method": method, "seconds": best, "frames_per_second": frames / best})
    table = Table(
        title=f"complete, keys every 10, {base.skeleton.num_joints} joints ({platform.machine()}, {platform.python_version()})"
    )
    for col in ("frames", *METHODS, "twtr / slerp"):
        table.add_column(col, justify="right")
    for frames in sorted({r["frames"] for r in rows}):
        by = {r["method"]: r["seconds"] for r in rows if r["frames"] == frames}
        table.add_row(str(frames), *(f"{by[m]:.3f} s" for m in METHODS), f"{by['twtr'] / by['slerp']:.2f}")
    Console().print(table)
    if args.json:
        Path(args.json).write_text(
            json.dumps({"machine": platform.machine(), "joints": base.skeleton.num_joints, "rows": rows}, indent=2)
        )


def _timed(clip, options) -> float:
    start = time.perf_counter()
    complete_clip(clip, options)
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
