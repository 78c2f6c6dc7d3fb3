"""The varied-motion pack as training data (issue #23): takes, held-out split, rates, masks, source shares."""

import re
import zipfile
from collections import Counter

import numpy as np
import pytest
from helpers import ROOT, SHARED, one_error_line

from tweenkit.core.clip import Skeleton
from tweenkit.model.data import LafanSet, WindowSampler, layout_kind, layout_shares, sparse_layout, transition_layout
from tweenkit.tasks import varied

PACK = SHARED / "data" / "varied-motion.zip"


@pytest.fixture(scope="module")
def pack():
    if not PACK.exists():
        pytest.skip("the varied-motion pack is not in ../shared")
    with zipfile.ZipFile(PACK) as z:
        yield z


@pytest.fixture(scope="module")
def val(pack):
    return varied.load(str(PACK), "val")


def test_whole_takes_of_every_category_are_held_out(pack):
    found = varied.takes(pack)
    parts = varied.split(found)
    assert {t.category for t in parts["val"]} == set(varied.CATEGORIES)
    assert not {t.member for t in parts["train"]} & {t.member for t in parts["val"]}  # whole takes, never shared
    assert len(parts["train"]) + len(parts["val"]) == len(found) == 81
    salsa = {t.name for t in found if t.category == "salsa"}
    assert not salsa & {"salsa/01", "salsa/10", "salsa/16", "salsa/25"}  # the judged salsa takes are not in the pack


def test_takes_come_at_30_fps_on_lafan1_with_what_their_rig_lacks_masked(val):
    assert set(val.groups) == set(varied.CATEGORIES)
    assert all(r.shape[1:] == (22, 4) and len(r) >= varied.MIN_FRAMES for r in val.rotations)
    names = Skeleton.lafan1().names
    lacks = {g: {n for n, k in zip(names, kn) if not k} for g, kn in zip(val.groups, val.known)}
    assert {"LeftToe", "RightToe"} <= lacks["idle"] and {"LeftShoulder", "RightShoulder"} <= lacks["idle"]
    assert {"LeftShoulder", "RightShoulder", "LeftToe", "RightToe"} <= lacks["deepmimic"]
    assert "LeftHand" not in lacks["salsa"] and "Head" not in lacks["idle"]
    for rot, pos in zip(val.rotations, val.positions):
        _, g = forward(rot, pos)
        assert np.linalg.norm(np.diff(g, axis=0), axis=-1).max() * 30 / 100 < varied.JUMP_M_PER_S  # glitches cut out


def forward(rot, pos):
    from tweenkit.core.clip import forward_kinematics

    return forward_kinematics(rot, pos, Skeleton.lafan1().parents)


def test_cmu_takes_play_at_their_true_rate(pack):
    take = next(t for t in varied.takes(pack) if t.name == "salsa/03")
    clip = varied.read_take(pack, take)
    assert clip.fps == 60.0  # the header's 120 fps is twice the motion's rate
    header = re.search(r"Frame Time:\s*([0-9.eE+-]+)", pack.read(take.member).decode())
    assert round(1 / float(header[1])) == 120


def test_groups_are_drawn_in_their_shares_and_carry_their_masks(val):
    shares = {"idle": 0.1, "salsa": 0.2, "martial": 0.2, "indian": 0.2, "deepmimic": 0.3}
    sampler = WindowSampler(val, seed=1, shares=shares)
    drawn = Counter()
    for _ in range(40):
        starts, clips = sampler._starts(64, np.maximum(sampler.lengths - 30, 0), "sparse")
        drawn.update(val.groups[c] for c in clips)
    total = sum(drawn.values())
    for group, share in shares.items():
        assert abs(drawn[group] / total - share) < 0.05, (group, drawn)
    batch = sampler.sample(16)
    assert batch.joints.shape == (16, 22) and not batch.joints.all()
    plain = WindowSampler(LafanSet(val.names, val.rotations, val.positions, val.skeleton), seed=1).sample(4)
    assert plain.joints is None  # one rig: nothing masked


def test_each_layout_draws_its_own_sources(val):
    per_layout = {
        "transition": {"idle": 1.0, "salsa": 0.0, "martial": 0.0, "indian": 0.0, "deepmimic": 0.0},
        "long": {"idle": 0.0, "salsa": 0.0, "martial": 0.0, "indian": 0.0, "deepmimic": 1.0},
        "sparse": {"idle": 0.0, "salsa": 0.5, "martial": 0.5, "indian": 0.0, "deepmimic": 0.0},
    }
    sampler = WindowSampler(val, seed=2, shares=per_layout)
    drawn = {}
    for layout in (transition_layout(20), transition_layout(60), sparse_layout(10, 2)):
        kind = layout_kind(layout[1])
        batch = sampler.sample(64, layout)
        drawn[kind] = batch.joints  # each category's rig lacks its own joints: the mask says where a window came from
    idle, deepmimic, cmu = (val.known[val.groups.index(g)] for g in ("idle", "deepmimic", "salsa"))
    assert (drawn["transition"] == idle).all() and (drawn["long"] == deepmimic).all()
    assert (drawn["sparse"] == cmu).all()  # salsa and martial arts: the CMU rig's joints


