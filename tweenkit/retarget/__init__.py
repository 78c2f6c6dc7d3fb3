"""Retargeting onto the LaFAN1 skeleton and back (see ``solve.py`` for the method)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tweenkit.clip import Clip
from tweenkit.retarget.maps import RetargetMap, find_map, load_maps
from tweenkit.retarget.solve import Retargeter


_CACHE: dict[tuple, Retargeter] = {}


def retargeter_for(clip: Clip, map_choice: str | Path | None = None, path: str | Path | None = None) -> Retargeter:
    """A Retargeter for the clip's skeleton, with the map named or detected (reused for identical skeletons)."""
    sk = clip.skeleton
    key = (tuple(sk.names), sk.parents.tobytes(), sk.offsets.tobytes(), sk.rest_rotations.tobytes(), str(map_choice))
    if key not in _CACHE:
        if len(_CACHE) > 256:
            _CACHE.clear()
        _CACHE[key] = Retargeter(sk, find_map(sk, map_choice, path))
    return _CACHE[key]


def to_lafan1(clip: Clip, map_choice: str | Path | None = None) -> Clip:
    """The clip retargeted onto the LaFAN1 skeleton (Y up, centimetres)."""
    return retargeter_for(clip, map_choice).to_lafan1(clip)


def retargeted_fill(clip: Clip, key_idx: np.ndarray, method, times: np.ndarray, map_choice: str | Path | None = None):
    """Fill on LaFAN1 with ``method`` and bring the result back onto the clip's skeleton.

    Source joints without a LaFAN1 counterpart are SLERPed between their own keys; the
    output at every key is the user's own key pose.
    """
    from tweenkit.methods.baselines import Slerp
    from tweenkit.pipeline import fill

    rt = retargeter_for(clip, map_choice)
    lafan = rt.to_lafan1(clip)
    l_rot, l_pos, _ = fill(lafan, key_idx, method, times)
    fb_rot, fb_pos, out_keys = fill(clip, key_idx, Slerp(), times)
    rot, pos = rt.from_lafan1(l_rot, l_pos, fb_rot, fb_pos)
    # fill() put the user's key poses, bit for bit, at out_keys of the fallback: keep those.
    rot[out_keys] = fb_rot[out_keys]
    pos[out_keys] = fb_pos[out_keys]
    return rot, pos, out_keys


__all__ = ["RetargetMap", "Retargeter", "find_map", "load_maps", "to_lafan1", "retargeter_for", "retargeted_fill"]
