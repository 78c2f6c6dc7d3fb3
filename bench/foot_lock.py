"""What ``--foot-lock`` does to SLERP's and TWTR's in-betweens: position error, foot sliding and jerk
with the lock over without it, on Bandai-Namco val clips (where its thresholds were chosen) or on
the shared BVH characters (at 30 fps, as in ``bench/twtr_assets.py``).

    .venv/bin/python bench/foot_lock.py [--clips val|assets] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import zipfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table
from twtr_assets import SPACINGS, clips_at_30_fps

from tweenkit.core.keys import KeySpec
from tweenkit.formats.bvh import parse_bvh
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


FIGURES = {
    "error": lambda r: r["position_error"],
    "sliding": lambda r: r["checks"]["foot_sliding"],
    "jerk": lambda r: r["checks"]["jerk"],
}


def val_clips(step: int = 12):
    """Every ``step``-th Bandai-Namco val clip: (name, clip)."""
    names = json.loads((SHARED / "data" / "bandai-namco-motion-2.split.json").read_text())["clips"]["val"][::step]
    with zipfile.ZipFile(SHARED / "data" / "bandai-namco-motion-2.zip") as z:
        for name in names:
            yield name, parse_bvh(z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{name}.bvh").decode(), name)


def geomean_ratio(sel: list[dict], figure: str) -> float:
    """Geometric mean over ``sel`` of the locked figure over the plain one (runs where either is 0 left out)."""
    r = [
        row[f"{figure}_locked"] / row[f"{figure}_plain"]
        for row in sel
        if row[f"{figure}_locked"] > 0 and row[f"{figure}_plain"] > 0
    ]
    return float(np.exp(np.mean(np.log(r)))) if r else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clips", choices=("val", "assets"), default="val")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    clips = val_clips() if args.clips == "val" else ((n, c) for n, _, c in clips_at_30_fps(SHARED / "assets" / "bvh"))
    rows = []
    for name, clip in clips:
        size = float(np.ptp(clip.global_transforms()[1].reshape(-1, 3), axis=0).max())
        for every in SPACINGS:
            for method in ("slerp", "twtr"):
                plain, locked = (
                    complete_clip(clip, CompletionOptions(KeySpec(every=every), method, foot_lock=lock)).report.to_json()
                    for lock in (False, True)
                )
                if (
                    method == "slerp" and plain["position_error"] < 1e-3 * size
                ):  # the frames between keys already are a SLERP of them
                    break
                rows.append(
                    {
                        "clip": name,
                        "every": every,
                        "method": method,
                        "frames_changed": locked.get("foot_lock", {}).get("frames_changed", 0),
                        **{f"{k}_plain": f(plain) for k, f in FIGURES.items()},
                        **{f"{k}_locked": f(locked) for k, f in FIGURES.items()},
                    }
                )
    table = Table(title=f"--foot-lock over no lock, geometric means, {args.clips} clips ({platform.machine()}, {len(rows)} runs)")
    for col in ("method", "keys every", "error", "sliding", "jerk", "error worse in"):
        table.add_column(col, justify="right")
    summary = {}
    for method in ("slerp", "twtr"):
        for every in (*SPACINGS, "all"):
            sel = [r for r in rows if r["method"] == method and every in ("all", r["every"])]
            ratios = {k: geomean_ratio(sel, k) for k in FIGURES}
            worse = sum(r["error_locked"] > r["error_plain"] for r in sel)
            summary[f"{method} {every}"] = {**ratios, "error_worse": worse, "runs": len(sel)}
            table.add_row(method, str(every), *(f"{ratios[k]:.3f}" for k in FIGURES), f"{worse} of {len(sel)}")
    Console().print(table)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
