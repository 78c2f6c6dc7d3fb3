"""Batch mode on the whole Bandai-Namco set, next to one process per file (examples/batch_complete.sh).

Extracts the 2,902 clips to a temporary folder, then times, in one run:
  * ``tweenkit complete FOLDER -o OUT --method slerp --every 10 --jobs 2`` (and ``--method twtr``, through
    ONNX Runtime and through torch),
    with the peak resident memory of the whole process tree (sampled from /proc every 0.2 s);
  * SLERP on a Dask cluster: ``--scheduler local:2``, and a ``dask scheduler`` with two one-thread
    ``dask worker`` processes started beforehand (their memory is not in the figure);
  * the shell loop of ``examples/batch_complete.sh`` on a sample of the same files, per file.

    .venv/bin/python bench/batch.py [--sample 30] [--jobs 2] [--runs slerp,dask-local,dask-scheduler]

Each run is also shown as a multiple of the slerp run's seconds (when slerp is among the runs): machines
here differ by more than the code does, and the ratio carries from one to another better.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
TWEENKIT = Path(sys.executable).with_name("tweenkit")
RUNS = {
    "slerp": ["--method", "slerp"],
    "twtr": ["--method", "twtr"],
    "twtr-torch": ["--method", "twtr", "--runtime", "torch"],
    "dask-local": ["--method", "slerp", "--scheduler", "local:{jobs}"],
    "dask-scheduler": ["--method", "slerp", "--scheduler", "{address}"],
}


def tree_rss_kb(pid: int) -> int:
    """Resident memory (kB) of a process and all its descendants, from /proc."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            status = (entry / "status").read_text()
        except OSError:
            continue
        fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
        p = int(entry.name)
        children.setdefault(int(fields.get("PPid", "0").strip() or 0), []).append(p)
        rss[p] = int(fields.get("VmRSS", "0 kB").split()[0]) if "VmRSS" in fields else 0
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0)
        todo += children.get(p, [])
    return total


def timed(cmd: list[str]) -> tuple[float, int, int]:
    """Wall seconds, peak tree RSS (MB) and exit code of a command."""
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    peak = 0
    while proc.poll() is None:
        peak = max(peak, tree_rss_kb(proc.pid))
        time.sleep(0.2)
    return time.perf_counter() - start, peak // 1024, proc.returncode


def start_dask(folder: Path, workers: int) -> tuple[str, list[subprocess.Popen]]:
    """A scheduler and ``workers`` one-thread workers on 127.0.0.1, as a user starts them by hand."""
    from tweenkit.cluster import tuning_environment

    dask = Path(sys.executable).with_name("dask")
    env = {**os.environ, **tuning_environment()}  # the settings docs/cluster.md gives for clusters started by hand
    file, quiet = folder / "scheduler.json", {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", file], **quiet
        )
    ]
    while not file.exists():
        time.sleep(0.2)
    procs += [
        subprocess.Popen([dask, "worker", "--scheduler-file", file, "--nthreads", "1", "--no-dashboard"], **quiet)
        for _ in range(workers)
    ]
    from distributed import Client

    address = json.loads(file.read_text())["address"]
    with Client(address) as client:
        client.wait_for_workers(workers)
    return address, procs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sample", type=int, default=30, help="files for the one-process-per-file loop")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", default=",".join(RUNS), help=f"which runs, in order (of {', '.join(RUNS)})")
    args = ap.parse_args()
    chosen = args.runs.split(",")
    if unknown := set(chosen) - set(RUNS):
        ap.error(f"unknown runs: {', '.join(sorted(unknown))}")
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "bandai"
        with zipfile.ZipFile(SHARED / "data" / "bandai-namco-motion-2.zip") as z:
            members = [m for m in z.namelist() if m.endswith(".bvh")]
            for m in members:
                (data / Path(m).name).parent.mkdir(parents=True, exist_ok=True)
                (data / Path(m).name).write_bytes(z.read(m))
        rows = []
        address, procs = start_dask(Path(tmp), args.jobs) if "dask-scheduler" in chosen else ("", [])
        try:
            for k, run in enumerate(chosen):
                extra = [a.format(jobs=args.jobs, address=address) for a in RUNS[run]]
                extra += [] if "--scheduler" in extra else ["--jobs", str(args.jobs)]
                secs, peak, rc = timed(
                    [
                        str(TWEENKIT),
                        "-q",
                        "complete",
                        str(data),
                        "-o",
                        str(Path(tmp) / f"out_{k}_{run}"),
                        *extra,
                        "--every",
                        "10",
                        "--summary",
                        str(Path(tmp) / "summary.json"),
                    ]
                )
                shown = " ".join(extra).replace(address, "ADDRESS") if address else " ".join(extra)
                rows.append((f"tweenkit complete FOLDER {shown}", len(members), secs, peak, rc))
        finally:
            for p in procs:
                p.terminate()
        sample = Path(tmp) / "sample"
        sample.mkdir()
        for f in sorted(data.glob("*.bvh"))[:: max(1, len(members) // args.sample)][: args.sample]:
            shutil.copy(f, sample / f.name)
        n = len(list(sample.glob("*.bvh")))
        env = {**os.environ, "TWEENKIT": str(TWEENKIT)}
        start = time.perf_counter()
        subprocess.run(
            ["bash", str(ROOT / "examples" / "batch_complete.sh"), str(sample), str(Path(tmp) / "loop"), "10", "slerp"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        loop = (time.perf_counter() - start) / n
    table = Table(title=f"Batch mode, Bandai-Namco ({len(members)} files), {os.cpu_count()} cores, {platform.machine()}")
    for col in ("run", "files", "seconds", "files/s", "peak RSS MB", "exit", "x the shell loop", "x the slerp run"):
        table.add_column(col, justify="right")
    slerp = rows[chosen.index("slerp")][2] if "slerp" in chosen else None  # rows are in the order of the runs
    for name, files, secs, peak, rc in rows:
        vs_slerp = f"{secs / slerp:.2f}x" if slerp else "-"
        table.add_row(
            name, str(files), f"{secs:.1f}", f"{files / secs:.1f}", str(peak), str(rc), f"{loop * files / secs:.1f}x", vs_slerp
        )
    table.add_row(
        f"examples/batch_complete.sh (slerp, {n} files, one process each)",
        str(n),
        f"{loop * n:.1f}",
        f"{1 / loop:.2f}",
        "-",
        "0",
        f"1x ({loop:.2f} s/file; {loop * len(members):.0f} s for all)",
        "-",
    )
    Console(width=160).print(table)


if __name__ == "__main__":
    main()
