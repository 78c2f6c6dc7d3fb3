"""Can the network fit the corrections of windows it has seen? A fixed-batch probe (issue #23).

On the varied motion the packaged network gives a small share of the correction the cubic curves
need, in a nearly random direction, on training takes as on held-out ones
(``bench/twtr_corrections.py``). This asks whether it could give more: per category, a fixed batch
of training windows (keys every 15 network frames, the calibration's posture augmentation) is
trained on alone, with the training step (``tweenkit.tasks.train.train_step``, Adam; its loss without
``relative_loss``, which the packaged model was trained with), and
the correction figures are measured on that batch and on a batch of the category's validation
takes, before and after. Fitting the batch says the network and loss can commit to these motions;
the validation batch says how much of that carries to other takes. The packaged model is not changed.

With ``--takes 1,2,4,...`` it asks instead how that carrying grows with the data: per count k, the
packaged model is trained on fresh windows every step (the checkpoint's training augmentations) from
the category's first k training takes, and measured on the k takes, on the validation batch (the
same windows for every k) and on Bandai-Namco validation windows (what it costs the rest).
``--mixed`` trains on the checkpoint's mix of layouts instead of keys every 15 alone, ``--sparse-only`` on
that mix's sparse layouts alone (keys every 5-30 frames over 2-3 gaps), ``--lr-final`` decays the rate, ``--main-share``
draws that share of the windows from the Bandai-Namco train split, and ``--measure-every`` records the
validation figures along the way.

    .venv/bin/python bench/twtr_overfit.py [--categories salsa,martial] [--steps 300] [--windows 64] [--json out.json]
    .venv/bin/python bench/twtr_overfit.py --categories salsa --takes 1,2,4,9,18 --steps 800 --lr 5e-4
    .venv/bin/python bench/twtr_overfit.py --categories salsa --takes 18 --mixed --measure-every 200 --steps 800 --lr 5e-4
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table
from twtr_corrections import DEFAULT, SHARED, figures

from tweenkit.methods.twtr import TwtrMethod
from tweenkit.model import checkpoint
from tweenkit.model.augment import Augment
from tweenkit.model.data import LafanSet, LayoutMix, WindowSampler, sparse_layout
from tweenkit.retarget import skeleton_retargeter
from tweenkit.tasks import varied
from tweenkit.tasks.calibrate import answered_windows, posture_only
from tweenkit.tasks.datasets import open_dataset
from tweenkit.tasks.lafan1_cache import load_split
from tweenkit.tasks.train import TrainConfig, learning_rate, train_step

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


def first_takes(data: LafanSet, category: str, k: int) -> LafanSet:
    """The pieces of ``data``'s first ``k`` takes of ``category`` (names ``category/take#piece``)."""
    takes = sorted({n.split("#")[0] for n, g in zip(data.names, data.groups) if g == category})[:k]
    keep = [i for i, n in enumerate(data.names) if n.split("#")[0] in takes]
    return LafanSet(
        *([getattr(data, f)[i] for i in keep] for f in ("names", "rotations", "positions")),
        data.skeleton,
        [data.groups[i] for i in keep],
        [data.known[i] for i in keep],
    )


@dataclass(frozen=True)
class Recipe:
    """How :func:`probe_takes` trains: Adam at ``lr`` for ``steps`` steps of 64 windows; ``mixed``: on the
    checkpoint's training mix of layouts rather than keys every 15 alone (the measured layout);
    ``sparse_only``: on that mix's sparse layouts alone (keys every 5-30 frames, no transitions);
    ``main_share``: that share of the windows from the Bandai-Namco train split, as a mixed run keeps
    what it knows; ``relative``: the loss relative to the input curves' (``relative_loss``, as the
    packaged model was trained); ``measure_every``: the validation figures every so many steps too;
    ``lr_final``: a cosine decay of the rate to this over the steps, as training's (None: constant)."""

    steps: int
    lr: float
    mixed: bool = False
    sparse_only: bool = False
    main_share: float = 0.0
    relative: bool = False
    measure_every: int = 0
    lr_final: float | None = None


