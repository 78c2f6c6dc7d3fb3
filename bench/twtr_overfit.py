"""Can the network fit the corrections of windows it has seen? A fixed-batch probe (issue #23).

On the varied motion the packaged network gives a small share of the correction the cubic curves
need, in a nearly random direction, on training takes as on held-out ones
(``bench/twtr_corrections.py``). This asks whether it could give more: per category, a fixed batch
of training windows (keys every 15 network frames, the calibration's posture augmentation) is
trained on alone, with the training loss and step (``tweenkit.tasks.train.train_step``, Adam), and
the correction figures are measured on that batch and on a batch of the category's validation
takes, before and after. Fitting the batch says the network and loss can commit to these motions;
the validation batch says how much of that carries to other takes. The packaged model is not changed.

    .venv/bin/python bench/twtr_overfit.py [--categories salsa,martial] [--steps 300] [--windows 64] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table
from twtr_corrections import DEFAULT, SHARED, figures

from tweenkit.methods.twtr import TwtrMethod
from tweenkit.model import checkpoint
from tweenkit.model.data import sparse_layout
from tweenkit.retarget import skeleton_retargeter
from tweenkit.tasks import varied
from tweenkit.tasks.calibrate import answered_windows, posture_only
from tweenkit.tasks.datasets import open_dataset
from tweenkit.tasks.lafan1_cache import load_split
from tweenkit.tasks.train import train_step

GAP = 15


def probe(category: str, steps: int, windows: int, lr: float, folder: Path, tpose: np.ndarray) -> dict:
    """Figures on the fixed training batch and the validation batch of ``category``, before and after."""
    model, info = checkpoint.load(folder)
    aug = posture_only(info, folder)
    shares = {c: float(c == category) for c in varied.CATEGORIES}
    layout = sparse_layout(GAP, 3)
    parts = {part: varied.load(str(SHARED / "varied-motion.zip"), part) for part in ("train", "val")}
    batches = {}
    out: dict = {"category": category, "steps": steps, "windows": windows}
    for part, seed in (("train", 7), ("val", 8)):
        b, q, p = answered_windows(TwtrMethod(model), parts[part], layout, windows, seed, aug, tpose, shares)
        batches[part] = b
        out[f"{part} before"] = figures(parts[part], b, q, p)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    offsets = torch.as_tensor(parts["train"].skeleton.offsets, dtype=torch.float32)
    started = time.time()
    for _ in range(steps):
        out["loss"], _ = train_step(model, model, opt, batches["train"], offsets, parts["train"].skeleton.parents)
    out["seconds"] = round(time.time() - started, 1)
    model.eval()
    method = TwtrMethod(model)
    for part, b in batches.items():
        q, p = method.predict(b.gt_rot, b.gt_root, b.known, np.ones_like(b.known))
        out[f"{part} after"] = figures(parts[part], b, q, p)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(DEFAULT))
    ap.add_argument("--categories", default="salsa,martial")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--windows", type=int, default=64)
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    bandai = open_dataset(SHARED / "bandai-namco-motion-2.zip", SHARED / "bandai-namco-motion-2.split.json")
    tpose = skeleton_retargeter(load_split(bandai, "val").skeleton, "lafan1").t_rot
    rows = [probe(c, args.steps, args.windows, args.lr, Path(args.checkpoint), tpose) for c in args.categories.split(",")]
    table = Table(title=f"Fitting a fixed batch of {args.windows} windows for {args.steps} steps ({platform.machine()})")
    for col in ("category", "windows", "when", "size", "cosine", "error / curves'"):
        table.add_column(col, justify="left" if col in ("category", "windows", "when") else "right")
    for r in rows:
        for part in ("train", "val"):
            for when in ("before", "after"):
                f = r[f"{part} {when}"]
                table.add_row(
                    r["category"],
                    "fitted" if part == "train" else "validation",
                    when,
                    *(f"{f[c]:.3f}" for c in ("size", "cosine", "error_ratio")),
                )
    Console(width=120).print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))


if __name__ == "__main__":
    main()
