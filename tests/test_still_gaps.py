"""Do no harm where the keys stand still (issue #45): between two identical keys every method gives
the key pose at every frame, whatever moved before; a gesture that ends just after a key does not
swing on into the hold that follows it."""

import numpy as np
import pytest
from helpers import ASSETS, need_shared

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.core.clip import Clip, Skeleton
from tweenkit.core.keys import KeySpec
from tweenkit.methods.base import Keyframes
from tweenkit.methods.baselines import Cubic
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip

METHODS = ("cubic", "twtr", "auto")
SALSAS = ("ganimator_Joe_Salsa-Dancing-6.bvh", "cmu_60_01_salsa_sl.bvh")


def _held_from(clip: Clip, hold: int, frames: int = 151) -> Clip:
    """The clip's first ``frames`` frames with every frame from ``hold`` on replaced by frame ``hold``."""
    rot, pos = clip.rotations[:frames].copy(), clip.positions[:frames].copy()
    rot[hold:], pos[hold:] = rot[hold], pos[hold]
    return clip.replace(rotations=rot, positions=pos, meta=clip.meta.replace(bvh=None), times=None, fps=30.0)


def _gesture() -> Clip:
    """A synthetic LaFAN1 clip: the right arm swings 60 degrees and back twice over frames 30-93 while
    the body walks nowhere, then holds frame 93 to the end (frame 150)."""
    sk = Skeleton.lafan1()
    T = 151
    rot = np.tile(sk.rest_rotations, (T, 1, 1))
    pos = np.tile(sk.offsets, (T, 1, 1))
    pos[:, 0] = [0.0, 90.0, 0.0]
    arm = sk.index("RightArm")
    t = np.clip(np.arange(T), 30, 93) - 30
    swing = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(30.0) * (1 - np.cos(2 * np.pi * t / 32.0)))
    rot[:, arm] = quat.mul(swing, rot[:, arm])
    return Clip(sk, rot, pos, fps=30.0)


def _assert_held(done: Clip, held: Clip, a: int, b: int, what: str) -> None:
    gap = slice(a, b + 1)
    turn = np.degrees(quat.angle(done.rotations[gap], held.rotations[a][None])).max()
    _, got = done.global_transforms()
    _, want = held.global_transforms()
    move = np.linalg.norm(got[gap] - want[a][None], axis=-1).max()
    assert turn < 1e-4 and move < 1e-4, (what, turn, move)


@pytest.mark.parametrize("asset", SALSAS)
@pytest.mark.parametrize("hold", [80, 89, 90])
def test_between_two_identical_keys_every_method_gives_the_key_pose(asset, hold):
    """Keys every 30 on a salsa held from ``hold`` on: keys 90 and 120 are the same pose, and motion
    comes into key 90 from the gap before (TWTR turned the arm 23-27 degrees between them, cubic 3.3)."""
    need_shared()
    held = _held_from(formats.read(ASSETS / "bvh" / asset), hold)
    for method in METHODS:
        done = complete_clip(held, CompletionOptions(KeySpec(every=30), method)).clip
        _assert_held(done, held, 90, 120, (asset, hold, method))


def test_a_synthetic_gesture_then_a_hold_stays_held_between_its_identical_keys():
    held = _gesture()
    for method in METHODS:
        done = complete_clip(held, CompletionOptions(KeySpec(every=30), method)).clip
        _assert_held(done, held, 120, 150, method)


@pytest.mark.parametrize("hold", [91, 93, 95])
def test_a_gesture_that_ends_just_after_a_key_does_not_swing_on_into_the_hold(hold):
    """The neighbours of the held case: the motion stops 1-5 frames after key 90, then holds to key
    120. No joint leaves the range of its two keys by more than 4 degrees with TWTR (before: 5.8 and
    7.7 on Joe, holds at 91 and 93; now at most 3.6), by more than 1 with cubic (before: 2.0)."""
    need_shared()
    for asset in SALSAS:
        held = _held_from(formats.read(ASSETS / "bvh" / asset), hold)
        span = np.degrees(quat.angle(held.rotations[90], held.rotations[120]))
        for method, most in (("cubic", 1.0), ("twtr", 4.0)):
            done = complete_clip(held, CompletionOptions(KeySpec(every=30), method)).clip
            past = np.degrees(quat.angle(done.rotations[91:120], held.rotations[120][None])) - span
            assert past.max() < most, (asset, hold, method, past.max())


def test_cubic_tangents_are_flat_beside_a_held_pose_and_bounded_beside_a_nearly_held_one():
    """A key between a fast move and a hold has no velocity into the hold; beside a nearly held pose
    the curve stays within a few times the small move, not the fast one's overshoot."""
    times = np.arange(4) * 1.0
    x = np.array([0.0, 10.0, 10.0, 10.0])
    rot = np.tile(quat.IDENTITY, (4, 1, 1))
    fill = np.linspace(1.0, 2.0, 21)

    def curve(values):
        pos = np.repeat(values[:, None, None], 3, axis=2)
        return Cubic().fill(Keyframes(None, times, rot, pos), fill)[1][:, 0, 0]

    assert np.abs(curve(x) - 10.0).max() < 1e-12
    near = curve(np.array([0.0, 10.0, 10.1, 10.1]))
    assert near.min() >= 10.0 - 1e-9 and near.max() <= 10.1 + 0.3 * 0.1


def test_without_the_gate_the_network_moves_between_identical_keys():
    """What the gate holds still (bench/twtr_gate_bound.py measures against this): the network's one
    answer at its calibrated weight turns joints between keys 120 and 150 of the synthetic hold;
    its keys stay exact."""
    from dataclasses import replace

    from tweenkit.methods.twtr import TwtrMethod

    held = _gesture()
    ungated = replace(TwtrMethod.load(), gate=False)
    done = complete_clip(held, CompletionOptions(KeySpec(every=30), "twtr"), method=ungated)
    keys = done.key_frames
    assert np.degrees(quat.angle(done.clip.rotations[keys], held.rotations[keys])).max() < 1e-4
    turn = np.degrees(quat.angle(done.clip.rotations[121:150], held.rotations[120][None])).max()
    assert turn > 1.0, turn
    _assert_held(complete_clip(held, CompletionOptions(KeySpec(every=30), "twtr")).clip, held, 120, 150, "gated")
