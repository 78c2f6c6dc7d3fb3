"""How much of the needed correction the network gives, by source, on training and validation windows (issue #23).

TWTR corrects the cubic curves it is given. On each window's unknown frames the *needed* correction of
a joint is the turn from the curve's local rotation to the truth's, the network's the turn from the
curve to its answer (both as rotation vectors). Per source (the Bandai-Namco split, each category of
the varied-motion pack) and part (training / validation windows), at keys every 15 and 30 network
frames (the calibration's sparse layouts, each window given another posture as ``calibrate --posture``
does; the network's whole correction, its stillness rule included, no calibration table):

* the mean size of the needed correction and of the network's (degrees), and their ratio;
* the cosine between them (summed over joints and frames): 1 where the network turns the right way;
* the network's mean joint position error over the curves' (geometric mean over windows).

A network that has learnt a motion gives a good part of the needed size in the right direction; one
that has not gives little (the loss's best answer when it cannot tell the direction) and near-zero
cosine, on training windows as on held-out ones.

    .venv/bin/python bench/twtr_corrections.py [--checkpoint DIR] [--windows 128] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit.core import quat
from tweenkit.methods.twtr import TwtrMethod
from tweenkit.model import checkpoint
from tweenkit.model.data import LafanSet, sparse_layout
from tweenkit.retarget import skeleton_retargeter
from tweenkit.tasks import varied
from tweenkit.tasks.calibrate import answered_windows, blend_errors, posture_only
from tweenkit.tasks.datasets import open_dataset
from tweenkit.tasks.lafan1_cache import load_split

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
DEFAULT = Path(__file__).resolve().parents[1] / "tweenkit" / "data" / "twtr_default"
GAPS = (15, 30)


def turn(curve: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Rotation vectors (radians) taking ``curve`` to ``rot``, (..., 3)."""
    d = quat.mul(quat.conj(curve), rot)
    d = d * np.where(d[..., :1] < 0.0, -1.0, 1.0)
    angle = 2.0 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), d[..., 0])
    axis = d[..., 1:] / np.maximum(np.linalg.norm(d[..., 1:], axis=-1, keepdims=True), 1e-12)
    return axis * angle[..., None]


def measure(method: TwtrMethod, data: LafanSet, gap: int, windows: int, seed: int, aug, tpose, shares) -> dict:
    """The row's figures on ``windows`` windows of ``data`` (``shares``: one group of it)."""
    return figures(data, *answered_windows(method, data, sparse_layout(gap, 3), windows, seed, aug, tpose, shares))


def figures(data: LafanSet, b, q: np.ndarray, p: np.ndarray) -> dict:
    """The figures of the network's answer ``q, p`` on the windows of batch ``b``."""
    has = np.ones((len(q), q.shape[2]), dtype=bool) if b.joints is None else b.joints
    at = ~b.known[:, :, None] & has[:, None, :]
    need, got = turn(b.window.rot, b.gt_rot)[at], turn(b.window.rot, q)[at]
    curves, network = np.log(np.maximum(blend_errors(data, b, q, p, np.array([0.0, 1.0])), 1e-6))
    needed, given = np.degrees(np.linalg.norm(need, axis=-1)).mean(), np.degrees(np.linalg.norm(got, axis=-1)).mean()
    cosine = (need * got).sum() / max(np.sqrt((need**2).sum() * (got**2).sum()), 1e-12)
    return {
        "needed_deg": needed,
        "given_deg": given,
        "size": given / needed,
        "cosine": cosine,
        "error_ratio": np.exp((network - curves).mean()),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(DEFAULT))
    ap.add_argument("--windows", type=int, default=128, help="windows per source, part and spacing")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    folder = Path(args.checkpoint)
    model, info = checkpoint.load(folder)
    method = TwtrMethod(model)  # uncalibrated: the network's whole correction
    aug = posture_only(info, folder)
    bandai = open_dataset(SHARED / "bandai-namco-motion-2.zip", SHARED / "bandai-namco-motion-2.split.json")
    cats = list(varied.CATEGORIES)
    table = Table(title=f"TWTR's corrections against the needed ones ({folder.name}; {platform.machine()})")
    for col in ("source", "part", "keys every", "needed deg", "given deg", "size", "cosine", "error / curves'"):
        table.add_column(col, justify="left" if col in ("source", "part") else "right")
    rows = []
    for part in ("train", "val"):
        main_set, pack = load_split(bandai, part), varied.load(str(SHARED / "varied-motion.zip"), part)
        tpose = skeleton_retargeter(main_set.skeleton, "lafan1").t_rot
        for k, source in enumerate(["bandai-namco", *cats]):
            data = main_set if source == "bandai-namco" else pack
            shares = None if source == "bandai-namco" else {c: float(c == source) for c in cats}
            for gap in GAPS:
                r = {"source": source, "part": part, "every": gap}
                r |= measure(method, data, gap, args.windows, 100 * k + gap, aug, tpose, shares)
                rows.append(r)
                table.add_row(
                    source,
                    part,
                    str(gap),
                    *(f"{r[c]:.2f}" for c in ("needed_deg", "given_deg")),
                    *(f"{r[c]:.3f}" for c in ("size", "cosine", "error_ratio")),
                )
    Console(width=150).print(table)
    if args.json:
        Path(args.json).write_text(json.dumps({"checkpoint": str(folder), "rows": rows}, indent=1, default=float))


if __name__ == "__main__":
    main()
