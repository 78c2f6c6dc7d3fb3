"""Key selection: which frames of a clip are known poses.

Three ways, as the CLI offers them: explicit indices (``--keys``), every Nth frame plus
the last (``--every``), and benchmark-style blocks of K context frames, G unknown frames
and one target frame, repeated along the clip (``--context K --gap G``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.errors import UsageError


@dataclass
class KeySpec:
    """What the user asked for; ``resolve`` turns it into frame indices for a clip."""

    keys: list[int] | None = None
    every: int | None = None
    context: int | None = None
    gap: int | None = None

    def is_empty(self) -> bool:
        return self.keys is None and self.every is None and self.context is None and self.gap is None

    def describe(self) -> str:
        if self.keys is not None:
            return f"keys {','.join(map(str, self.keys))}"
        if self.every is not None:
            return f"every {self.every}"
        if self.context is not None:
            return f"context {self.context} gap {self.gap}"
        return "all frames"

    def resolve(self, num_frames: int) -> np.ndarray:
        """Sorted key frame indices for a clip of ``num_frames``. Raises UsageError when they do not fit."""
        given = [x is not None for x in (self.keys, self.every, self.context if self.context is not None else self.gap)]
        if sum(given) > 1:
            raise UsageError("give only one of --keys, --every, --context/--gap")
        if self.keys is not None:
            return explicit_keys(self.keys, num_frames)
        if self.every is not None:
            return every_keys(self.every, num_frames)
        if self.context is not None or self.gap is not None:
            if self.context is None or self.gap is None:
                raise UsageError("--context and --gap go together")
            return context_gap_keys(self.context, self.gap, num_frames)
        return np.arange(num_frames)


def parse_keys(text: str) -> list[int]:
    """``"0,15,30"`` -> [0, 15, 30]."""
    try:
        return [int(t) for t in text.replace(" ", "").split(",") if t != ""]  # int("1e26") fails: whole numbers only
    except ValueError:
        raise UsageError(f"--keys must be comma-separated frame indices, got {text!r}") from None


def explicit_keys(keys: list[int], num_frames: int) -> np.ndarray:
    k = np.asarray(keys, dtype=np.int64)
    if k.size == 0:
        raise UsageError("--keys is empty")
    bad = k[(k < 0) | (k >= num_frames)]
    if bad.size:
        raise UsageError(f"key frame {int(bad[0])} is out of range (the clip has frames 0-{num_frames - 1})")
    if np.any(np.diff(k) == 0):
        raise UsageError(f"key frame {int(k[np.nonzero(np.diff(k) == 0)[0][0]])} is listed twice")
    if np.any(np.diff(k) < 0):
        raise UsageError("key frames must be sorted in increasing order")
    return k


def every_keys(every: int, num_frames: int) -> np.ndarray:
    if every < 1:
        raise UsageError("--every must be at least 1")
    k = np.arange(0, num_frames, every)
    return k if k[-1] == num_frames - 1 else np.append(k, num_frames - 1)


def context_gap_keys(context: int, gap: int, num_frames: int) -> np.ndarray:
    """Blocks of ``context`` keys, ``gap`` unknown frames and 1 target key; a tail too short for a gap stays known."""
    if context < 1 or gap < 1:
        raise UsageError("--context and --gap must be at least 1")
    period = context + gap + 1
    if num_frames < period:
        raise UsageError(f"the clip has {num_frames} frames, fewer than context + gap + 1 = {period}")
    known = np.ones(num_frames, dtype=bool)
    for start in range(0, num_frames - period + 1, period):
        known[start + context : start + context + gap] = False
    return np.nonzero(known)[0]
