"""A dataset split retargeted onto the LaFAN1 skeleton, cached.

Every clip is retargeted onto LaFAN1 (an identity map for LaFAN1 itself), its local
quaternions made sign-continuous over time. Converted splits are cached as ``.npz`` under
``$TWEENKIT_CACHE`` (default ``~/.cache/tweenkit``), keyed by the files, the retarget maps
in use (the user's too) and the retargeting code itself, so a second benchmark or training
run starts at once and a change to either converts again.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from tweenkit import retarget
from tweenkit.atomic import atomic_path
from tweenkit.core.clip import Skeleton
from tweenkit.model.data import LafanSet
from tweenkit.retarget import map_files, retargeter_for
from tweenkit.tasks.datasets import Dataset
from tweenkit.version import __version__

CACHE_VERSION = "4"


def _convert(args: tuple[Dataset, str]) -> tuple[str, np.ndarray, np.ndarray]:
    dataset, name = args
    clip = dataset.read(name)
    lafan = retargeter_for(clip, path=name).to_lafan1(clip)
    return name, lafan.rotations.astype(np.float32), lafan.positions[:, 0].astype(np.float32)


def _cache_path(dataset: Dataset, split: str) -> Path:
    root = Path(os.environ.get("TWEENKIT_CACHE", Path.home() / ".cache" / "tweenkit"))
    st = dataset.root.stat()
    maps = [f"{m.resolve()}:{m.stat().st_mtime_ns}" for m in map_files()]
    code = hashlib.sha1(b"".join(p.read_bytes() for p in sorted(Path(retarget.__file__).parent.glob("*.py")))).hexdigest()
    key = "|".join(
        [
            str(dataset.root.resolve()),
            str(st.st_size),
            str(st.st_mtime_ns),
            dataset.split_source,
            split,
            CACHE_VERSION,
            __version__,
            code,
        ]
        + maps
        + dataset.names(split)
    )
    return root / f"lafan1-{split}-{hashlib.sha1(key.encode()).hexdigest()[:16]}.npz"


def load_split(dataset: Dataset, split: str, workers: int = 2, progress: Callable[[int, int], None] | None = None) -> LafanSet:
    """Every clip of ``split`` retargeted onto LaFAN1 (cached)."""
    names = dataset.names(split)
    cache = _cache_path(dataset, split)
    sk = Skeleton.lafan1()
    if cache.exists():
        data = np.load(cache)
        cuts = np.cumsum(data["lengths"])[:-1]
        rots = np.split(data["rotations"], cuts)
        roots = np.split(data["roots"], cuts)
        if progress:
            progress(len(names), len(names))
        return lafan_set(list(data["names"]), rots, roots, sk)
    out: dict[str, tuple] = {}
    jobs = [(dataset, n) for n in names]
    for k, (n, r, p) in enumerate(_converted(jobs, workers)):
        out[n] = (r, p)
        if progress:
            progress(k + 1, len(jobs))
    rots = [out[n][0] for n in names]
    roots = [out[n][1] for n in names]
    with atomic_path(cache, suffix=".npz") as tmp:
        np.savez(
            tmp,
            names=np.array(names),
            lengths=np.array([len(r) for r in rots]),
            rotations=np.concatenate(rots),
            roots=np.concatenate(roots),
        )
    return lafan_set(names, rots, roots, sk)


def _converted(jobs: list[tuple[Dataset, str]], workers: int):
    """Each job's conversion, in order, in a process pool when there are enough of them."""
    if workers > 1 and len(jobs) > 8:
        with ProcessPoolExecutor(workers) as pool:
            yield from pool.map(_convert, jobs, chunksize=8)
    else:
        yield from map(_convert, jobs)


def lafan_set(names: list[str], rots: list[np.ndarray], roots: list[np.ndarray], sk: Skeleton) -> LafanSet:
    """Rotations and root paths as a :class:`LafanSet` (float64; every other joint at its offset)."""
    return LafanSet(names, [r.astype(np.float64) for r in rots], [_positions(sk, r.astype(np.float64)) for r in roots], sk)


def _positions(sk: Skeleton, root: np.ndarray) -> np.ndarray:
    pos = np.broadcast_to(sk.offsets, (len(root), sk.num_joints, 3)).copy()
    pos[:, 0] = root
    return pos
