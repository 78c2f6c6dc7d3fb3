"""`tweenkit serve` under load: 30 concurrent TWTR requests on a 753-frame clip, peak memory and time.

Run: .venv/bin/python bench/server.py   (uses ../shared; prints a table)

A real server process (uvicorn on 127.0.0.1, a free port) gets 30 POST /api/complete requests at
once from 30 threads (keys every 10), twice: with the work queue opened wide (``--workers 30
--queue-depth 30``: every request worked on at once, as before the queue existed) and with the
defaults (``--workers`` the CPU count, ``--queue-depth 8``), where a client turned away with 503
waits ``Retry-After`` seconds and sends again. Peak RSS is the server process's, sampled from
/proc every 20 ms; one request alone is the baseline for the times.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx2 as httpx
from rich.console import Console
from rich.table import Table

from tweenkit import formats
from tweenkit.web.server import started

SHARED = Path(__file__).resolve().parents[2] / "shared"
CLIP = SHARED / "assets" / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"
CONCURRENT, FRAMES = 30, 753
SETUPS = {"wide open (--workers 30 --queue-depth 30)": ["--workers", "30", "--queue-depth", "30"], "defaults": []}


def rss_mib(pid: int) -> float:
    return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def load(url: str, pid: int, data: bytes) -> dict:
    """One request alone, then CONCURRENT at once (each retried after a 503's Retry-After)."""
    peak, done = [rss_mib(pid)], threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], rss_mib(pid))
            time.sleep(0.02)

    with httpx.Client(timeout=600) as http:

        def one(_=None) -> tuple[float, int]:
            start, refused = time.perf_counter(), 0
            while True:
                res = http.post(url + "/api/complete", files={"file": ("walk.bvh", data)}, data={"every": "10", "method": "twtr"})
                if res.status_code != 503:
                    assert res.status_code == 200, res.text
                    return time.perf_counter() - start, refused
                refused += 1
                time.sleep(float(res.headers["retry-after"]))

        one()  # the model loads on the first TWTR request
        alone = statistics.median(one()[0] for _ in range(3))
        threading.Thread(target=sample, daemon=True).start()
        start = time.perf_counter()
        with ThreadPoolExecutor(CONCURRENT) as pool:
            results = list(pool.map(one, range(CONCURRENT)))
        total = time.perf_counter() - start
        done.set()
    times = [t for t, _ in results]
    return {
        "alone": alone,
        "total": total,
        "median": statistics.median(times),
        "max": max(times),
        "refused": sum(r for _, r in results),
        "peak": peak[0],
    }


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        clip = formats.read(CLIP)
        src = Path(tmp) / "walk.bvh"
        formats.write(clip.frames(slice(0, FRAMES)), src)
        data = src.read_bytes()
    table = Table(
        title=f"{CONCURRENT} concurrent TWTR requests, {FRAMES}-frame clip, keys every 10 "
        f"({platform.machine()}, {os.cpu_count()} cores)"
    )
    for col in ("server", "one alone s", "all 30 done s", "median s", "max s", "503s (retried)", "peak RSS MiB"):
        table.add_column(col, justify="left" if col == "server" else "right")
    for name, options in SETUPS.items():
        with started(*options) as (url, proc):
            r = load(url, proc.pid, data)
        table.add_row(
            name,
            f"{r['alone']:.2f}",
            f"{r['total']:.1f}",
            f"{r['median']:.1f}",
            f"{r['max']:.1f}",
            str(r["refused"]),
            f"{r['peak']:.0f}",
        )
    Console(width=150).print(table)


if __name__ == "__main__":
    main()
