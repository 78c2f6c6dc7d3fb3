"""The cubic baseline and TWTR's cubic input filling: the same Hermite curves through the keys."""

import numpy as np
from helpers import ASSETS, need_shared

from tweenkit.core import quat
from tweenkit.methods.base import Keyframes
from tweenkit.methods.baselines import Cubic, Slerp
from tweenkit.model.features import interpolate
from tweenkit.options import CompletionOptions


def _keys(times: np.ndarray, rot: np.ndarray, root: np.ndarray) -> Keyframes:
    return Keyframes(None, times, rot, np.repeat(root[:, None], rot.shape[1], axis=1))


def test_cubic_follows_a_quadratic_root_path_between_unevenly_spaced_keys():
    """Bessel tangents are exact for a quadratic, so every gap with a key on either side is reproduced."""
    t = np.linspace(0.0, 2.0, 61)
    path = np.stack([3 * t**2 - t, 5 * t, -2 * t**2], axis=1)
    k = np.array([0, 4, 13, 20, 33, 41, 60])
    rot = np.tile(quat.IDENTITY, (len(k), 2, 1))
    _, pos = Cubic().fill(_keys(t[k], rot, path[k]), t)
    inner = (t > t[k[1]]) & (t < t[k[-2]])
    assert np.abs(pos[inner, 0] - path[inner]).max() < 1e-9
    assert np.abs(pos[k, 0] - path[k]).max() < 1e-12  # keys exact
    _, lin = Slerp().fill(_keys(t[k], rot, path[k]), t)
    assert np.abs(lin[inner, 0] - path[inner]).max() > 0.05  # where SLERP's straight lines miss


def test_cubic_rotations_keep_a_steady_turn_and_the_keys():
    t = np.arange(41) / 30.0
    angle = np.radians(4.0) * np.arange(41)  # 4 degrees a frame about a fixed axis
    axis = np.array([0.3, 0.8, -0.52]) / np.linalg.norm([0.3, 0.8, -0.52])
    turn = np.concatenate([np.cos(angle / 2)[:, None], np.sin(angle / 2)[:, None] * axis], axis=1)[:, None]
    k = np.arange(0, 41, 8)
    rot, _ = Cubic().fill(_keys(t[k], turn[k], np.zeros((len(k), 3))), t)
    assert np.degrees(quat.angle(rot, turn)).max() < 0.1  # 32 degrees a gap, the curve bends off the arc by under 0.1
    assert np.abs(rot[k] - turn[k]).max() < 1e-12


def test_twtr_windows_are_filled_with_the_cubic_baseline_curves():
    """A gap's curve uses only the four keys around it, so a window gives what the whole clip does."""
    rng = np.random.default_rng(3)
    T, J = 61, 4
    rot = quat.normalize(np.cumsum(rng.normal(0, 0.05, (T, J, 4)), axis=0) + quat.IDENTITY)
    root = np.cumsum(rng.normal(0, 1.0, (T, 3)), axis=0)
    k = np.array([0, 3, 9, 10, 11, 25, 40, 60])
    known = np.zeros(T, dtype=bool)
    known[k] = True
    q, r = interpolate(quat.make_continuous(rot)[None], root[None], known[None], "cubic")
    cq, cp = Cubic().fill(_keys(k / 30.0, rot[k], root[k]), np.arange(T) / 30.0)
    assert np.degrees(quat.angle(q[0], cq)).max() < 1e-6
    assert np.abs(r[0] - cp[:, 0]).max() < 1e-9
    window = slice(9, 41)  # the gap 11-25 in a window of its four keys 10, 11, 25, 40
    wk = known[window]
    wq, _ = interpolate(quat.make_continuous(rot[window])[None], root[window][None], wk[None], "cubic")
    assert np.degrees(quat.angle(wq[0, 3:16], cq[12:25])).max() < 1e-6


def test_cubic_beats_slerp_on_real_mocap_from_keys_every_5():
    from tweenkit import formats
    from tweenkit.core.keys import KeySpec
    from tweenkit.pipeline import complete_clip

    need_shared()
    for name in ("cmu_01_01_assimp.bvh", "Boxing_Toes_assimp.bvh"):
        clip = formats.read(ASSETS / "bvh" / name)
        errors = {
            m: complete_clip(clip, CompletionOptions(KeySpec(every=5), m)).report.accuracy["position_error"]
            for m in ("cubic", "slerp")
        }
        assert errors["cubic"] < 0.8 * errors["slerp"], (name, errors)


def test_tangents_worked_out_once_a_gap_give_the_same_bits_as_once_a_frame():
    """hermite.cubic takes each gap's keys once and a gap index per frame; the frames come out as
    they do with every frame given its own copy of its gap's keys."""
    from tweenkit.core import hermite

    rng = np.random.default_rng(5)
    G, J = 7, 22
    times = np.cumsum(rng.uniform(0.1, 1.0, G + 3))
    keys = quat.normalize(rng.normal(size=(G + 3, J, 4)))
    g = np.arange(1, G + 1)
    idx = (g - 1, g, g + 1, g + 2)
    has = (g > 1, g + 2 < G + 2)
    gap = np.sort(rng.integers(0, G, 50))
    u = rng.uniform(0, 1, 50)
    per_gap = hermite.cubic_quat(tuple(keys[k] for k in idx), tuple(times[k] for k in idx), u, *has, gap)
    per_frame = hermite.cubic_quat(  # every frame given its own copy of its gap's keys
        tuple(keys[k][gap] for k in idx), tuple(times[k][gap] for k in idx), u, has[0][gap], has[1][gap], np.arange(len(gap))
    )
    assert np.array_equal(per_gap, per_frame)
