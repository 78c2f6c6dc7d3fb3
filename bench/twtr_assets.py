"""TWTR against SLERP on other people's characters: every shared humanoid BVH asset a map fits.

Each clip is first resampled to 30 fps (SLERP through every frame, as `complete --method slerp
--fps 30` does), kept when it has at least 60 frames, then completed from keys every 5, 10,
15 and 30 frames on its own skeleton by TWTR (which retargets to LaFAN1 and back), by SLERP,
the ratio's baseline, and by the cubic baseline, the curves TWTR's input is filled with (so
the table shows what the network adds to them), by ``--method auto`` (whichever of the three
fills the clip's held-out keys best), and by TWTR and SLERP with ``--foot-lock``, summarised.
Figures are the report's: ``position_error`` (mean joint position error over the generated
frames, the clip's units) and ``checks.foot_sliding``. None of these files is used in training.

    .venv/bin/python bench/twtr_assets.py [--checkpoint DIR] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit import formats
from tweenkit.core.keys import KeySpec
from tweenkit.errors import RetargetError
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip
from tweenkit.retarget import skeleton_retargeter

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


SPACINGS = (5, 10, 15, 30)
MIN_FRAMES = 60


def clips_at_30_fps(folder: Path):
    """(name, map, clip at 30 fps) for every BVH file a map fits, long enough."""
    for path in sorted(folder.glob("*.bvh")):
        clip = formats.read(path)
        try:
            rmap = skeleton_retargeter(clip.skeleton).map.name
        except RetargetError:
            continue
        if abs(clip.fps - 30.0) > 1e-3:
            clip = complete_clip(clip, CompletionOptions(KeySpec(), "slerp", fps=30.0), exact_key_times=False).clip
        if clip.num_frames >= MIN_FRAMES:
            yield path.stem, rmap, clip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    runs = {m: (m, False) for m in ("twtr", "slerp", "cubic", "auto")} | {
        "twtr_lock": ("twtr", True),
        "slerp_lock": ("slerp", True),
    }
    rows = []
    for name, rmap, clip in clips_at_30_fps(SHARED / "assets" / "bvh"):
        size = float(np.ptp(clip.global_transforms()[1].reshape(-1, 3), axis=0).max())
        for every in SPACINGS:
            reps = {
                run: complete_clip(
                    clip, CompletionOptions(KeySpec(every=every), m, foot_lock=lock, checkpoint=args.checkpoint)
                ).report.to_json()
                for run, (m, lock) in runs.items()
            }
            rows.append(
                {
                    "clip": name,
                    "map": rmap,
                    "frames": clip.num_frames,
                    "every": every,
                    "size": size,
                    "auto_chose": reps["auto"]["method"],
                    **{f"error_{m}": r["position_error"] for m, r in reps.items()},
                    **{f"sliding_{m}": r["checks"]["foot_sliding"] for m, r in reps.items()},
                }
            )
    table = Table(title=f"TWTR vs SLERP on the shared BVH characters at 30 fps ({platform.machine()}, {len(rows)} runs)")
    for col in (
        "clip",
        "map",
        "frames",
        "every",
        "error twtr",
        "error slerp",
        "ratio",
        "cubic / slerp",
        "locked / slerp",
        "sliding twtr",
        "sliding slerp",
        "sliding cubic",
        "sliding twtr locked",
        "sliding slerp locked",
    ):
        table.add_column(col, justify="right")
    # The frames between keys already a SLERP of them (an "edited keyframes" file): nothing to judge.
    excluded = sorted({(r["clip"], r["every"]) for r in rows if r["error_slerp"] < 1e-3 * r["size"]})
    rows = [r for r in rows if (r["clip"], r["every"]) not in excluded]
    for r in rows:
        r["ratio"], r["cubic_ratio"], r["lock_ratio"] = (
            r[f"error_{m}"] / r["error_slerp"] for m in ("twtr", "cubic", "twtr_lock")
        )
        table.add_row(
            r["clip"][:34],
            r["map"],
            str(r["frames"]),
            str(r["every"]),
            f"{r['error_twtr']:.3g}",
            f"{r['error_slerp']:.3g}",
            f"{r['ratio']:.2f}",
            f"{r['cubic_ratio']:.2f}",
            f"{r['lock_ratio']:.2f}",
            *(f"{r[f'sliding_{m}']:.3g}" for m in ("twtr", "slerp", "cubic", "twtr_lock", "slerp_lock")),
        )
    Console(width=160).print(table)
    ratios = np.array([r["ratio"] for r in rows])
    summary = {
        "runs": len(rows),
        "clips": len({r["clip"] for r in rows}),
        "excluded (SLERP error < 0.1% of the size)": excluded,
        "geomean_ratio": float(np.exp(np.log(ratios).mean())),
        "geomean_cubic_ratio": float(np.exp(np.log([r["cubic_ratio"] for r in rows]).mean())),
        "twtr_better": int((ratios < 1).sum()),
        "sliding_no_worse": int(sum(r["sliding_twtr"] <= r["sliding_slerp"] for r in rows)),
        "geomean_sliding_ratio": float(np.exp(np.mean([np.log(r["sliding_twtr"] / r["sliding_slerp"]) for r in rows]))),
        "geomean_sliding_cubic_ratio": float(np.exp(np.mean([np.log(r["sliding_cubic"] / r["sliding_slerp"]) for r in rows]))),
        "geomean_by_spacing": {e: float(np.exp(np.log([r["ratio"] for r in rows if r["every"] == e]).mean())) for e in SPACINGS},
        "geomean_auto_ratio": float(np.exp(np.mean([np.log(r["error_auto"] / r["error_slerp"]) for r in rows]))),
        "auto_better_or_even": int(sum(r["error_auto"] <= r["error_slerp"] * 1.0001 for r in rows)),
        "auto_chose": {m: sum(r["auto_chose"] == m for r in rows) for m in ("twtr", "cubic", "slerp")},
        "geomean_lock_ratio": float(np.exp(np.log([r["lock_ratio"] for r in rows]).mean())),
        "lock_better": int(sum(r["lock_ratio"] < 1 for r in rows)),
        "lock_sliding_no_worse": int(sum(r["sliding_twtr_lock"] <= r["sliding_slerp"] for r in rows)),
        "lock_sliding_no_worse_than_slerp_locked": int(sum(r["sliding_twtr_lock"] <= r["sliding_slerp_lock"] for r in rows)),
        "geomean_lock_sliding_ratio (runs where it is not 0)": float(
            np.exp(np.mean([np.log(r["sliding_twtr_lock"] / r["sliding_slerp"]) for r in rows if r["sliding_twtr_lock"] > 0]))
        ),
        "geomean_slerp_lock_error_ratio": float(
            np.exp(np.mean([np.log(r["error_slerp_lock"] / r["error_slerp"]) for r in rows]))
        ),
    }
    Console().print(summary)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
