"""What any doubt gate could reach on other studios' motion (issue #45): the truth picks, gap by gap.

A gate only chooses, per gap (and joint), between the network's answer and the curves it starts
from. Here the choice is made by the truth, for every gap between two keys: the best a gate of
that kind could ever do. For each clip of the studios-dev pack (``bench/twtr_studios.py``'s
clips) and keys every 5 / 10 / 15 / 30, the joint position error over the generated frames as a
share of cubic's, geometric means over the clips:

- ``twtr``: what ships (the gate of ``docs/rules/gate.txt``);
- ``ungated``: the network's one answer at the calibrated weight (``TwtrMethod(gate=False)``);
- ``best of cubic, twtr`` / ``best of cubic, ungated``: per gap, whichever is nearer the truth.

If the best of cubic and the ungated network is above a target, no gate reaches it: the network
itself must get better on that motion.

    .venv/bin/python bench/twtr_gate_bound.py [--checkpoint DIR] [--part dev|validation|all] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table
from twtr_studios import SPACINGS, geomean, pack_clips

from tweenkit.core.keys import KeySpec
from tweenkit.methods.twtr import TwtrMethod
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip

FILLS = ("cubic", "twtr", "ungated")


def frame_errors(done, truth_pos: np.ndarray) -> np.ndarray:
    """Each generated frame's mean joint position error (generated frames,)."""
    _, pos = done.clip.global_transforms()
    g = done.generated
    return np.linalg.norm(pos[g] - truth_pos[g], axis=-1).mean(axis=-1)


def per_gap_best(errors: dict[str, np.ndarray], generated: np.ndarray, pair: tuple[str, str]) -> float:
    """The mean error over the generated frames when each gap (a run of generated frames) takes
    whichever of ``pair`` is nearer the truth there."""
    gap = np.cumsum(np.diff(generated, prepend=generated[0] - 2) > 1)  # a new gap where frames skip a key
    per_gap = np.stack([np.bincount(gap, weights=errors[m]) for m in pair])  # (methods, gaps) summed errors
    return float(per_gap.min(axis=0).sum() / len(generated))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--frames", type=int, default=900, help="the first N frames of each clip at 30 fps")
    ap.add_argument("--part", choices=("dev", "validation", "all"), default="validation")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    gated = TwtrMethod.load(args.checkpoint)
    methods = {"cubic": None, "twtr": gated, "ungated": replace(gated, gate=False)}
    rows = []
    for name, source, kind, clip in pack_clips(args.part, args.frames):
        _, truth = clip.global_transforms()
        for every in SPACINGS:
            done = {
                m: complete_clip(clip, CompletionOptions(KeySpec(every=every), "cubic" if m == "cubic" else "twtr"), method=fill)
                for m, fill in methods.items()
            }
            generated = done["cubic"].generated
            errors = {m: frame_errors(d, truth) for m, d in done.items()}
            cubic = errors["cubic"].mean()
            if cubic <= 0:
                continue
            row = {"clip": name, "source": source, "kind": kind, "every": every}
            row |= {m: float(errors[m].mean() / cubic) for m in FILLS[1:]}
            row["best of cubic, twtr"] = per_gap_best(errors, generated, ("cubic", "twtr")) / cubic
            row["best of cubic, ungated"] = per_gap_best(errors, generated, ("cubic", "ungated")) / cubic
            rows.append(row)
    figures = [k for k in rows[0] if k not in ("clip", "source", "kind", "every")]
    table = Table(
        title=f"studios-dev ({args.part}), share of cubic's error, geometric mean of {len({r['clip'] for r in rows})} clips ({platform.machine()})"
    )
    table.add_column("group")
    for e in SPACINGS:
        table.add_column(f"every {e}: " + " / ".join(figures), justify="right")
    summary: dict = {}
    for group in ["all", *sorted({r["kind"] for r in rows})]:
        sel = [r for r in rows if group in ("all", r["kind"])]
        cells = []
        for e in SPACINGS:
            figs = {f: geomean([r[f] for r in sel if r["every"] == e]) for f in figures}
            summary.setdefault(group, {})[e] = figs
            cells.append(" / ".join(f"{v:.3f}" for v in figs.values()))
        table.add_row(group, *cells)
    Console(width=200).print(table)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "summary": summary}, indent=2))


if __name__ == "__main__":
    main()
