"""Training augmentation (tweenkit.model.augment) on a real Bandai-Namco walk on LaFAN1."""

import numpy as np
import pytest

from tweenkit.core import quat
from tweenkit.core.clip import Skeleton, forward_kinematics
from tweenkit.model import augment
from tweenkit.model.data import LafanSet, WindowSampler
from tweenkit.retarget import skeleton_retargeter

SKELETON = Skeleton.lafan1()
TPOSE = skeleton_retargeter(SKELETON, "lafan1").t_rot
J = {n: i for i, n in enumerate(SKELETON.names)}


def _globals(rot, root):
    offsets = np.broadcast_to(SKELETON.offsets, rot.shape[:-1] + (3,)).copy()
    offsets[..., 0, :] = root
    return forward_kinematics(rot, offsets, SKELETON.parents)


@pytest.fixture
def walk(lafan_walk):
    rot, root, _ = lafan_walk
    return rot[None, :40].copy(), root[None, :40].copy()


def test_mirror_swaps_the_sides_and_twice_gives_the_clip_back(walk):
    rot, root = walk
    m_rot, m_root = augment.mirror(rot, root, SKELETON, TPOSE)
    _, pos = _globals(rot, root)
    _, m_pos = _globals(m_rot, m_root)
    reflect = np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(m_pos[..., J["LeftFoot"], :], pos[..., J["RightFoot"], :] * reflect, atol=1e-3)
    np.testing.assert_allclose(m_pos[..., J["RightHand"], :], pos[..., J["LeftHand"], :] * reflect, atol=1e-3)
    back_rot, back_root = augment.mirror(m_rot, m_root, SKELETON, TPOSE)
    assert np.degrees(quat.angle(back_rot, rot)).max() < 1e-3
    np.testing.assert_allclose(back_root, root)


def test_a_crouch_bends_the_knees_forward_keeps_the_feet_flat_and_on_the_ground(walk):
    rot, root = walk
    c_rot, c_root = augment.posture(rot, root, SKELETON, TPOSE, np.array([25.0]), np.zeros((1, 22, 3)))
    g, pos = _globals(rot, root)
    c_g, c_pos = _globals(c_rot, c_root)
    feet = [J[n] for n in ("LeftFoot", "LeftToe", "RightFoot", "RightToe")]
    # the feet keep their global orientation
    assert np.degrees(quat.angle(c_g[..., feet, :], g[..., feet, :])).max() < 0.01
    # the hips come down as far as the feet rose, so the lower foot stays as high as before on the window's mean
    np.testing.assert_allclose(c_pos[..., feet, 1].min(-1).mean(), pos[..., feet, 1].min(-1).mean(), atol=1e-6)
    assert (pos[..., 0, 1] - c_pos[..., 0, 1]).mean() > 5.0
    # the knees move ahead of the hips in the direction the character faces
    forward = quat.rotate(quat.mul(g[..., 0, :], quat.conj(TPOSE[0])), np.array([0.0, 0.0, 1.0]))  # the T-pose faces +Z
    ahead = lambda p: np.sum((p[..., J["LeftLeg"], :] - p[..., 0, :]) * forward, axis=-1)  # noqa: E731
    assert (ahead(c_pos) - ahead(pos)).min() > 5.0  # in every frame (11.7 cm at least, measured)
    # only the root path and the legs changed
    legs = {J[p + s] for p in ("Left", "Right") for s in ("UpLeg", "Leg", "Foot")}
    other = [j for j in range(22) if j not in legs]
    np.testing.assert_allclose(c_rot[..., other, :], rot[..., other, :])
    np.testing.assert_allclose(c_root[..., [0, 2]], root[..., [0, 2]])


def test_posture_jitter_turns_every_joint_but_the_root_by_its_constant(walk):
    rot, root = walk
    jitter = np.random.default_rng(0).normal(0.0, 5.0, (1, 22, 3))
    j_rot, _ = augment.posture(rot, root, SKELETON, TPOSE, np.zeros(1), jitter)
    turned = np.degrees(quat.angle(j_rot, rot))[0]  # (T, J)
    np.testing.assert_allclose(
        turned[:, 1:], np.broadcast_to(np.linalg.norm(jitter[0, 1:], axis=-1), turned[:, 1:].shape), atol=1e-4
    )
    assert turned[:, 0].max() < 1e-6


def test_reverse_plays_the_window_backwards(walk):
    rot, root = walk
    r_rot, r_root = augment.reverse(rot, root)
    np.testing.assert_array_equal(r_rot[:, 0], rot[:, -1])
    np.testing.assert_array_equal(r_root[:, ::-1], root)


