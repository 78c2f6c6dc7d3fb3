"""BVH read/write throughput: tweenkit against a line-by-line pure-Python reader and writer.

Run: .venv/bin/python bench/bvh_io.py   (uses ../shared; prints a table, ratios in the last column)

Both sides handle the same real files, from the bytes of the file, in the same run:
* the same task on both sides: file -> the (T, C) channel values (tweenkit also parses the
  hierarchy), against ``list(map(float, line.split()))`` per line; channel values -> MOTION
  text, against ``" ".join(f"{v:.6f}" ...)`` per line.
* tweenkit's whole reader and writer, which also convert Euler angles to quaternions (and
  back, nearest the source's angles), against the same line-by-line baselines, which do not.
"""

from __future__ import annotations

import platform
import time
import zipfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

from tweenkit.formats.bvh import bvh_text, clip_to_channels, format_block, parse_bvh, parse_channels

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def corpus() -> list[tuple[str, bytes]]:
    files = [(p.name, p.read_bytes()) for p in sorted((SHARED / "assets" / "bvh").glob("*.bvh"))]
    with zipfile.ZipFile(SHARED / "data" / "bandai-namco-motion-2.zip") as z:
        names = [n for n in z.namelist() if n.endswith(".bvh")][::29]
        files += [(n, z.read(n)) for n in names]
    return files


def baseline_read(raw: bytes) -> list[list[float]]:
    lines = raw.decode("utf-8").splitlines()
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
    files = corpus()
    mb = sum(len(t) for _, t in files) / 1e6
    clips = [parse_bvh(t, n) for n, t in files]
    blocks = [clip_to_channels(c)[0] for c in clips]
    rows = [b.tolist() for b in blocks]
    out_mb = sum(len(bvh_text(c)) for c in clips) / 1e6
    rv_tk = best_of(lambda: [parse_channels(t, n) for n, t in files])
    r_tk = best_of(lambda: [parse_bvh(t, n) for n, t in files])
    r_py = best_of(lambda: [baseline_read(t) for _, t in files])
    wv_tk = best_of(lambda: [format_block(a) for a in blocks])
    w_tk = best_of(lambda: [bvh_text(c) for c in clips])
    w_py = best_of(lambda: [baseline_write(b) for b in rows])
    table = Table(
        title=f"BVH I/O, {len(files)} real files, {mb:.1f} MB ({platform.processor() or platform.machine()}, Python {platform.python_version()})"
    )
    for col in ("", "tweenkit MB/s", "line-by-line MB/s", "ratio"):
        table.add_column(col, justify="right")
    table.add_row("read: file -> channel values", f"{mb / rv_tk:.1f}", f"{mb / r_py:.1f}", f"{r_py / rv_tk:.2f}x")
    table.add_row("write: channel values -> MOTION text", f"{out_mb / wv_tk:.1f}", f"{out_mb / w_py:.1f}", f"{w_py / wv_tk:.2f}x")
    table.add_row("read: file -> Clip (+ Euler to quaternions)", f"{mb / r_tk:.1f}", f"{mb / r_py:.1f}", f"{r_py / r_tk:.2f}x")
    table.add_row(
        "write: Clip -> file (+ quaternions to Euler)", f"{out_mb / w_tk:.1f}", f"{out_mb / w_py:.1f}", f"{w_py / w_tk:.2f}x"
    )
    Console().print(table)


if __name__ == "__main__":
    main()
