"""TWTR against SLERP and cubic on the held-out takes of the varied-motion pack, by category (issues #23, #45).

Each validation take of ``tweenkit.tasks.varied.split`` (whole takes, never trained on) is read at
its true rate, resampled to 30 fps, cut to its first ``--frames`` frames, and completed on its own
rig from keys every 5, 10, 15 and 30 frames by TWTR (the packaged model, or ``--checkpoint``) and
by SLERP. Per category and spacing: the geometric mean of TWTR's mean joint position error over
SLERP's, the runs TWTR loses, the runs where a foot goes lower between keys than the keys put
it, and how the self-check did: how many of the runs TWTR lost it warned on, and how many of
those it won it warned on anyway. On these dense takes the check compares with the takes' own
in-between frames; the last column is the estimate a key-only file gets instead (every other
key left out and filled, ``heldout_check``, which warns above ``ESTIMATE_MARGIN``), run on the
same keys. ``--split train`` measures the training takes instead (the first ``--takes`` of each
category): how far the network fits the motion it was taught, beside how far it carries.

    .venv/bin/python bench/twtr_varied.py [--checkpoint DIR] [--frames 900] [--split train --takes 6] [--json out.json]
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

from tweenkit.core.keys import KeySpec
from tweenkit.errors import RetargetError
from tweenkit.methods import get_method
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import ESTIMATE_MARGIN, complete_clip, heldout_check
from tweenkit.retarget import retargeter_for
from tweenkit.tasks import varied

ROOT = Path(__file__).resolve().parents[1]
PACK = ROOT.parent / "shared" / "data" / "varied-motion.zip"
SPACINGS = (5, 10, 15, 30)


def lowest_foot(clip, frames: np.ndarray, feet: list[int], up: int) -> float:
    _, pos = clip.frames(frames).global_transforms()
    return float(pos[:, feet, up].min())


def _warned(rows: list[dict], field: str, above: float) -> tuple[int, int]:
    """Of the runs a check warned on (its ratio above ``above``, as the pipeline's notes): how many
    TWTR lost, how many it won."""
    warned = [r for r in rows if (r[field] or 0.0) > above]
    return sum(r["twtr"] > r["slerp"] for r in warned), sum(r["twtr"] <= r["slerp"] for r in warned)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--frames", type=int, default=900, help="the first N frames of each take at 30 fps")
    ap.add_argument("--split", choices=("val", "train"), default="val", help="the held-out takes, or the training takes")
    ap.add_argument("--takes", type=int, default=None, help="at most this many takes of each category")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = []
    method = get_method("twtr", args.checkpoint)
    with zipfile.ZipFile(PACK) as pack:
        chosen = varied.split(varied.takes(pack))[args.split]
        if args.takes:
            chosen = [t for c in varied.CATEGORIES for t in [t for t in chosen if t.category == c][: args.takes]]
        for take in chosen:
            clip = varied.resampled(varied.read_take(pack, take), varied.RATE)
            clip = clip.frames(slice(0, args.frames))
            if clip.num_frames < 61:
                continue
            try:
                retargeter_for(clip)
            except RetargetError as e:  # a training take that starts lying down: no map is found by shape
                print(f"skipped {take.name}: {e.message[:80]}")
                continue
            for every in SPACINGS:
                twtr = complete_clip(clip, CompletionOptions(KeySpec(every=every), "twtr", checkpoint=args.checkpoint))
                slerp = complete_clip(clip, CompletionOptions(KeySpec(every=every), "slerp"))
                cubic = complete_clip(clip, CompletionOptions(KeySpec(every=every), "cubic"))
                joints, up = twtr.rig
                feet = [joints[n] for n in ("LeftFoot", "RightFoot") if n in joints]
                keys_low = lowest_foot(clip, twtr.key_frames, feet, up)
                keys = twtr.key_frames
                estimate = heldout_check(clip, keys, [method], retargeter_for(clip, None, frames=keys))
                rows.append(
                    {
                        "take": take.name,
                        "category": take.category,
                        "every": every,
                        "twtr": twtr.report.accuracy["position_error"],
                        "slerp": slerp.report.accuracy["position_error"],
                        "cubic": cubic.report.accuracy["position_error"],
                        "foot_below_keys_cm": keys_low - lowest_foot(twtr.clip, twtr.generated, feet, up),
                        "check_ratio": (twtr.report.heldout_check or {}).get("ratio"),
                        "estimate_ratio": (estimate or {}).get("ratio"),
                    }
                )
    table = Table(
        title=f"TWTR / SLERP on the varied-motion {'validation' if args.split == 'val' else 'training'} takes ({args.checkpoint or 'packaged model'}; {platform.machine()})"
    )
    for col in (
        "category",
        "takes",
        *[f"every {e}" for e in SPACINGS],
        *[f"/ cubic {e}" for e in SPACINGS],
        "runs lost",
        "foot below keys (runs > 0.5 cm)",
        "check warned: lost / won",
        "held-out estimate warned: lost / won",
    ):
        table.add_column(col, justify="right")
    summary = {}
    for category in varied.CATEGORIES:
        mine = [r for r in rows if r["category"] == category]
        if not mine:
            continue
        ratios = {e: float(np.exp(np.mean([np.log(r["twtr"] / r["slerp"]) for r in mine if r["every"] == e]))) for e in SPACINGS}
        to_cubic = {
            e: float(np.exp(np.mean([np.log(r["twtr"] / r["cubic"]) for r in mine if r["every"] == e]))) for e in SPACINGS
        }
        lost = sum(r["twtr"] > r["slerp"] for r in mine)
        sunk = sum(r["foot_below_keys_cm"] > 0.5 for r in mine)
        caught, wolf = _warned(mine, "check_ratio", 1.0)
        est_caught, est_wolf = _warned(mine, "estimate_ratio", ESTIMATE_MARGIN)
        summary[category] = {
            "ratios": ratios,
            "to_cubic": to_cubic,
            "lost": lost,
            "runs": len(mine),
            "foot_below_keys": sunk,
            "check_caught": caught,
            "check_false": wolf,
            "estimate_caught": est_caught,
            "estimate_false": est_wolf,
        }
        table.add_row(
            category,
            str(len({r["take"] for r in mine})),
            *[f"{ratios[e]:.3f}" for e in SPACINGS],
            *[f"{to_cubic[e]:.3f}" for e in SPACINGS],
            f"{lost} / {len(mine)}",
            f"{sunk} / {len(mine)}",
            f"{caught} of {lost} / {wolf} of {len(mine) - lost}",
            f"{est_caught} of {lost} / {est_wolf} of {len(mine) - lost}",
        )
    Console(width=160).print(table)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
