"""The interface every in-betweening method implements."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tweenkit.clip import Skeleton


@dataclass
class Keyframes:
    """The known poses a method fills between.

    times : (K,) float64 seconds, strictly increasing.
    rotations : (K, J, 4) local quaternions; positions : (K, J, 3) local translations.
    """

    skeleton: Skeleton
    times: np.ndarray
    rotations: np.ndarray
    positions: np.ndarray


class Method(Protocol):
    """Fills the frames at ``times`` (T,) from ``keys``; returns rotations (T, J, 4), positions (T, J, 3).

    ``needs_lafan1`` says whether the method works on the LaFAN1 skeleton only (the
    pipeline then retargets there and back).
    """

    name: str
    needs_lafan1: bool

    def fill(self, keys: Keyframes, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


def segments(key_times: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each time, the index ``i`` of the key segment [i, i+1] it falls in and the blend weight in [0, 1].

    Times before the first key get (0, 0.0); after the last, (K-2, 1.0).
    """
    K = len(key_times)
    if K < 2:
        return np.zeros(len(times), dtype=np.int64), np.zeros(len(times))
    i = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, K - 2)
    t0, t1 = key_times[i], key_times[i + 1]
    return i, np.clip((times - t0) / (t1 - t0), 0.0, 1.0)
