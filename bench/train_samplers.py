"""Seconds per training step with the batches drawn between steps and in worker processes.

Run: .venv/bin/python bench/train_samplers.py [--config configs/twtr_stage18.toml] [--steps 40]
     [--samplers 0,1,2] [--threads 2]
The Bandai-Namco train split and the varied pack's training takes (as ``tweenkit train`` with
that config loads them), the packaged model's weights, Adam at the config's learning rate; per
setting, ``--steps`` steps after 5 of warm-up (the workers' start and first batches), wall clock.
The first row (``samplers = 0``, what every run before this bench used) is the baseline.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from itertools import islice
from pathlib import Path

import torch
from rich.console import Console
from rich.table import Table

from tweenkit.model.checkpoint import DEFAULT_CHECKPOINT
from tweenkit.tasks import varied
from tweenkit.tasks.datasets import open_dataset
from tweenkit.tasks.lafan1_cache import load_split
from tweenkit.tasks.train import TrainConfig, _model_and_optimizer, batches, train_step

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"
WARM_UP = 5


def seconds_per_step(train_set, cfg: TrainConfig, steps: int) -> float:
    with tempfile.TemporaryDirectory() as fresh:  # an empty run folder: the packaged weights, nothing resumed
        model, opt, _, _ = _model_and_optimizer(cfg, Path(fresh), DEFAULT_CHECKPOINT, torch.device("cpu"))
    offsets = torch.as_tensor(train_set.skeleton.offsets, dtype=torch.float32)
    stream = batches(train_set, cfg, 11)
    for b in islice(stream, WARM_UP):
        train_step(model, model, opt, b, offsets, train_set.skeleton.parents, cfg.relative_loss)
    t = time.perf_counter()
    for b in islice(stream, steps):
        train_step(model, model, opt, b, offsets, train_set.skeleton.parents, cfg.relative_loss)
    return (time.perf_counter() - t) / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/twtr_stage18.toml")
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--samplers", default="0,1,2")
    ap.add_argument("--threads", type=int, default=2, help="the network's torch threads")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = TrainConfig.from_file(args.config)
    data = load_split(open_dataset(SHARED / "bandai-namco-motion-2.zip", SHARED / "bandai-namco-motion-2.split.json"), "train")
    if cfg.varied:
        data = data + varied.load(str(SHARED / "varied-motion.zip"), "train")
    table = Table(
        title=f"Training step, batch {cfg.batch} ({os.cpu_count()} cores, {platform.machine()}, {args.threads} torch threads)"
    )
    for col in ("samplers", "s / step", "over samplers = 0"):
        table.add_column(col, justify="right")
    base = None
    for n in (int(x) for x in args.samplers.split(",")):
        cfg.samplers = n
        s = seconds_per_step(data, cfg, args.steps)
        base = base or s
        table.add_row(str(n), f"{s:.3f}", f"{s / base:.2f}x")
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
