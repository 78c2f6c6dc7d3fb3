import numpy as np

from tweenkit.core import quat
from tweenkit.core.keys import KeySpec
from tweenkit.formats.bvh import read_bvh
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip


def test_smoothing_keeps_keys_and_is_continuous(bandai_clips):
    clip = read_bvh(bandai_clips[2])
    plain = complete_clip(clip, CompletionOptions(KeySpec(every=12), "zerovel"))
    smooth = complete_clip(clip, CompletionOptions(KeySpec(every=12), "zerovel", smooth=9))
    keys = plain.key_frames
    assert np.array_equal(smooth.clip.rotations[keys], clip.rotations[keys])
    assert np.array_equal(smooth.clip.positions[keys], clip.positions[keys])
    step = lambda c: np.degrees(quat.angle(c.rotations[1:], c.rotations[:-1])).max()  # noqa: E731
    # Zero velocity jumps at every key; the smoothed clip has no jump next to a key that is
    # larger than a smooth ramp over the window would make.
    assert step(smooth.clip) < step(plain.clip) / 2
    assert smooth.report.checks["jerk"] < plain.report.checks["jerk"]
