"""TWTR inference speed, ONNX Runtime and torch, next to SLERP, in one run.

Run: .venv/bin/python bench/twtr_inference.py [--checkpoint PATH] [--runs 5]
1. Generated frames per second in batches: 512 benchmark windows (10 context frames, 30
   unknown, 1 target) from the Bandai-Namco test split, as `benchmark` fills them.
2. `tweenkit complete` of a 1,000-frame clip with --every 10 as a whole command (interpreter
   start, imports, model load, retargeting, writing): TWTR through ONNX Runtime, through torch
   (`--runtime torch`), and SLERP, taking turns; the median of ``--runs`` runs of each.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit.formats.bvh import bvh_text, read_bvh
from tweenkit.methods.baselines import Slerp
from tweenkit.methods.twtr import TwtrMethod
from tweenkit.tasks.benchmark import fill_windows
from tweenkit.tasks.datasets import open_dataset
from tweenkit.tasks.lafan1_cache import load_split
from tweenkit.tasks.protocol import evaluation_windows

SHARED = Path(__file__).resolve().parents[2] / "shared"
RUNS = {
    "twtr onnx": ["--method", "twtr"],
    "twtr torch": ["--method", "twtr", "--runtime", "torch"],
    "slerp": ["--method", "slerp"],
}


def frames_per_second(checkpoint) -> dict[str, float]:
    import torch

    torch.set_num_threads(os.cpu_count() or 1)
    ds = open_dataset(SHARED / "data" / "bandai-namco-motion-2.zip", SHARED / "data" / "bandai-namco-motion-2.split.json")
    rot, pos = evaluation_windows(load_split(ds, "test"))
    rot, pos = rot[:512], pos[:512]
    known, trans = np.r_[np.arange(10), [40]], np.arange(10, 40)
    methods = {"twtr onnx": TwtrMethod.load(checkpoint), "twtr torch": TwtrMethod.load(checkpoint, "torch"), "slerp": Slerp()}
    out = {}
    for name, method in methods.items():
        fill_windows(method, rot[:32], pos[:32], known, trans)  # warm-up
        best = 1e9
        for _ in range(3):
            t = time.perf_counter()
            fill_windows(method, rot, pos, known, trans)
            best = min(best, time.perf_counter() - t)
        out[name] = len(rot) * len(trans) / best
    return out


def whole_command(checkpoint, runs: int) -> dict[str, float]:
    clip = read_bvh(SHARED / "assets" / "bvh" / "ganimator_Joe_Salsa-Dancing-6.bvh")
    exe = str(Path(sys.executable).with_name("tweenkit"))
    times: dict[str, list[float]] = {name: [] for name in RUNS}
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "salsa1000.bvh"
        src.write_text(bvh_text(clip.frames(slice(0, 1000))))
        for _ in range(runs):  # taking turns, so a slow spell of the machine hits every row alike
            for name, extra in RUNS.items():
                ck = ["--checkpoint", str(checkpoint)] if checkpoint and name != "slerp" else []
                t = time.perf_counter()
                subprocess.run(
                    [exe, "-q", "complete", str(src), "-o", str(Path(tmp) / "out.bvh"), "--every", "10", "--force", *extra, *ck],
                    check=True,
                )
                times[name].append(time.perf_counter() - t)
    return {name: statistics.median(t) for name, t in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    fps = frames_per_second(args.checkpoint)
    wall = whole_command(args.checkpoint, args.runs)
    table = Table(title=f"TWTR inference ({os.cpu_count()} cores, {platform.machine()}, {platform.processor() or 'cpu'})")
    for col in ("measure", *RUNS, "onnx / slerp", "target"):
        table.add_column(col, justify="right")
    table.add_row("generated frames/s, 512 windows", *(f"{fps[n]:,.0f}" for n in RUNS), "", ">= 30,000 (goal 50,000)")
    table.add_row(
        f"complete 1,000 frames --every 10, median wall s of {args.runs}",
        *(f"{wall[n]:.2f}" for n in RUNS),
        f"{wall['twtr onnx'] / wall['slerp']:.2f}x",
        "<= 0.9 s and <= 1.6x slerp",
    )
    Console(width=170).print(table)


if __name__ == "__main__":
    main()
