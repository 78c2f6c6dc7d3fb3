"""FBX against glTF: reading and writing the same 5,000-frame clip (issue #47's "under 3x glTF").

Run: .venv/bin/python bench/fbx_io.py [FRAMES]   (default 5000; the best of 3 runs each)
The clip is a real BVH (ganimator Joe, 65 joints) repeated to FRAMES frames, written once as GLB
and once as FBX; each is then read and written back into its own format.
"""

from __future__ import annotations

import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit import formats
from tweenkit.formats.document import Document

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "assets" / "bvh" / "ganimator_Joe_Salsa-Dancing-6.bvh"


def best(fn, runs: int = 3) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    frames = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    clip = formats.read(SOURCE)
    clip = clip.frames(np.tile(np.arange(clip.num_frames), frames // clip.num_frames + 1)[:frames]).replace(times=None)
    clip.meta.bvh = None
    table = Table(title=f"{frames} frames x {clip.skeleton.num_joints} joints, {platform.machine()}, {platform.python_version()}")
    for col in ("format", "read s", "write s", "read+write s", "x glTF"):
        table.add_column(col, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        rows = {}
        for ext in ("glb", "fbx"):
            path = Path(tmp) / f"clip.{ext}"
            formats.save(Document(None, "clip", [clip]), path)
            doc = formats.load(path)
            read = best(lambda p=path: formats.load(p))
            write = best(lambda d=doc, e=ext: formats.save(d, Path(tmp) / f"again.{e}"))
            rows[ext] = (read, write)
        base = sum(rows["glb"])
        for ext, (read, write) in rows.items():
            table.add_row(ext, f"{read:.3f}", f"{write:.3f}", f"{read + write:.3f}", f"{(read + write) / base:.2f}")
    Console().print(table)


if __name__ == "__main__":
    main()
