"""`tweenkit serve` under load: 20 concurrent POST /api/complete requests on a 300-frame clip.

Run: .venv/bin/python bench/server.py   (uses ../shared; prints a table)

A real server process (uvicorn on 127.0.0.1, a free port) gets 20 requests at once from 20
threads, for SLERP and for TWTR (keys every 10). The baseline is one request alone to the same
server, so the last column says how much slower a request gets when 19 others share the CPU.
"""
from __future__ import annotations

import os
import platform
import statistics
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SHARED = ROOT.parent / "shared"

import httpx2 as httpx  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from tweenkit import formats  # noqa: E402
from tweenkit.server import started  # noqa: E402

CLIP = SHARED / "assets" / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"


def main() -> None:
    with started() as (url, _):
        with tempfile.TemporaryDirectory() as tmp:
            clip = formats.read(CLIP)
            short = Path(tmp) / "walk300.bvh"
            formats.write(clip.frames(np.arange(300)), short)
            data = short.read_bytes()
        table = Table(title=f"20 concurrent requests, 300-frame clip, keys every 10 ({platform.machine()}, {os.cpu_count()} cores)")
        for col in ("method", "one request alone s", "20 at once: median s", "max s", "all 200", "median / alone"):
            table.add_column(col, justify="left" if col == "method" else "right")
        with httpx.Client(timeout=300) as http:
            def one(method: str) -> tuple[int, float]:
                start = time.perf_counter()
                res = http.post(url + "/api/complete", files={"file": ("walk300.bvh", data)}, data={"every": "10", "method": method})
                return res.status_code, time.perf_counter() - start

            for method in ("slerp", "twtr"):
                one(method)  # warm: the model loads on the first TWTR request
                alone = statistics.median(one(method)[1] for _ in range(3))
                with ThreadPoolExecutor(20) as pool:
                    results = list(pool.map(one, [method] * 20))
                times = [t for _, t in results]
                med = statistics.median(times)
                table.add_row(method, f"{alone:.2f}", f"{med:.2f}", f"{max(times):.2f}",
                              "yes" if all(c == 200 for c, _ in results) else "no", f"{med / alone:.1f}")
        Console().print(table)


if __name__ == "__main__":
    main()
