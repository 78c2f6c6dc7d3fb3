"""``tweenkit calibrate``: fit how much of TWTR's correction to keep for each gap length.

On validation windows of each layout (:mod:`tweenkit.model.correction`) and gap length, the
weight in 0, 0.1, ..., 1 is kept whose windows' mean global joint position errors (over the
unknown frames) have the lowest geometric mean: every window counts by its ratio, as clips do
in ``docs/benchmarks.md``, not by its size (a fast motion's large errors would otherwise
decide). The table is written into the checkpoint's ``config.json``. Where the network does not
beat its own input filling (short gaps between lone keys, where the cubic curves are nearly
right) the weight falls and the completion keeps the curves. With ``posture`` every window is
first given another carriage (:func:`tweenkit.model.augment.posture`, the checkpoint's own
training settings), as users' characters have (``docs/benchmarks.md``); with ``unfamiliar_share``
that share of them is also spliced and speed-warped (:func:`unfamiliar`), motion the network
has not seen, so the weights serve such motion too. With ``shares`` (group -> share, as
training's ``[sources]``) the windows come from each of the data's groups in that share: the
Bandai-Namco validation clips and the varied-motion pack's validation takes, by category
(:data:`VARIED_SHARES`); a joint a rig lacks counts in no window's error.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from tweenkit.atomic import write_json
from tweenkit.core.clip import forward_kinematics
from tweenkit.errors import UsageError
from tweenkit.methods.twtr import TwtrMethod
from tweenkit.model import checkpoint, correction
from tweenkit.model.augment import Augment
from tweenkit.model.data import Batch, LafanSet, WindowSampler, sparse_layout, transition_layout
from tweenkit.retarget import skeleton_retargeter

CONTEXT_GAPS = (1, 2, 3, 5, 7, 10, 15, 20, 30, 45, 60, 88)
SPARSE_GAPS = (2, 3, 5, 7, 10, 15, 20, 30)
STEPS = np.linspace(0.0, 1.0, 11)
VARIED_SHARES = {"main": 0.5, "idle": 0.1, "salsa": 0.1, "martial": 0.1, "indian": 0.1, "deepmimic": 0.1}


def _layout(name: str, gap: int) -> tuple[int, np.ndarray]:
    return transition_layout(gap) if name == "context" else sparse_layout(gap, 3)


def answered_windows(
    method: TwtrMethod,
    data: LafanSet,
    layout: tuple[int, np.ndarray],
    windows: int,
    seed: int,
    aug: Augment | None = None,
    tpose: np.ndarray | None = None,
    shares: dict[str, float] | None = None,
) -> tuple[Batch, np.ndarray, np.ndarray]:
    """``windows`` validation windows of ``layout`` and the network's whole answer for them
    (rotations, root); ``aug`` and the skeleton's canonical T-pose ``tpose``: the windows augmented
    first; ``shares``: each group of ``data`` in that share of the windows. The windows are in
    their canonical frame already, so the answer is too."""
    sampler = WindowSampler(data, seed=seed, interpolation=method.model.config.interpolation, aug=aug, tpose=tpose, shares=shares)
    batch = sampler.sample(windows, layout)
    q, p = method.predict(batch.gt_rot, batch.gt_root, batch.known, np.ones_like(batch.known))
    return batch, q, p


def blend_errors(data: LafanSet, batch: Batch, q: np.ndarray, p: np.ndarray, steps: np.ndarray = STEPS) -> np.ndarray:
    """(len(steps), B): each window's mean global joint position error over its unknown frames with
    the network's answer ``q, p`` kept at each weight in ``steps`` (0: the input curves, 1: the
    network). A joint the window's rig lacks (``Batch.joints``) is left out of its error."""
    w = batch.window
    unknown = ~batch.known
    offsets = np.broadcast_to(data.skeleton.offsets, q.shape[:-1] + (3,)).copy()
    offsets[:, :, 0] = batch.gt_root
    _, truth = forward_kinematics(batch.gt_rot, offsets, data.skeleton.parents)
    has = np.ones((len(q), q.shape[2]), dtype=bool) if batch.joints is None else batch.joints  # (B, J)
    per_window = []
    for a in steps:
        rot, root = correction.blend(w.rot, w.root, q, p, np.full(unknown.shape, a))
        offsets[:, :, 0] = root
        _, got = forward_kinematics(rot, offsets, data.skeleton.parents)
        e = (np.linalg.norm(got - truth, axis=-1) * has[:, None]).sum(-1) / has.sum(-1)[:, None]  # (B, T)
        per_window.append((e * unknown).sum(1) / unknown.sum(1))
    return np.array(per_window)


