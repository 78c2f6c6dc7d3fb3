"""Time `tweenkit benchmark` for the two baselines on the Bandai-Namco test split.

Run: .venv/bin/python bench/benchmark_speed.py
Cold: a fresh cache, so every train and test clip is read and retargeted (2,734 clips; the
training split is needed for the position statistics). Warm: the cached LaFAN1 arrays.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
CMD = [
    str(Path(sys.executable).with_name("tweenkit")),
    "-q",
    "benchmark",
    "--data",
    str(DATA / "bandai-namco-motion-2.zip"),
    "--split",
    str(DATA / "bandai-namco-motion-2.split.json"),
    "--methods",
    "zerovel,slerp",
]


def timed(env: dict) -> float:
    t = time.perf_counter()
    subprocess.run(CMD, check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "TWEENKIT_CACHE": cache}
        cold = timed(env)
        warm = timed(env)
    table = Table(
        title=f"tweenkit benchmark, zerovel + slerp, Bandai-Namco test split ({os.cpu_count()} cores, {platform.machine()})"
    )
    table.add_column("run")
    table.add_column("seconds", justify="right")
    table.add_column("vs the 120 s target", justify="right")
    table.add_row("cold cache", f"{cold:.1f}", f"{cold / 120:.2f}x")
    table.add_row("warm cache", f"{warm:.1f}", f"{warm / 120:.2f}x")
    Console().print(table)


if __name__ == "__main__":
    main()