def test_the_sampler_applies_posture_and_reverse_when_asked(lafan_walk):
    rot, root, _ = lafan_walk
    positions = np.broadcast_to(SKELETON.offsets, rot.shape[:-1] + (3,)).copy()
    positions[:, 0] = root
    data = LafanSet(["walk"], [rot], [positions], SKELETON)
    every = augment.Augment(mirror=0.0, retime=0.0, scale_root=0.0, posture=1.0, crouch=(20.0, 20.0), jitter=0.0)
    plain = WindowSampler(data, seed=3, aug=augment.Augment(mirror=0.0, retime=0.0, scale_root=0.0), tpose=TPOSE).sample(8)
    crouched = WindowSampler(data, seed=3, aug=every, tpose=TPOSE).sample(8)
    assert plain.gt_rot.shape == crouched.gt_rot.shape
    drop = plain.window.canon_root[..., 1] - crouched.window.canon_root[..., 1]
    assert drop.min() > 3.0
    backwards = augment.Augment(mirror=0.0, retime=0.0, scale_root=0.0, reverse=1.0)
    reversed_ = WindowSampler(data, seed=3, aug=backwards, tpose=TPOSE).sample(8)
    # the same windows (the draws come first), played backwards: heights do not depend on the canonical turn
    np.testing.assert_allclose(reversed_.window.canon_root[..., 1], plain.window.canon_root[:, ::-1, 1], atol=1e-9)


def test_a_warped_speed_swings_about_its_mean_and_never_runs_backwards():
    offsets = augment.warped_offsets(61, 1.0, 0.4, 1.0, 0.0)
    steps = np.diff(offsets)
    assert steps.min() > 0.6 and steps.max() > 1.4  # exp(-0.4) = 0.67, exp(0.4) = 1.49
    assert abs(offsets[-1] - 60.0) < 3.0  # one whole period: the swings cancel nearly
    np.testing.assert_allclose(augment.warped_offsets(31, 1.25, 0.0, 1.0, 0.3), np.arange(31) * 1.25)


def test_retime_at_whole_frames_gives_the_frames_themselves(lafan_walk):
    rot, root, _ = lafan_walk
    q, p = augment.retime(rot, root, np.array([3, 10]), np.arange(20, dtype=float))
    np.testing.assert_allclose(q[1], rot[10:30], atol=1e-12)
    np.testing.assert_allclose(p[0], root[3:23])


def test_splice_takes_the_upper_body_from_the_donor_and_keeps_the_legs(walk):
    rot, _ = walk
    upper = augment.upper_body(SKELETON)
    assert [SKELETON.names[j] for j in np.flatnonzero(upper)][:3] == ["Spine", "Spine1", "Spine2"] and upper.sum() == 13
    donor = rot[:, ::-1].copy()
    both = np.concatenate([rot, rot])
    out = augment.splice(both, np.concatenate([donor, donor]), upper, np.array([True, False]))
    np.testing.assert_array_equal(out[0][:, upper], donor[0][:, upper])
    np.testing.assert_array_equal(out[0][:, ~upper], rot[0][:, ~upper])
    np.testing.assert_array_equal(out[1], rot[0])


def test_the_sampler_splices_and_warps_when_asked(lafan_walk):
    rot, root, _ = lafan_walk
    positions = np.broadcast_to(SKELETON.offsets, rot.shape[:-1] + (3,)).copy()
    positions[:, 0] = root
    data = LafanSet(["walk"], [rot], [positions], SKELETON)
    off = dict(mirror=0.0, scale_root=0.0)
    upper = augment.upper_body(SKELETON)
    spliced = WindowSampler(data, seed=3, aug=augment.Augment(retime=0.0, splice=1.0, **off), tpose=TPOSE).sample(
        8, (41, np.r_[True, np.zeros(39, bool), True])
    )
    plain = WindowSampler(data, seed=3, aug=augment.Augment(retime=0.0, **off), tpose=TPOSE).sample(
        8, (41, np.r_[True, np.zeros(39, bool), True])
    )
    np.testing.assert_allclose(spliced.gt_rot[..., ~upper, :], plain.gt_rot[..., ~upper, :], atol=1e-9)
    assert np.degrees(quat.angle(spliced.gt_rot[..., upper, :], plain.gt_rot[..., upper, :])).mean() > 1.0
    swing = {}
    for w in (0.0, 0.4):
        aug = augment.Augment(retime=1.0, speeds=(1.0, 1.0), warp=1.0, warp_range=(w, w), **off)
        b = WindowSampler(data, seed=3, aug=aug, tpose=TPOSE).sample(8, (41, np.r_[True, np.zeros(39, bool), True]))
        speed = np.linalg.norm(np.diff(b.gt_root[..., [0, 2]], axis=1), axis=-1)
        swing[w] = np.median(speed.max(1) / np.maximum(speed.min(1), 1e-6))
    assert swing[0.4] > 1.3 * swing[0.0]  # the walk's pace swings more along each window (2.35 against 1.67)


def test_the_packaged_lafan1_tpose_is_the_one_retargeting_solves():
    """Inference mirrors windows with the T-pose kept in the package's data (no retargeting there):
    it must be the T-pose that training's mirror used, as tweenkit.retarget solves it."""
    from tweenkit.retarget import skeleton_retargeter

    solved = skeleton_retargeter(SKELETON, "lafan1").t_rot
    assert np.degrees(quat.angle(augment.lafan1_tpose(), solved)).max() < 1e-9
