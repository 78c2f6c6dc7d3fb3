"""Whole datasets written in LaFAN1's own layout, so research code for LaFAN1 runs on them."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tweenkit import formats
from tweenkit.core.clip import Clip
from tweenkit.core.meta import BvhLayout
from tweenkit.errors import TweenkitError, UsageError
from tweenkit.retarget import retargeter_for
from tweenkit.tasks.datasets import open_dataset

# LaFAN1's files: 6 channels on every joint, rotations Z Y X.
LAFAN1_CHANNELS = ["Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"]


def lafan1_file_name(clip_name: str, split: str, index: int) -> str:
    """``{action}_{subject}.bvh`` with one underscore: train spread over subject1-4, test as subject5."""
    action = clip_name.replace("_", "-")
    subject = 5 if split == "test" else 1 + index % 4
    return f"{action}_subject{subject}.bvh"


def as_lafan1_file(clip: Clip) -> Clip:
    """A LaFAN1 clip laid out as LaFAN1's BVH files are."""
    J = clip.skeleton.num_joints
    layout = BvhLayout([list(LAFAN1_CHANNELS) for _ in range(J)], f"{1.0 / clip.fps:.6f}")
    return clip.replace(meta=clip.meta.replace(bvh=layout))


def _export_one(job: tuple) -> tuple[str, str | None]:
    dataset, name, target, map_choice = job
    try:
        clip = dataset.read(name)
        formats.write(as_lafan1_file(retargeter_for(clip, map_choice, name).to_lafan1(clip)), target)
        return name, None
    except TweenkitError as e:
        return name, str(e)


def export_lafan1_layout(
    data: str | Path,
    out_dir: str | Path,
    split: str | Path | None = None,
    map_choice: str | None = None,
    workers: int = 2,
    force: bool = False,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict:
    """Retarget every clip of ``data`` and write it to ``out_dir`` as ``{action}_{subject}.bvh``."""
    ds = open_dataset(data, split)
    out = Path(out_dir)
    if out.exists() and any(out.iterdir()) and not force:
        raise UsageError("output folder is not empty (use --force)", out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    for part, names in ds.splits.items():
        for k, name in enumerate(names):
            jobs.append((ds, name, out / lafan1_file_name(name, part, k), map_choice))
    failed: dict[str, str] = {}
    with ProcessPoolExecutor(max(1, workers)) as pool:
        for k, (name, error) in enumerate(pool.map(_export_one, jobs, chunksize=16)):
            if error:
                failed[name] = error
            if progress:
                progress("clips", k + 1, len(jobs))
    return {"written": len(jobs) - len(failed), "failed": len(failed), "errors": failed}
