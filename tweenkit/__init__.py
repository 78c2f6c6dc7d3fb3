"""tweenkit: fill in the missing frames of skeletal animation.

Python API (the CLI is a thin layer over it)::

    from tweenkit import read, write, complete, complete_clip, CompletionOptions, KeySpec
    clip = read("walk.bvh")
    done = complete_clip(clip, CompletionOptions(KeySpec(every=10), "slerp"))
    write(done.clip, "walk_done.bvh")
    complete("robot.glb", "robot_done.glb")   # whole files, any format pair
"""

from tweenkit import formats
from tweenkit.core.clip import Clip, Skeleton, forward_kinematics
from tweenkit.core.keys import KeySpec
from tweenkit.core.meta import BvhLayout, ClipMeta
from tweenkit.errors import FormatError, TweenkitError, UsageError
from tweenkit.formats import Document, ReadOptions, WriteOptions, load, read, save, write
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import Completion, FileResult, complete, complete_clip, convert, retarget_file
from tweenkit.version import __version__

__all__ = [
    "Clip",
    "Skeleton",
    "forward_kinematics",
    "formats",
    "Document",
    "load",
    "save",
    "read",
    "write",
    "complete",
    "complete_clip",
    "convert",
    "retarget_file",
    "ReadOptions",
    "WriteOptions",
    "ClipMeta",
    "BvhLayout",
    "Completion",
    "FileResult",
    "KeySpec",
    "CompletionOptions",
    "TweenkitError",
    "FormatError",
    "UsageError",
    "__version__",
]
