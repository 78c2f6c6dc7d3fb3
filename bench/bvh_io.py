"""BVH read/write throughput: tweenkit against a line-by-line pure-Python reader and writer.

Run: .venv/bin/python bench/bvh_io.py   (uses ../shared; prints a table, ratios in the last column)

Both sides handle the same real files in the same run. Two levels:
* MOTION block, the same task on both sides: text -> (T, C) channel values, against
  ``list(map(float, line.split()))`` per line; values -> text, against
  ``" ".join(f"{v:.6f}" ...)`` per line.
* whole file: tweenkit's full reader (hierarchy, block, Euler -> quaternions) and writer
  (quaternions -> Euler nearest the source's angles, header, block), against the same
  line-by-line baselines, which do neither conversion.
"""
from __future__ import annotations

import platform
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SHARED = ROOT.parent / "shared"

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from tweenkit.formats.bvh import bvh_text, clip_to_channels, format_block, parse_block, parse_bvh  # noqa: E402


def corpus() -> list[tuple[str, str]]:
    texts = [(p.name, p.read_text()) for p in sorted((SHARED / "assets" / "bvh").glob("*.bvh"))]
    with zipfile.ZipFile(SHARED / "data" / "bandai-namco-motion-2.zip") as z:
        names = [n for n in z.namelist() if n.endswith(".bvh")][::29]
        texts += [(n, z.read(n).decode()) for n in names]
    return texts


def baseline_read(text: str) -> list[list[float]]:
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().lower().startswith("frame time")) + 1
    return [list(map(float, line.split())) for line in lines[start:] if line.strip()]


def baseline_write(rows) -> str:
    return "".join(" ".join(f"{v:.6f}" for v in row) + "\n" for row in rows)


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    texts = corpus()
    mb = sum(len(t) for _, t in texts) / 1e6
    clips = [parse_bvh(t, n) for n, t in texts]
    blocks = [clip_to_channels(c)[0].tolist() for c in clips]
    out_mb = sum(len(bvh_text(c)) for c in clips) / 1e6
    bodies = [(t[t.index("\n", t.lower().index("frame time")) + 1 :], c.num_frames, len(b[0])) for (_, t), c, b in zip(texts, clips, blocks)]
    arrays = [np.asarray(b) for b in blocks]
    block_mb = sum(len(b) for b, _, _ in bodies) / 1e6
    rb_tk = best_of(lambda: [parse_block(b, n, c) for b, n, c in bodies])
    wb_tk = best_of(lambda: [format_block(a) for a in arrays])
    r_tk = best_of(lambda: [parse_bvh(t, n) for n, t in texts])
    r_py = best_of(lambda: [baseline_read(t) for _, t in texts])
    w_tk = best_of(lambda: [bvh_text(c) for c in clips])
    w_py = best_of(lambda: [baseline_write(b) for b in blocks])
    table = Table(title=f"BVH I/O, {len(texts)} real files, {mb:.1f} MB ({platform.processor() or platform.machine()}, Python {platform.python_version()})")
    for col in ("", "tweenkit MB/s", "line-by-line MB/s", "ratio"):
        table.add_column(col, justify="right")
    table.add_row("read MOTION block", f"{block_mb / rb_tk:.1f}", f"{mb / r_py:.1f}", f"{r_py / rb_tk:.2f}x")
    table.add_row("write MOTION block", f"{out_mb / wb_tk:.1f}", f"{out_mb / w_py:.1f}", f"{w_py / wb_tk:.2f}x")
    table.add_row("read whole file -> Clip", f"{mb / r_tk:.1f}", f"{mb / r_py:.1f}", f"{r_py / r_tk:.2f}x")
    table.add_row("write Clip -> whole file", f"{out_mb / w_tk:.1f}", f"{out_mb / w_py:.1f}", f"{w_py / w_tk:.2f}x")
    Console().print(table)


if __name__ == "__main__":
    main()
