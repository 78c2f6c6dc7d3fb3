import numpy as np
import pytest

from tweenkit.core.keys import KeySpec, context_gap_keys, every_keys, parse_keys
from tweenkit.errors import UsageError


def test_explicit_every_and_context_gap():
    assert KeySpec(keys=parse_keys("0, 15,30")).resolve(31).tolist() == [0, 15, 30]
    assert every_keys(10, 25).tolist() == [0, 10, 20, 24]
    assert every_keys(10, 21).tolist() == [0, 10, 20]
    k = context_gap_keys(3, 2, 13)  # blocks of 3 keys, 2 unknown, 1 target
    assert k.tolist() == [0, 1, 2, 5, 6, 7, 8, 11, 12]


@pytest.mark.parametrize(
    "spec, frames, message",
    [
        (KeySpec(keys=[0, 50]), 40, "key frame 50 is out of range (the clip has frames 0-39)"),
        (KeySpec(keys=[0, 10, 5]), 40, "sorted"),
        (KeySpec(keys=[0, 10, 10]), 40, "key frame 10 is listed twice"),
        (KeySpec(keys=[-1, 3]), 40, "out of range"),
        (KeySpec(every=0), 40, "--every must be at least 1"),
        (KeySpec(context=10), 40, "--context and --gap go together"),
        (KeySpec(context=10, gap=40), 40, "fewer than context + gap + 1"),
        (KeySpec(keys=[0], every=3), 40, "only one of"),
    ],
)
def test_bad_keys_are_usage_errors(spec, frames, message):
    with pytest.raises(UsageError) as e:
        spec.resolve(frames)
    assert message in str(e.value)


def test_parse_keys_rejects_words():
    with pytest.raises(UsageError, match="comma-separated"):
        parse_keys("0,a,3")


def test_all_frames_by_default():
    assert np.array_equal(KeySpec().resolve(4), np.arange(4))
