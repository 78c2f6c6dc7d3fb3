"""Where output times fall among key times: the one segment search every module shares."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

BLOCK_FRAMES = 1024  # frames a long clip is worked on at a time, so temporaries stay a few MB


def blocks(n: int, size: int | None = None) -> Iterator[slice]:
    """Slices covering ``range(n)`` in consecutive blocks of ``size`` frames (default BLOCK_FRAMES)."""
    size = size or BLOCK_FRAMES
    for start in range(0, n, size):
        yield slice(start, min(start + size, n))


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


def key_output_frames(key_times: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Nearest output frame of each key time (``times`` sorted)."""
    right = np.clip(np.searchsorted(times, key_times), 0, len(times) - 1)
    left = np.clip(right - 1, 0, len(times) - 1)
    return np.where(np.abs(times[left] - key_times) <= np.abs(times[right] - key_times), left, right)


class BetweenKeys:
    """Values linearly interpolated between keys, worked out only for the frames asked for (a long
    clip's per-frame array is never made whole unless asked): ``obj[frames]`` or ``np.asarray(obj)``.

    values : (K, ...) at ``key_times`` (K,); times : (T,) the frames' times."""

    def __init__(self, values: np.ndarray, key_times: np.ndarray, times: np.ndarray):
        self.values, self.key_times, self.times = values, key_times, times
        self.shape = (len(times), *values.shape[1:])

    def __getitem__(self, frames) -> np.ndarray:
        if isinstance(frames, tuple):  # frames first, then the rest
            return self[frames[0]][(slice(None), *frames[1:])]
        i, a = segments(self.key_times, np.atleast_1d(self.times[frames]))
        v = self.values
        out = v[i] + a.reshape(-1, *[1] * (v.ndim - 1)) * (v[np.minimum(i + 1, len(v) - 1)] - v[i])
        return out if np.ndim(self.times[frames]) else out[0]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        out = self[slice(None)]
        return out.astype(dtype) if dtype is not None else out
