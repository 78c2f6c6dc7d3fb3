import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation, Slerp

from tweenkit.core import quat
from tweenkit.core.clip import Skeleton, forward_kinematics, forward_kinematics_blocks

rng = np.random.default_rng(0)


def random_quats(n):
    return Rotation.random(n, random_state=1).as_quat(scalar_first=True)


def test_mul_and_rotate_match_matrices():
    a, b = random_quats(50), random_quats(50)
    v = rng.normal(size=(50, 3))
    ma, mb = quat.to_matrix(a), quat.to_matrix(b)
    assert np.allclose(quat.to_matrix(quat.mul(a, b)), ma @ mb, atol=1e-12)
    assert np.allclose(quat.rotate(a, v), np.einsum("nij,nj->ni", ma, v), atol=1e-12)
    assert np.allclose(quat.mul(a, quat.conj(a)), [1, 0, 0, 0], atol=1e-12)


def test_small_products_are_the_same_bits_as_large_ones():
    # Below quat.SMALL quaternions a product takes another path (fewer numpy calls); a product must
    # not depend on how many are worked out at once, nor on the path, float32 inputs included.
    n = 4 * quat.SMALL
    a, b = random_quats(n), Rotation.random(n, random_state=2).as_quat(scalar_first=True)
    for dtype in (np.float64, np.float32):
        x, y = a.astype(dtype), b.astype(dtype)
        whole = quat.mul(x, y)
        pieces = np.concatenate([quat.mul(x[s : s + 7], y[s : s + 7]) for s in range(0, n, 7)])
        assert whole.dtype == pieces.dtype == np.float64 and np.array_equal(whole, pieces)
    one, many = a[:22], b[: 14 * 22].reshape(14, 22, 4)  # broadcasting, both ways round
    assert np.array_equal(quat.mul(one, many), np.stack([quat.mul(one, m[None])[0] for m in many]))
    assert np.array_equal(quat.mul(many, one), np.stack([quat.mul(m[None], one)[0] for m in many]))
    assert np.array_equal(quat.conj(a), a * [1, -1, -1, -1])


def test_forward_kinematics_of_a_few_joints_is_theirs_of_all():
    sk = Skeleton.lafan1()
    rot = random_quats(30 * 22).reshape(30, 22, 4)
    pos = np.broadcast_to(sk.offsets, (30, 22, 3)).copy()
    feet = [sk.index(n) for n in ("RightToe", "LeftFoot", "Head")]
    gr, gp = forward_kinematics(rot, pos, sk.parents)
    fr, fp = forward_kinematics_blocks(rot, pos, sk.parents, np.float64, feet)
    assert np.array_equal(fr, gr[:, feet]) and np.array_equal(fp, gp[:, feet])


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_euler_round_trip_keeps_angles(order):
    angles = rng.uniform(-179, 179, size=(200, 3))
    angles[:, 1] = rng.uniform(-89, 89, size=200)
    q = quat.from_euler(angles, order)
    # BVH composes channels left to right as intrinsic rotations: R = R0 * R1 * R2.
    mats = [Rotation.from_euler(ax, angles[:, i : i + 1], degrees=True).as_matrix() for i, ax in enumerate(order)]
    assert np.allclose(quat.to_matrix(q), mats[0] @ mats[1] @ mats[2], atol=1e-12)
    assert np.allclose(quat.to_euler(q, order, reference=angles), angles, atol=1e-9)


def test_to_euler_picks_the_representation_nearest_the_reference():
    angles = np.array([[190.0, 30.0, -400.0], [10.0, 120.0, 20.0]])  # out of range, and a middle angle past 90
    q = quat.from_euler(angles, "ZXY")
    assert np.allclose(quat.to_euler(q, "ZXY", reference=angles), angles, atol=1e-9)


