"""BVH -> USD/glTF -> BVH fidelity on many real clips: the largest channel difference per format.

Run: .venv/bin/python bench/format_round_trip.py [EVERY]   (every EVERY-th Bandai-Namco clip, default 29)
The tests check a few clips; this checks a hundred, and prints the worst and 90th-percentile
difference (degrees and cm) against the 1e-4 the issue allows.
"""

from __future__ import annotations

import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit import formats

ROOT = Path(__file__).resolve().parents[1]
ZIP = ROOT.parent / "shared" / "data" / "bandai-namco-motion-2.zip"


def values(path: Path) -> np.ndarray:
    text = path.read_text()
    body = text[text.index("\n", text.lower().index("frame time")) + 1 :]
    return np.array([line.split() for line in body.splitlines() if line.strip()], dtype=float)


def main() -> None:
    every = int(sys.argv[1]) if len(sys.argv) > 1 else 29
    table = Table(title=f"BVH -> format -> BVH, every {every}th Bandai-Namco clip")
    for col in ("via", "clips", "max |diff|", "90th pct", "seconds"):
        table.add_column(col, justify="right")
    with zipfile.ZipFile(ZIP) as z, tempfile.TemporaryDirectory() as tmp:
        names = [n for n in z.namelist() if n.endswith(".bvh")][::every]
        work = Path(tmp)
        for ext in ("usda", "usdc", "usdz", "gltf", "glb"):
            worst, start = [], time.perf_counter()
            for n in names:
                src = work / "src.bvh"
                src.write_bytes(z.read(n))
                formats.save(formats.load(src), work / f"x.{ext}")
                formats.save(formats.load(work / f"x.{ext}"), work / "back.bvh")
                worst.append(np.abs(values(src) - values(work / "back.bvh")).max())
            table.add_row(
                ext, str(len(names)), f"{max(worst):.1e}", f"{np.percentile(worst, 90):.1e}", f"{time.perf_counter() - start:.1f}"
            )
    Console().print(table)


if __name__ == "__main__":
    main()
