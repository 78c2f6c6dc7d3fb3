"""A dataset split retargeted onto the LaFAN1 skeleton, cached.

Every clip is retargeted onto LaFAN1 (an identity map for LaFAN1 itself), its local
quaternions made sign-continuous over time. Converted splits are cached as ``.npz`` under
``$TWEENKIT_CACHE`` (default ``~/.cache/tweenkit``), keyed by what the clips and the retarget
maps in use (the user's too) hold, not where they are or when they were written (a zip by its
members' CRCs, a folder by its files' sizes and times), and by the retargeting code itself. So a
second benchmark or training run starts at once, a fresh checkout or a dataset written again in
the same place converts nothing, and a change to any of them converts again. Of one dataset's
split the ``KEEP`` most recently used conversions stay (two versions side by side do not convert
each other's away); older ones are removed when a new one is written.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import zipfile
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

CACHE_VERSION = "5"
KEEP = 3  # conversions kept per dataset and split


def _convert(args: tuple[Dataset, str]) -> tuple[str, np.ndarray, np.ndarray]:
    dataset, name = args
    clip = dataset.read(name)
    lafan = retargeter_for(clip, path=name).to_lafan1(clip)
    return name, lafan.rotations.astype(np.float32), lafan.positions[:, 0].astype(np.float32)


def _cache_root() -> Path:
    return Path(os.environ.get("TWEENKIT_CACHE", Path.home() / ".cache" / "tweenkit"))


def _content(dataset: Dataset) -> list[str]:
    """What identifies the clips' contents: a zip's members by CRC and size (from its directory,
    nothing decompressed), a folder's clip files by size and modification time."""
    if dataset.root.is_file():
        with zipfile.ZipFile(dataset.root) as z:
            return [f"{i.filename}:{i.CRC}:{i.file_size}" for i in z.infolist()]
    return [f"{n}:{(st := Path(w).stat()).st_size}:{st.st_mtime_ns}" for n, w in sorted(dataset.entries.items())]


def _cache_stem(dataset: Dataset, split: str) -> str:
    """``lafan1-{split}-{dataset}``: the name every conversion of this dataset's split starts with."""
    return f"lafan1-{split}-{hashlib.sha1(str(dataset.root.resolve()).encode()).hexdigest()[:8]}"


def _cache_path(dataset: Dataset, split: str) -> Path:
    maps = hashlib.sha1(b"".join(m.name.encode() + m.read_bytes() for m in map_files())).hexdigest()
    code = hashlib.sha1(b"".join(p.read_bytes() for p in sorted(Path(retarget.__file__).parent.glob("*.py")))).hexdigest()
    key = "|".join([split, CACHE_VERSION, __version__, code, maps] + _content(dataset) + dataset.names(split))
    return _cache_root() / f"{_cache_stem(dataset, split)}-{hashlib.sha1(key.encode()).hexdigest()[:16]}.npz"


def _prune(dataset: Dataset, split: str) -> None:
    """All but the ``KEEP`` most recently used conversions of this dataset's split removed."""
    found = sorted(_cache_root().glob(f"{_cache_stem(dataset, split)}-*.npz"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
    for old in found[KEEP:]:
        old.unlink(missing_ok=True)


def load_split(dataset: Dataset, split: str, workers: int = 2, progress: Callable[[int, int], None] | None = None) -> LafanSet:
    """Every clip of ``split`` retargeted onto LaFAN1 (cached)."""
    names = dataset.names(split)
    cache = _cache_path(dataset, split)
    sk = Skeleton.lafan1()
    if cache.exists():
        with contextlib.suppress(OSError):  # its time marks it used (:func:`_prune`); a read-only cache still reads
            cache.touch()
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
    _prune(dataset, split)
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
