"""The benchmark against the LaFAN1 benchmark code's definitions, written out here independently.

The reference below follows the official LaFAN1 code (extract.get_lafan1_set,
utils.rotate_at_frame, utils.interpolate_local, benchmarks.fast_npss): windows, centring,
facing, zero-velocity and SLERP, L2Q / L2P / NPSS, in its own quaternion helpers.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import ZIP, need_shared, split_names
from scipy.spatial.transform import Rotation
from test_metrics import reference_npss

from tweenkit.tasks.lafan1_layout import export_lafan1_layout

# --- reference implementation (LaFAN1 benchmark code) ------------------------------------


def qmul(x, y):
    x0, x1, x2, x3 = x[..., 0:1], x[..., 1:2], x[..., 2:3], x[..., 3:4]
    y0, y1, y2, y3 = y[..., 0:1], y[..., 1:2], y[..., 2:3], y[..., 3:4]
    return np.concatenate(
        [
            y0 * x0 - y1 * x1 - y2 * x2 - y3 * x3,
            y0 * x1 + y1 * x0 - y2 * x3 + y3 * x2,
            y0 * x2 + y1 * x3 + y2 * x0 - y3 * x1,
            y0 * x3 - y1 * x2 + y2 * x1 + y3 * x0,
        ],
        axis=-1,
    )


def qmul_vec(q, x):
    t = 2.0 * np.cross(q[..., 1:], x)
    return x + q[..., 0][..., None] * t + np.cross(q[..., 1:], t)


def qinv(q):
    return np.asarray([1, -1, -1, -1], dtype=np.float32) * q


def qnorm(x):
    return x / np.sqrt(np.sum(x * x, axis=-1, keepdims=True))


def quat_fk(lrot, lpos, parents):
    gp, gr = [lpos[..., :1, :]], [lrot[..., :1, :]]
    for i in range(1, len(parents)):
        gp.append(qmul_vec(gr[parents[i]], lpos[..., i : i + 1, :]) + gp[parents[i]])
        gr.append(qmul(gr[parents[i]], lrot[..., i : i + 1, :]))
    return np.concatenate(gr, axis=-2), np.concatenate(gp, axis=-2)


def quat_ik(grot, gpos, parents):
    res = [
        np.concatenate([grot[..., :1, :], qmul(qinv(grot[..., parents[1:], :]), grot[..., 1:, :])], axis=-2),
        np.concatenate(
            [gpos[..., :1, :], qmul_vec(qinv(grot[..., parents[1:], :]), gpos[..., 1:, :] - gpos[..., parents[1:], :])], axis=-2
        ),
    ]
    return res


def quat_between(x, y):
    res = np.concatenate(
        [np.sqrt(np.sum(x * x, axis=-1) * np.sum(y * y, axis=-1))[..., None] + np.sum(x * y, axis=-1)[..., None], np.cross(x, y)],
        axis=-1,
    )
    return res


def remove_quat_discontinuities(rotations):
    rots_inv = -rotations
    for i in range(1, rotations.shape[0]):
        replace_mask = np.sum(rotations[i - 1 : i] * rotations[i : i + 1], axis=-1) < np.sum(
            rotations[i - 1 : i] * rots_inv[i : i + 1], axis=-1
        )
        replace_mask = replace_mask[..., None]
        rotations[i] = replace_mask * rots_inv[i] + (1.0 - replace_mask) * rotations[i]
    return rotations


def read_lafan_bvh(path):
    """LaFAN1-style BVH: every joint 6 channels, rotations listed Z Y X."""
    lines = Path(path).read_text().splitlines()
    parents, offsets, stack, in_end = [], [], [], False
    for line in lines:
        tok = line.split()
        if not tok:
            continue
        if tok[0] in ("ROOT", "JOINT"):
            parents.append(stack[-1] if stack else -1)
            stack.append(len(parents) - 1)
        elif tok[0] == "End":
            in_end = True
        elif tok[0] == "OFFSET" and not in_end:
            offsets.append([float(v) for v in tok[1:4]])
        elif tok[0] == "}":
            if in_end:
                in_end = False
            else:
                stack.pop()
        elif tok[0] == "MOTION":
            break
    start = next(i for i, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    data = np.loadtxt(lines[start:]).reshape(-1, len(parents), 6)
    pos = data[..., :3]
    euler = data[..., 3:]  # Z Y X
    quats = (
        Rotation.from_euler("ZYX", euler.reshape(-1, 3), degrees=True).as_quat(scalar_first=True).reshape(pos.shape[:-1] + (4,))
    )
    return remove_quat_discontinuities(quats), pos, np.array(parents), np.array(offsets)


def get_set(files, window, offset, npast=10):
    X, Q = [], []
    for f in files:
        quats, pos, parents, offsets = read_lafan_bvh(f)
        i = 0
        while i + window < pos.shape[0]:
            X.append(pos[i : i + window])
            Q.append(quats[i : i + window])
            i += offset
    X, Q = np.asarray(X), np.asarray(Q)
    xzs = np.mean(X[:, :, 0, ::2], axis=1, keepdims=True)
    X[:, :, 0, 0] = X[:, :, 0, 0] - xzs[..., 0]
    X[:, :, 0, 2] = X[:, :, 0, 2] - xzs[..., 1]
    global_q, global_x = quat_fk(Q, X, parents)
    key_glob_Q = global_q[:, npast - 1 : npast, 0:1, :]
    forward = np.array([1, 0, 1])[None, None, None, :] * qmul_vec(key_glob_Q, np.array([0, 1, 0])[None, None, None, :])
    forward = forward / np.linalg.norm(forward, axis=-1, keepdims=True)
    yrot = qnorm(quat_between(np.array([1, 0, 0]), forward))
    new_glob_Q = qmul(qinv(yrot), global_q)
    new_glob_X = qmul_vec(qinv(yrot), global_x)
    Q, X = quat_ik(new_glob_Q, new_glob_X, parents)
    return X, Q, parents, offsets


def slerp_ref(x, y, a):
    len_ = np.sum(x * y, axis=-1)
    neg = len_ < 0.0
    len_[neg] = -len_[neg]
    y[neg] = -y[neg]
    a = np.zeros_like(x[..., 0]) + a
    amount0, amount1 = np.zeros(a.shape), np.zeros(a.shape)
    linear = (1.0 - len_) < 0.01
    omegas = np.arccos(len_[~linear])
    sinoms = np.sin(omegas)
    amount0[linear] = 1.0 - a[linear]
    amount0[~linear] = np.sin((1.0 - a[~linear]) * omegas) / sinoms
    amount1[linear] = a[linear]
    amount1[~linear] = np.sin(a[~linear] * omegas) / sinoms
    return amount0[..., None] * x + amount1[..., None] * y


def reference_benchmark(train_files, test_files, lengths=(5, 15, 30, 45), n_past=10, n_future=10):
    xtrain, qtrain, parents, offsets = get_set(train_files, 50, 20)
    _, x_glbl = quat_fk(qtrain, xtrain, parents)
    flat = x_glbl.reshape([x_glbl.shape[0], x_glbl.shape[1], -1]).transpose([0, 2, 1])
    x_mean = np.mean(flat, axis=(0, 2), keepdims=True)
    x_std = np.std(flat, axis=(0, 2), keepdims=True)
    X, Q, parents, offsets = get_set(test_files, 65, 40)
    res = {}
    for n in lengths:
        w = n + n_past + n_future
        cx, cq = X[:, :w], Q[:, :w]
        B = cx.shape[0]
        gt_local_poses = np.concatenate([cx[:, :, 0:1], np.tile(offsets[None, None, 1:], [B, w, 1, 1])], axis=2)
        trans_gt_q, trans_gt_x = quat_fk(cq[:, n_past:-n_future], gt_local_poses[:, n_past:-n_future], parents)
        to_flat = lambda x: x.reshape((x.shape[0], -1, len(parents) * 3)).transpose([0, 2, 1])  # noqa: E731
        gt_x = (to_flat(trans_gt_x) - x_mean) / x_std
        zq = np.repeat(cq[:, n_past - 1 : n_past], n, axis=1)
        zx = np.repeat(gt_local_poses[:, n_past - 1 : n_past], n, axis=1)
        ws = np.linspace(0.0, 1.0, num=n + 2)
        start_p, end_p = gt_local_poses[:, n_past - 1][:, None], gt_local_poses[:, -n_future][:, None]
        ip = start_p + ws[None, :, None, None] * (end_p - start_p)
        iq = np.stack([qnorm(slerp_ref(qnorm(cq[:, n_past - 1]), qnorm(cq[:, -n_future].copy()), wi)) for wi in ws], axis=1)
        for name, (pq, px) in {"zerovel": (zq, zx), "slerp": (iq[:, 1:-1], ip[:, 1:-1])}.items():
            gq, gx = quat_fk(pq, px, parents)
            res[(name, n, "l2q")] = np.mean(np.sqrt(np.sum((gq - trans_gt_q) ** 2.0, axis=(2, 3))))
            res[(name, n, "l2p")] = np.mean(np.sqrt(np.sum(((to_flat(gx) - x_mean) / x_std - gt_x) ** 2.0, axis=1)))
            res[(name, n, "npss")] = reference_npss(trans_gt_q.reshape(B, n, -1), gq.reshape(B, n, -1))
    return res


# --- the tests -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lafan_layout(tmp_path_factory):
    need_shared()
    root = tmp_path_factory.mktemp("lafan")
    train, test = split_names("train")[::60], split_names("test")[::12]
    split = root / "split.json"
    split.write_text(json.dumps({"clips": {"train": train, "test": test}}))
    out = root / "lafan1"
    assert export_lafan1_layout(ZIP, out, split, workers=2)["failed"] == 0
    return out


def test_baselines_match_the_lafan1_benchmark_code(lafan_layout, cli, tmp_path):
    out = tmp_path / "bench.json"
    res = cli("benchmark", "--data", lafan_layout, "--report", out)
    assert res.exit_code == 0, res.output
    # Without a terminal the table is printed whole, as Markdown (CI logs cut rich tables to 80 columns).
    assert "…" not in res.output and "| method | L2Q 5 |" in res.output and "| zerovel |" in res.output
    ours = json.loads(out.read_text())
    assert ours["split"].startswith("LaFAN1 subjects")
    files = sorted(lafan_layout.glob("*.bvh"))
    ref = reference_benchmark(
        [f for f in files if not f.stem.endswith("subject5")], [f for f in files if f.stem.endswith("subject5")]
    )
    for (method, n, metric), value in ref.items():
        got = ours["results"][method][str(n)][metric]
        assert abs(got - value) <= 1e-3 * abs(value), (method, n, metric, got, value)
    assert ours["windows"]["test"] > 0 and ours["clips"]["test"] == len(split_names("test")[::12])


def test_bad_benchmark_inputs(cli, tmp_path, lafan_layout):
    out = tmp_path / "b.json"
    res = cli("benchmark", "--data", lafan_layout, "--methods", "slerp,nope", "--report", out)
    assert res.exit_code == 2 and "unknown method 'nope'" in res.output and not out.exists()
    short = tmp_path / "short"
    short.mkdir()
    text = next(lafan_layout.glob("*subject5.bvh")).read_text()
    head, motion = text.split("MOTION\n")
    rows = motion.splitlines()[2:][:30]
    for name in ("walk_subject1.bvh", "walk_subject5.bvh"):
        (short / name).write_text(head + "MOTION\nFrames: 30\nFrame Time: 0.033333\n" + "\n".join(rows) + "\n")
    res = cli("benchmark", "--data", short, "--report", out)
    assert res.exit_code == 2 and "no test clip is longer than 65 frames" in res.output and not out.exists()
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"clips": {"train": ["walk_subject1"], "test": ["missing_clip"]}}))
    res = cli("benchmark", "--data", short, "--split", split, "--report", out)
    assert res.exit_code == 1 and "the split names 1 clips that are not in" in res.output and not out.exists()
    assert len(res.output.strip().splitlines()) == 1