def probe_takes(
    parts: dict[str, LafanSet], category: str, k: int, seed: int, recipe: Recipe, folder: Path, tpose: np.ndarray
) -> dict:
    """Figures on the category's first ``k`` training takes (of ``parts["train"]``), its validation
    batch (of ``parts["val"]``) and Bandai-Namco validation windows (``parts["bandai"]``: what the
    rest costs) after training on them by ``recipe`` (Bandai-Namco's windows from ``parts["main"]``)."""
    model, info = checkpoint.load(folder)
    aug = posture_only(info, folder)
    shares = {c: float(c == category) for c in varied.CATEGORIES}
    layout = sparse_layout(GAP, 3)
    train_set = first_takes(parts["train"], category, k)
    main_share = recipe.main_share
    sources = {"main": main_share, category: 1.0 - main_share} if main_share else None
    sampled = parts["main"] + train_set if main_share else train_set
    trained = {name: tuple(v) if isinstance(v, list) else v for name, v in info["config"]["augment"].items()}
    mix = LayoutMix(0.0, 1.0, 0.0) if recipe.sparse_only else LayoutMix(**info["config"]["mix"]) if recipe.mixed else None
    sampler = WindowSampler(
        sampled,
        seed=seed,
        mix=mix,
        interpolation=model.config.interpolation,
        aug=Augment(**trained),
        tpose=tpose,
        shares=sources,
    )
    torch.manual_seed(seed)
    opt = torch.optim.Adam(model.parameters(), lr=recipe.lr)
    schedule = TrainConfig(steps=recipe.steps, lr=recipe.lr, lr_final=recipe.lr_final)
    offsets = torch.as_tensor(train_set.skeleton.offsets, dtype=torch.float32)
    started, loss, curve = time.time(), None, []
    for step in range(1, recipe.steps + 1):
        for group in opt.param_groups:
            group["lr"] = learning_rate(schedule, step - 1)
        batch = sampler.sample(64, None if mix else layout)
        loss, _ = train_step(model, model, opt, batch, offsets, train_set.skeleton.parents, recipe.relative)
        if recipe.measure_every and step % recipe.measure_every == 0 and step < recipe.steps:
            model.eval()
            b, q, p = answered_windows(TwtrMethod(model), parts["val"], layout, 128, 8, aug, tpose, shares)
            curve.append({"step": step} | figures(parts["val"], b, q, p))
    model.eval()
    method = TwtrMethod(model)
    out: dict = {
        "category": category,
        "takes": k,
        "seed": seed,
        "steps": recipe.steps,
        "layouts": "sparse" if recipe.sparse_only else "mix" if recipe.mixed else f"every {GAP}",
        "main_share": main_share,
        "relative_loss": recipe.relative,
        "lr_final": recipe.lr_final,
        "loss": loss,
        "seconds": round(time.time() - started, 1),
        "curve": curve,
    }
    for part, data, s, group in (
        ("train", train_set, 7, None),
        ("val", parts["val"], 8, shares),
        ("bandai", parts["bandai"], 9, None),
    ):
        out[part] = figures(data, *answered_windows(method, data, layout, 128, s, aug, tpose, group))
    return out


def takes_table(rows: list[dict], steps: int) -> Table:
    table = Table(title=f"Trained on k takes for {steps} steps, fresh windows ({platform.machine()})")
    for col in ("category", "takes", "seed", "layouts", "part", "size", "cosine", "error / curves'"):
        table.add_column(col, justify="left" if col in ("category", "layouts", "part") else "right")
    for r in rows:
        for part, label in (("train", "trained takes"), ("val", "validation"), ("bandai", "Bandai-Namco val")):
            f = r[part]
            table.add_row(
                r["category"],
                str(r["takes"]),
                str(r["seed"]),
                r["layouts"],
                label,
                *(f"{f[c]:.3f}" for c in ("size", "cosine", "error_ratio")),
            )
    return table


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(DEFAULT))
    ap.add_argument("--categories", default="salsa,martial")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--windows", type=int, default=64)
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--takes", default=None, help="counts of training takes, e.g. 1,2,4 (fresh windows)")
    ap.add_argument("--seeds", default="0", help="with --takes: seeds, e.g. 0,1")
    ap.add_argument("--mixed", action="store_true", help="with --takes: train on the checkpoint's mix of layouts")
    ap.add_argument("--sparse-only", action="store_true", help="with --takes: train on the mix's sparse layouts alone")
    ap.add_argument("--measure-every", type=int, default=0, help="with --takes: the validation figures every N steps too")
    ap.add_argument(
        "--main-share", type=float, default=0.0, help="with --takes: this share of the windows from Bandai-Namco train"
    )
    ap.add_argument("--relative", action="store_true", help="with --takes: the loss relative to the input curves'")
    ap.add_argument("--lr-final", type=float, default=None, help="with --takes: cosine decay of the rate to this")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    bandai = open_dataset(SHARED / "bandai-namco-motion-2.zip", SHARED / "bandai-namco-motion-2.split.json")
    bandai_val = load_split(bandai, "val")
    tpose = skeleton_retargeter(bandai_val.skeleton, "lafan1").t_rot
    if args.takes:
        folder, rows = Path(args.checkpoint), []
        recipe = Recipe(
            args.steps, args.lr, args.mixed, args.sparse_only, args.main_share, args.relative, args.measure_every, args.lr_final
        )
        parts = {part: varied.load(str(SHARED / "varied-motion.zip"), part) for part in ("train", "val")}
        parts["bandai"] = bandai_val
        if args.main_share:
            parts["main"] = load_split(bandai, "train")
        for c in args.categories.split(","):
            for k in (int(x) for x in args.takes.split(",")):
                for seed in (int(x) for x in args.seeds.split(",")):
                    rows.append(probe_takes(parts, c, k, seed, recipe, folder, tpose))
                    print(json.dumps(rows[-1], default=float), flush=True)
        Console(width=120).print(takes_table(rows, args.steps))
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=1, default=float))
        return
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
