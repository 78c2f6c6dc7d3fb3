"""Retargeting onto the LaFAN1 skeleton and back (see ``solve.py`` for the method)."""
from __future__ import annotations

from pathlib import Path

from tweenkit.clip import Clip
from tweenkit.retarget.maps import RetargetMap, find_map, load_maps, map_files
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


__all__ = ["RetargetMap", "Retargeter", "find_map", "load_maps", "map_files", "to_lafan1", "retargeter_for"]
