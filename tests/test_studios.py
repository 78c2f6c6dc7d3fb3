"""The studios-dev pack as training data (issue #45): whole sources held out, clips on LaFAN1, the group's share."""

import zipfile

import numpy as np
import pytest
from helpers import SHARED, one_error_line

from tweenkit.model.data import WindowSampler, sparse_layout
from tweenkit.tasks import studios

PACK = SHARED / "data" / "studios-dev.zip"


@pytest.fixture(scope="module")
def pack():
    if not PACK.exists():
        pytest.skip("the studios-dev pack is not in ../shared")
    with zipfile.ZipFile(PACK) as z:
        yield z


@pytest.fixture(scope="module")
def train_set(pack):
    return studios.load(str(PACK))


def test_the_validation_sources_are_never_training_clips(pack):
    kinds = studios.catalogue(pack.read("README.md").decode())
    assert len(kinds) == 45  # every row of the README's table is read
    chosen = studios.training_clips(pack)
    assert chosen and all(kinds[n][0] not in studios.VALIDATION for n in chosen)
    held = {n for n, (source, _) in kinds.items() if source in studios.VALIDATION}
    assert len(held) == 32 and not held & set(chosen)


def test_training_clips_come_at_30_fps_on_lafan1_with_what_their_rig_lacks_masked(pack, train_set):
    assert set(train_set.groups) == {studios.GROUP}
    assert all(n.startswith("studios/") for n in train_set.names)
    assert not any("slimevr" in n for n in train_set.names)  # an armless rig no map fits is left out
    louise = train_set.names.index("studios/bvhmatlab_louise#0")
    assert len(train_set.rotations[louise]) == 900  # 2,998 frames at 100 fps, whole, at 30 fps
    for r, k in zip(train_set.rotations, train_set.known):
        assert r.shape[1:] == (22, 4) and np.allclose(np.linalg.norm(r, axis=-1), 1, atol=1e-4)
        assert 18 <= k.sum() < 22  # every rig lacks some of LaFAN1's joints (toes, spine joints)
    sampler = WindowSampler(train_set, seed=0, interpolation="cubic")
    batch = sampler.sample(4, sparse_layout(10, 3))
    assert batch.joints is not None and not batch.joints.all()


def test_a_config_naming_studios_without_the_pack_is_refused_in_one_line(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sources]\nmain = 0.5\nstudios = 0.5\n")
    one_error_line(cli("train", "--data", tmp_path, "-o", tmp_path / "run", "--config", bad), 2, "groups differ: studios")
    good = tmp_path / "good.toml"
    good.write_text(f'[train]\nstudios = "{PACK}"\n[sources]\nmain = 0.5\nstudios = 0.5\n')
    from tweenkit.tasks.train import TrainConfig

    assert TrainConfig.from_file(good).studios == str(PACK)