def best_weight(errors: np.ndarray) -> float:
    """The weight in STEPS whose windows' errors ``(len(STEPS), B)`` have the lowest geometric mean."""
    score = np.log(np.maximum(errors, 1e-3 * np.median(errors))).mean(1)
    return float(STEPS[int(np.argmin(score))])


def posture_only(info: dict, folder: Path) -> Augment:
    """The checkpoint's training posture settings, applied to every window and nothing else."""
    trained = info.get("config", {}).get("augment") or {}
    if not trained.get("posture"):
        raise UsageError("it was not trained with the posture augmentation, so --posture has no settings to use", folder)
    return Augment(mirror=0.0, retime=0.0, scale_root=0.0, posture=1.0, crouch=tuple(trained["crouch"]), jitter=trained["jitter"])


def unfamiliar(posture: Augment) -> Augment:
    """``posture``, and every window given another window's upper body and a speed that swings
    along it: motion the ten actions do not show, as users' clips (dances, fights) often are."""
    return replace(posture, retime=1.0, warp=1.0, splice=1.0)


def window_parts(
    info: dict, folder: Path, windows: int, posture: bool, unfamiliar_share: float
) -> list[tuple[int, Augment | None]]:
    """How the ``windows`` validation windows of each setting are made: (count, augmentation) per part,
    the unfamiliar share's last. Says what does not fit before any data is read."""
    if unfamiliar_share and not posture:
        raise UsageError("--unfamiliar needs --posture (its windows are given other postures too)", folder)
    if not posture:
        return [(windows, None)]
    aug = posture_only(info, folder)
    n = int(round(windows * unfamiliar_share))
    return [(count, a) for count, a in ((windows - n, aug), (n, unfamiliar(aug))) if count]


def calibrate(
    folder: str | Path,
    data: LafanSet,
    windows: int = 256,
    seed: int = 0,
    progress=None,
    posture: bool = False,
    unfamiliar_share: float = 0.0,
    shares: dict[str, float] | None = None,
) -> dict:
    """Fit the ``correction_weights`` table of the checkpoint in ``folder`` on ``data`` and write it
    there; with ``unfamiliar_share`` that share of the windows is made :func:`unfamiliar` (with
    ``posture``), with ``shares`` each of the data's groups gives that share of them."""
    folder = Path(folder)
    model, info = checkpoint.load(folder)
    if not folder.is_dir():
        raise UsageError("name the checkpoint's folder", folder)
    parts = window_parts(info, folder, windows, posture, unfamiliar_share)
    tpose = skeleton_retargeter(data.skeleton, "lafan1").t_rot if posture else None
    method = TwtrMethod(model)  # uncalibrated: the network's whole correction
    table = {}
    settings = [("context", g) for g in CONTEXT_GAPS] + [("sparse", g) for g in SPARSE_GAPS]
    for i, (name, gap) in enumerate(settings):
        table.setdefault(name, {"gap": [], "weight": []})
        table[name]["gap"].append(gap)
        errors = [
            blend_errors(data, *answered_windows(method, data, _layout(name, gap), n, seed + i + 1000 * k, a, tpose, shares))
            for k, (n, a) in enumerate(parts)
        ]
        table[name]["weight"].append(best_weight(np.concatenate(errors, axis=1)))
        if progress:
            progress(i + 1, len(settings))
    info["correction_weights"] = table
    info["calibration"] = {
        "windows": windows,
        "seed": seed,
        "clips": len(data.names),
        "posture": posture,
        "unfamiliar": sum(n for n, a in parts if a and a.splice) / windows,
        **({"sources": dict(shares)} if shares else {}),
    }
    write_json(info, folder / checkpoint.CONFIG)
    onnx = folder / checkpoint.ONNX
    if onnx.exists():  # the ONNX file carries the table too: one file is a whole model
        from tweenkit.model.export import update_metadata

        update_metadata(onnx, info)
    else:
        from tweenkit.model.export import export_onnx

        export_onnx(model, info, onnx)
    return table


def describe(table: dict) -> str:
    """One line: each layout's weights by gap length."""
    return "; ".join(f"{name}: " + ", ".join(f"{g}:{w:.1f}" for g, w in zip(t["gap"], t["weight"])) for name, t in table.items())
