"""TWTR inference speed next to SLERP.

Run: .venv/bin/python bench/twtr_inference.py [--checkpoint PATH]
1. Generated frames per second in batches: benchmark windows (10 context frames, 30
   unknown, 1 target) from the Bandai-Namco test split, batch 256.
2. `tweenkit complete` of a 1,000-frame clip with --every 15 as a whole command
   (interpreter start, imports, model load, retargeting, writing), TWTR and SLERP.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))


def frames_per_second(checkpoint) -> tuple[float, float]:
    import torch

    from tweenkit.methods.baselines import Slerp
    from tweenkit.methods.twtr import TwtrMethod
    from tweenkit.tasks.benchmark import fill_windows
    from tweenkit.tasks.datasets import open_dataset
    from tweenkit.tasks.lafan1_cache import load_split
    from tweenkit.tasks.protocol import evaluation_windows

    torch.set_num_threads(2)
    ds = open_dataset(SHARED / "data" / "bandai-namco-motion-2.zip", SHARED / "data" / "bandai-namco-motion-2.split.json")
    test = load_split(ds, "test")
    rot, pos = evaluation_windows(test)
    rot, pos = rot[:512], pos[:512]
    known, trans = np.r_[np.arange(10), [40]], np.arange(10, 40)
    out = []
    for method in (TwtrMethod.load(checkpoint), Slerp()):
        fill_windows(method, rot[:8], pos[:8], known, trans)  # warm-up
        t = time.perf_counter()
        fill_windows(method, rot, pos, known, trans)
        out.append(len(rot) * len(trans) / (time.perf_counter() - t))
    return out[0], out[1]


def whole_command(checkpoint) -> tuple[float, float]:
    from tweenkit.formats.bvh import bvh_text, read_bvh

    clip = read_bvh(SHARED / "assets" / "bvh" / "ganimator_Joe_Salsa-Dancing-6.bvh")
    sub = clip.frames(slice(0, 1000))
    exe = str(Path(sys.executable).with_name("tweenkit"))
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "salsa1000.bvh"
        src.write_text(bvh_text(sub))
        for method in ("twtr", "slerp"):
            extra = ["--checkpoint", str(checkpoint)] if checkpoint and method == "twtr" else []
            best = 1e9
            for _ in range(3):
                t = time.perf_counter()
                subprocess.run([exe, "-q", "complete", str(src), "-o", str(Path(tmp) / f"{method}.bvh"), "--every", "15", "--method", method, "--force", *extra], check=True)
                best = min(best, time.perf_counter() - t)
            times.append(best)
    return times[0], times[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None)
    args = ap.parse_args()
    twtr_fps, slerp_fps = frames_per_second(args.checkpoint)
    twtr_s, slerp_s = whole_command(args.checkpoint)
    table = Table(title=f"TWTR inference ({os.cpu_count()} cores, {platform.machine()}, torch threads 2)")
    for col in ("measure", "twtr", "slerp", "target"):
        table.add_column(col, justify="right")
    table.add_row("generated frames/s, batches of 256", f"{twtr_fps:,.0f}", f"{slerp_fps:,.0f}", ">= 10,000 (twtr)")
    table.add_row("complete 1,000 frames --every 15, wall s", f"{twtr_s:.2f}", f"{slerp_s:.2f}", "<= 3 s (twtr)")
    Console().print(table)


if __name__ == "__main__":
    main()