def test_layouts_are_told_apart_and_bad_share_tables_are_refused():
    assert [layout_kind(transition_layout(n)[1]) for n in (5, 44, 45, 88)] == ["transition"] * 2 + ["long"] * 2
    assert {layout_kind(sparse_layout(k, g)[1]) for k in (5, 10, 30) for g in (2, 3)} == {"sparse"}
    flat = {"main": 1.0}
    assert layout_shares(flat) == dict.fromkeys(("transition", "sparse", "long"), flat)
    with pytest.raises(ValueError, match="one table for each"):
        layout_shares({"sparse": flat, "transition": flat})
    with pytest.raises(ValueError, match="one table for each"):
        layout_shares({"sparse": flat, "transition": flat, "long": flat, "main": 0.5})


@pytest.mark.parametrize(
    "sources, words",
    [
        ("[sources.sparse]\nmain = 0.5\nsalsa = 0.5\n", "one table for each of transition, sparse, long"),
        ("[sources]\nmain = 0.5\nsalsa = 0.5\n", "groups differ: deepmimic, idle, indian, martial"),
        ("[sources]\nmain = 0.5\nsamba = 0.5\n", "groups differ: deepmimic, idle, indian, martial, salsa, samba"),
        ("[sources]\nmain = 0\nidle = 0\nsalsa = 0\nmartial = 0\nindian = 0\ndeepmimic = 0\n", "add up to nothing"),
    ],
)
def test_a_config_whose_sources_training_cannot_draw_is_refused_in_one_line(cli, tmp_path, sources, words):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'[train]\nvaried = "{PACK}"\n' + sources)
    res = cli("train", "--data", tmp_path, "-o", tmp_path / "run", "--config", bad)
    one_error_line(res, 2, str(bad), words)  # before any data is read: tmp_path holds none
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("path", sorted((ROOT / "configs").glob("*.toml")), ids=lambda p: p.name)
def test_every_training_config_is_accepted(path):
    from tweenkit.tasks.train import TrainConfig

    assert TrainConfig.from_file(path).steps > 0  # a bad table or setting would stop `make train-*` only once it ran


def test_sources_without_the_varied_pack_name_only_main(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sources]\nmain = 0.5\nsalsa = 0.5\n")
    one_error_line(cli("train", "--data", tmp_path, "-o", tmp_path / "run", "--config", bad), 2, "groups differ: salsa")


def test_the_loss_ignores_the_joints_a_rig_lacks():
    torch = pytest.importorskip("torch")
    from tweenkit.model.losses import twtr_loss

    sk = Skeleton.lafan1()
    B, T, J = 2, 12, sk.num_joints
    gen = torch.Generator().manual_seed(0)
    gt_q = torch.nn.functional.normalize(torch.randn(B, T, J, 4, generator=gen), dim=-1)
    gt_p, gt_v = torch.randn(B, T, 3, generator=gen), torch.randn(B, T, 3, generator=gen)
    unknown = torch.zeros(B, T, dtype=torch.bool)
    unknown[:, 3:9] = True
    joints = torch.ones(B, J, dtype=torch.bool)
    toe = sk.names.index("LeftToe")
    joints[:, toe] = False  # a leaf: nothing else hangs on it
    offsets, parents = torch.as_tensor(sk.offsets, dtype=torch.float32), sk.parents
    pred_q = gt_q.clone()
    base, _ = twtr_loss(pred_q, gt_p, gt_v, gt_q, gt_p, gt_v, unknown, offsets, parents, joints=joints)
    pred_q[:, :, toe] = torch.nn.functional.normalize(torch.randn(B, T, 4, generator=gen), dim=-1)
    masked, _ = twtr_loss(pred_q, gt_p, gt_v, gt_q, gt_p, gt_v, unknown, offsets, parents, joints=joints)
    counted, _ = twtr_loss(pred_q, gt_p, gt_v, gt_q, gt_p, gt_v, unknown, offsets, parents)
    assert float(masked) == pytest.approx(float(base), abs=1e-6) and float(counted) > float(base) + 1e-3