def test_slerp_identical_nearly_identical_and_antipodal():
    q = random_quats(1)[0]
    assert np.allclose(quat.slerp(q, q, 0.3), q)
    near = quat.normalize(q + 1e-9)
    out = quat.slerp(q, near, 0.5)
    assert np.all(np.isfinite(out)) and np.isclose(np.linalg.norm(out), 1.0)
    # -q is the same rotation: the shortest path stays put instead of turning 360 degrees.
    assert quat.angle(quat.slerp(q, -q, 0.5), q) < 1e-9
    a, b = random_quats(20), random_quats(20)
    for t in (0.0, 0.25, 0.5, 1.0):
        ref = np.array(
            [
                Slerp([0, 1], Rotation.from_quat(np.stack([x, y if x @ y >= 0 else -y]), scalar_first=True))(t).as_quat(
                    scalar_first=True
                )
                for x, y in zip(a, b)
            ]
        )
        assert np.all(quat.angle(quat.slerp(a, b, np.full(20, t)), ref) < 1e-9)


def test_make_continuous_removes_sign_flips():
    q = random_quats(1)[0]
    seq = np.stack([q, -q, q, -q])
    out = quat.make_continuous(seq)
    assert np.all(np.sum(out[1:] * out[:-1], axis=-1) > 0)


def test_forward_kinematics_numpy_and_torch_agree():
    sk = Skeleton.lafan1()
    rot = random_quats(5 * 22).reshape(5, 22, 4)
    pos = np.broadcast_to(sk.offsets, (5, 22, 3)).copy()
    gr, gp = forward_kinematics(rot, pos, sk.parents)
    tr, tp = forward_kinematics(torch.tensor(rot), torch.tensor(pos), sk.parents)
    assert np.allclose(tr.numpy(), gr, atol=1e-10) and np.allclose(tp.numpy(), gp, atol=1e-9)
    # A joint's global position is its parent's plus the rotated offset.
    j, p = 3, sk.parents[3]
    assert np.allclose(gp[:, j], gp[:, p] + quat.rotate(gr[:, p], pos[:, j]))


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_euler_at_gimbal_lock_is_still_the_same_rotation(order):
    angles = np.array([[30.0, 90.0, 10.0], [-50.0, -90.0, 25.0], [0.0, 90.0, 0.0]])
    q = quat.from_euler(angles, order)
    back = quat.from_euler(quat.to_euler(q, order), order)
    assert np.all(quat.angle(q, back) < 1e-6)
    rnd = quat.normalize(rng.normal(size=(500, 4)))
    assert np.all(quat.angle(rnd, quat.from_euler(quat.to_euler(rnd, order), order)) < 1e-9)


def test_from_matrix_matches_scipy_and_to_matrix_inverts_it():
    r = Rotation.random(500, random_state=7)
    turns = [Rotation.from_rotvec(a * np.pi * np.eye(3)[i]) for i in range(3) for a in (1.0, -1.0, 1.0 - 1e-9)]  # 180 degrees
    r = Rotation.concatenate([r, *turns, Rotation.identity()])
    m = r.as_matrix()
    q = quat.from_matrix(m)
    want = r.as_quat(scalar_first=True)
    assert np.allclose(np.abs(np.sum(q * want, axis=-1)), 1.0, atol=1e-12)  # the same rotation (q and -q)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0) and (q[:, 0] >= 0).all()
    np.testing.assert_allclose(quat.to_matrix(q), m, atol=1e-12)
    assert quat.from_matrix(m.reshape(5, 102, 3, 3)).shape == (5, 102, 4)


def test_from_axis_angle_matches_scipy():
    rng = np.random.default_rng(3)
    axis = rng.normal(size=(20, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(-np.pi, np.pi, size=20)
    q = quat.from_axis_angle(axis, angle)
    m = Rotation.from_rotvec(axis * angle[:, None]).as_matrix()
    v = rng.normal(size=(20, 3))
    assert np.allclose(quat.rotate(q, v), np.einsum("nij,nj->ni", m, v), atol=1e-12)
