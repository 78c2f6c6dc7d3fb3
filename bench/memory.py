"""Peak memory of `tweenkit complete` on a very long clip: a 100,000-frame, 22-joint BVH.

Run: .venv/bin/python bench/memory.py [--frames 100000] [--every 10,30]   (uses ../shared; prints a table)

The clip is a Bandai-Namco test walk retargeted onto the LaFAN1 skeleton and repeated to the
length asked for (written to a temporary folder). Each row is one `tweenkit complete` process,
at each key spacing asked for; peak RSS is the process's high-water mark as GNU time (/usr/bin/time) reads it,
beside the size of the clip's float64 arrays and the file, so the ratio is what the run costs
per byte of motion. The baseline row is the same program doing nothing but `tweenkit --help`.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit import formats
from tweenkit.core.clip import Clip
from tweenkit.formats.bvh import parse_bvh
from tweenkit.retarget import retargeter_for

SHARED = Path(__file__).resolve().parents[2] / "shared"

EXE = Path(sys.executable).with_name("tweenkit")


def long_clip(frames: int) -> Clip:
    """A real walk on the LaFAN1 skeleton, repeated (each repeat continues where the last ended)."""
    with zipfile.ZipFile(SHARED / "data" / "bandai-namco-motion-2.zip") as z:
        name = next(n for n in z.namelist() if n.endswith(".bvh") and "walk" in n.lower())
        clip = parse_bvh(z.read(name).decode("utf-8"), name)
    lafan = retargeter_for(clip).to_lafan1(clip)
    reps = -(-frames // lafan.num_frames)
    step = lafan.positions[-1, 0] - lafan.positions[0, 0]
    step[1] = 0.0
    pos = np.concatenate([lafan.positions + i * step for i in range(reps)])[:frames]
    rot = np.tile(lafan.rotations, (reps, 1, 1))[:frames]
    return Clip(lafan.skeleton, rot, pos, fps=lafan.fps)


def peak_rss(args: list[str]) -> tuple[float, float, int]:
    """(peak RSS in MiB, seconds, exit code) of one tweenkit process, as GNU time reports them (KiB)."""
    with tempfile.NamedTemporaryFile(mode="r", suffix=".time") as report:
        run = subprocess.run(
            ["/usr/bin/time", "-f", "%M %e", "-o", report.name, str(EXE), *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        kb, secs = report.read().split()[-2:]
    return int(kb) / 1024, float(secs), run.returncode


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--methods", default="slerp,twtr")
    parser.add_argument("--every", default="10,30", help="key spacings, one row each")
    parser.add_argument("--foot-lock", action="store_true", help="also each method with --foot-lock")
    a = parser.parse_args()
    clip = long_clip(a.frames)
    arrays = (clip.rotations.nbytes + clip.positions.nbytes) / 2**20  # MiB
    table = Table(
        title=f"tweenkit complete on a {a.frames:,}-frame, {clip.skeleton.num_joints}-joint BVH "
        f"({platform.machine()}, {os.cpu_count()} cores)"
    )
    for col in ("run", "peak RSS MiB", "peak RSS MB", "x clip arrays", "seconds", "exit"):
        table.add_column(col, justify="left" if col == "run" else "right")
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "long.bvh"
        formats.write(clip, src)
        size = src.stat().st_size / 1e6
        rss, secs, code = peak_rss(["--help"])
        table.add_row(
            "baseline: tweenkit --help", f"{rss:.0f}", f"{rss * 1.048576:.0f}", f"{rss / arrays:.1f}", f"{secs:.1f}", str(code)
        )
        for every in a.every.split(","):
            for method in a.methods.split(","):
                for extra in ([], ["--foot-lock"]) if a.foot_lock else ([],):
                    out = Path(tmp) / f"out_{method}.bvh"
                    args = ["complete", str(src), "-o", str(out), "--every", every, "--method", method, "--force", *extra]
                    rss, secs, code = peak_rss(args)
                    table.add_row(
                        " ".join(args[4:8] + args[9:]),
                        f"{rss:.0f}",
                        f"{rss * 1.048576:.0f}",
                        f"{rss / arrays:.1f}",
                        f"{secs:.1f}",
                        str(code),
                    )
    Console(width=150).print(table)
    print(f"clip: {size:.0f} MB of BVH text, {arrays:.0f} MiB of float64 rotations and positions")


if __name__ == "__main__":
    main()
