"""The LaFAN1 benchmark (Harvey et al. 2020), as the paper's Table 1 reports it, on any dataset.

The protocol's windows and constants are in :mod:`tweenkit.tasks.protocol`; metrics are
taken over the transition frames only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tweenkit.core import metrics
from tweenkit.core.clip import forward_kinematics
from tweenkit.errors import UsageError
from tweenkit.methods import get_method
from tweenkit.methods.base import Keyframes
from tweenkit.tasks.datasets import open_dataset
from tweenkit.tasks.lafan1_cache import load_split
from tweenkit.tasks.protocol import (
    N_FUTURE,
    N_PAST,
    TEST_STEP,
    TEST_WINDOW,
    TRAIN_STEP,
    TRAIN_WINDOW,
    evaluation_windows,
    training_stats,
)
from tweenkit.version import __version__


@dataclass
class BenchmarkResult:
    dataset: str
    split_source: str
    lengths: list[int]
    methods: list[str]
    table: dict[str, dict[int, dict[str, float]]]  # method -> length -> metric -> value
    windows: dict[str, int] = field(default_factory=dict)
    clips: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "tweenkit_version": __version__,
            "dataset": self.dataset,
            "split": self.split_source,
            "protocol": {
                "test_window": TEST_WINDOW,
                "test_step": TEST_STEP,
                "train_window": TRAIN_WINDOW,
                "train_step": TRAIN_STEP,
                "n_past": N_PAST,
            },
            "clips": self.clips,
            "windows": self.windows,
            "lengths": self.lengths,
            "results": {m: {str(n): v for n, v in by_len.items()} for m, by_len in self.table.items()},
        }


def evaluate(
    method, rot: np.ndarray, pos: np.ndarray, n: int, mean: np.ndarray, std: np.ndarray, parents: np.ndarray
) -> dict[str, float]:
    """Metrics of ``method`` on windows (N, >= n + 20, J, ...) for transition length ``n``."""
    w = N_PAST + n + N_FUTURE
    rot, pos = rot[:, :w], pos[:, :w]
    known = np.r_[np.arange(N_PAST), np.arange(N_PAST + n, w)]
    trans = np.arange(N_PAST, N_PAST + n)
    p_rot, p_pos = fill_windows(method, rot, pos, known, trans)
    gt_grot, gt_gpos = forward_kinematics(rot[:, trans], pos[:, trans], parents)
    pr_grot, pr_gpos = forward_kinematics(p_rot, p_pos, parents)
    stats = metrics.PositionStats(mean, std, "train")
    return {
        "l2q": metrics.l2q(gt_grot, pr_grot),
        "l2p": metrics.l2p(gt_gpos, pr_gpos, stats),
        "npss": metrics.npss(gt_grot, pr_grot),
    }


def fill_windows(method, rot: np.ndarray, pos: np.ndarray, known: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames ``trans`` of each window filled from frames ``known`` (30 fps)."""
    if hasattr(method, "fill_batch"):
        return method.fill_batch(rot, pos, known, trans)
    N, W, J = rot.shape[:3]
    # Per-joint methods treat windows as extra joints: one vectorised call for all windows.
    k_rot = np.moveaxis(rot[:, known], 0, 1).reshape(len(known), N * J, 4)
    k_pos = np.moveaxis(pos[:, known], 0, 1).reshape(len(known), N * J, 3)
    keys = Keyframes(None, known / 30.0, k_rot, k_pos)
    r, p = method.fill(keys, trans / 30.0)
    return np.moveaxis(r.reshape(len(trans), N, J, 4), 1, 0), np.moveaxis(p.reshape(len(trans), N, J, 3), 1, 0)


def run_benchmark(
    data: str | Path,
    split: str | Path | None = None,
    methods: list[str] = ("zerovel", "slerp"),
    lengths: list[int] = (5, 15, 30, 45),
    checkpoint: str | Path | None = None,
    runtime: str = "onnx",
    progress: Callable[[str, int, int], None] | None = None,
    workers: int = 2,
) -> BenchmarkResult:
    """Run the benchmark; ``progress(stage, done, total)`` reports loading and evaluation."""
    for n in lengths:
        if n < 1 or n + N_PAST + N_FUTURE > TEST_WINDOW:
            raise UsageError(
                f"transition length {n} does not fit a {TEST_WINDOW}-frame window (1-{TEST_WINDOW - N_PAST - N_FUTURE})"
            )
    ms = [get_method(m, checkpoint, runtime) for m in methods]  # unknown names fail before any loading
    ds = open_dataset(data, split)
    train = load_split(ds, "train", workers, (lambda d, t: progress("train clips", d, t)) if progress else None)
    test = load_split(ds, "test", workers, (lambda d, t: progress("test clips", d, t)) if progress else None)
    parents = train.skeleton.parents
    te_rot, te_pos = evaluation_windows(test)
    if len(te_rot) == 0:
        raise UsageError(f"no test clip is longer than {TEST_WINDOW} frames: nothing to benchmark", data)
    if not any(len(r) > TRAIN_WINDOW for r in train.rotations):
        raise UsageError(f"no training clip is longer than {TRAIN_WINDOW} frames: no statistics", data)
    mean, std, n_train = training_stats(train)
    table: dict[str, dict[int, dict[str, float]]] = {}
    total = len(ms) * len(lengths)
    for i, m in enumerate(ms):
        table[m.name] = {}
        for j, n in enumerate(lengths):
            table[m.name][n] = evaluate(m, te_rot, te_pos, n, mean, std, parents)
            if progress:
                progress("evaluating", i * len(lengths) + j + 1, total)
    return BenchmarkResult(
        str(data),
        ds.split_source,
        list(lengths),
        [m.name for m in ms],
        table,
        windows={"train": n_train, "test": int(len(te_rot))},
        clips={"train": len(train.names), "test": len(test.names)},
    )
