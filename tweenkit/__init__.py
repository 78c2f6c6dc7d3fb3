"""tweenkit: fill in the missing frames of skeletal animation.

Python API (the CLI is a thin layer over it)::

    from tweenkit import read, write, complete, complete_clip, KeySpec
    clip = read("walk.bvh")
    done = complete_clip(clip, KeySpec(every=10), method="slerp")
    write(done.clip, "walk_done.bvh")
"""
from tweenkit.clip import Clip, Skeleton, forward_kinematics
from tweenkit.errors import FormatError, TweenkitError, UsageError
from tweenkit.formats import read, write
from tweenkit.keys import KeySpec
from tweenkit.pipeline import Completion, complete, complete_clip

__version__ = "0.1.0"

__all__ = [
    "Clip",
    "Skeleton",
    "forward_kinematics",
    "read",
    "write",
    "complete",
    "complete_clip",
    "Completion",
    "KeySpec",
    "TweenkitError",
    "FormatError",
    "UsageError",
    "__version__",
]
