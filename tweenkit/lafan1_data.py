"""Datasets on the LaFAN1 skeleton, and the windows of the LaFAN1 benchmark protocol.

Every clip is retargeted onto LaFAN1 (an identity map for LaFAN1 itself), its local
quaternions made sign-continuous over time. Converted splits are cached as ``.npz`` under
``$TWEENKIT_CACHE`` (default ``~/.cache/tweenkit``), keyed by the files and the code
version, so a second benchmark or training run starts at once.
"""
from __future__ import annotations

import hashlib
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from tweenkit import quat
from tweenkit.clip import Skeleton, forward_kinematics, inverse_kinematics
from tweenkit.datasets import Dataset

CACHE_VERSION = "2"


@dataclass
class LafanSet:
    """Clips on the LaFAN1 skeleton: lists of (T_i, 22, 4) rotations and (T_i, 22, 3) positions."""

    names: list[str]
    rotations: list[np.ndarray]
    positions: list[np.ndarray]
    skeleton: Skeleton


def _convert(args: tuple[Dataset, str]) -> tuple[str, np.ndarray, np.ndarray]:
    from tweenkit.retarget import retargeter_for

    dataset, name = args
    clip = dataset.read(name)
    lafan = retargeter_for(clip, path=name).to_lafan1(clip)
    return name, lafan.rotations.astype(np.float32), lafan.positions[:, 0].astype(np.float32)


def _cache_path(dataset: Dataset, split: str) -> Path:
    root = Path(os.environ.get("TWEENKIT_CACHE", Path.home() / ".cache" / "tweenkit"))
    st = dataset.root.stat()
    from tweenkit import __version__

    maps = sorted((Path(__file__).resolve().parents[1] / "retarget_maps").glob("*.toml"))
    key = "|".join([str(dataset.root.resolve()), str(st.st_size), str(st.st_mtime_ns), dataset.split_source, split, CACHE_VERSION, __version__]
                   + [f"{m.name}:{m.stat().st_mtime_ns}" for m in maps] + dataset.names(split))
    return root / f"lafan1-{split}-{hashlib.sha1(key.encode()).hexdigest()[:16]}.npz"


def load_split(dataset: Dataset, split: str, workers: int = 2, progress: Callable[[int, int], None] | None = None) -> LafanSet:
    """Every clip of ``split`` retargeted onto LaFAN1 (cached)."""
    names = dataset.names(split)
    cache = _cache_path(dataset, split)
    sk = Skeleton.lafan1()
    if cache.exists():
        data = np.load(cache)
        lengths = data["lengths"]
        cuts = np.cumsum(lengths)[:-1]
        rots = np.split(data["rotations"].astype(np.float64), cuts)
        roots = np.split(data["roots"].astype(np.float64), cuts)
        if progress:
            progress(len(names), len(names))
        return LafanSet(list(data["names"]), rots, [_positions(sk, r) for r in roots], sk)
    out: dict[str, tuple] = {}
    jobs = [(dataset, n) for n in names]
    if workers > 1 and len(jobs) > 8:
        with ProcessPoolExecutor(workers) as pool:
            for k, (n, r, p) in enumerate(pool.map(_convert, jobs, chunksize=8)):
                out[n] = (r, p)
                if progress:
                    progress(k + 1, len(jobs))
    else:
        for k, job in enumerate(jobs):
            n, r, p = _convert(job)
            out[n] = (r, p)
            if progress:
                progress(k + 1, len(jobs))
    rots = [out[n][0] for n in names]
    roots = [out[n][1] for n in names]
    cache.parent.mkdir(parents=True, exist_ok=True)
    tmp = cache.with_suffix(".tmp.npz")
    np.savez(tmp, names=np.array(names), lengths=np.array([len(r) for r in rots]), rotations=np.concatenate(rots), roots=np.concatenate(roots))
    os.replace(tmp, cache)
    return LafanSet(names, [r.astype(np.float64) for r in rots], [_positions(sk, r.astype(np.float64)) for r in roots], sk)


def _positions(sk: Skeleton, root: np.ndarray) -> np.ndarray:
    pos = np.broadcast_to(sk.offsets, (len(root), sk.num_joints, 3)).copy()
    pos[:, 0] = root
    return pos


def windows(data: LafanSet, length: int, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Sliding windows as the LaFAN1 code takes them (start i while i + length < T).

    Returns local rotations (N, length, J, 4) and positions (N, length, J, 3).
    """
    rots, poss = [], []
    for r, p in zip(data.rotations, data.positions):
        starts = np.arange(0, len(r) - length, step)
        if starts.size == 0:
            continue
        idx = starts[:, None] + np.arange(length)[None]
        rots.append(r[idx])
        poss.append(p[idx])
    if not rots:
        return np.zeros((0, length, data.skeleton.num_joints, 4)), np.zeros((0, length, data.skeleton.num_joints, 3))
    return np.concatenate(rots), np.concatenate(poss)


def center_and_face(rotations: np.ndarray, positions: np.ndarray, parents: np.ndarray, n_past: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Centre each window's root on XZ = 0 (mean over the window) and turn it about Y so
    the root faces +X at the last context frame (the LaFAN1 protocol)."""
    pos = positions.copy()
    xz = pos[:, :, 0, [0, 2]].mean(axis=1, keepdims=True)
    pos[:, :, 0, 0] -= xz[..., 0]
    pos[:, :, 0, 2] -= xz[..., 1]
    grot, gpos = forward_kinematics(rotations, pos, parents)
    key = grot[:, n_past - 1 : n_past, 0:1]  # (N, 1, 1, 4)
    forward = quat.rotate(key, np.array([0.0, 1.0, 0.0])) * np.array([1.0, 0.0, 1.0])
    forward /= np.maximum(np.linalg.norm(forward, axis=-1, keepdims=True), 1e-9)
    yrot = quat.between(np.broadcast_to(np.array([1.0, 0.0, 0.0]), forward.shape), forward)
    inv = quat.conj(yrot)
    lrot, lpos = inverse_kinematics(quat.mul(inv, grot), quat.rotate(inv, gpos), parents)
    lpos[:, :, 1:] = positions[:, :, 1:]
    return quat.make_continuous(lrot, axis=1), lpos


def position_stats(rotations: np.ndarray, positions: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-coordinate mean and std (J, 3) of global positions over all windows and frames."""
    _, gpos = forward_kinematics(rotations, positions, parents)
    flat = gpos.reshape(-1, gpos.shape[-2], 3)
    return flat.mean(axis=0), flat.std(axis=0)
