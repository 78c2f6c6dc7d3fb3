"""DeepMimic reference motions read as clips for training (issue #23): real files from the varied-motion pack."""

import json
import zipfile

import numpy as np
import pytest
from helpers import SHARED

from tweenkit.errors import FormatError
from tweenkit.retarget import retargeter_for
from tweenkit.tasks import deepmimic

PACK = SHARED / "data" / "varied-motion.zip"
ROOT = "varied-motion/deepmimic/"


@pytest.fixture(scope="module")
def pack():
    if not PACK.exists():
        pytest.skip("the varied-motion pack is not in ../shared")
    with zipfile.ZipFile(PACK) as z:
        skeleton, kinds = deepmimic.character(z.read(ROOT + "characters/humanoid3d.txt").decode(), "humanoid3d.txt")
        motions = {n: z.read(n).decode() for n in z.namelist() if n.startswith(ROOT + "motions/") and n.endswith(".txt")}
    return skeleton, kinds, motions


def test_every_motion_reads_and_stands_on_the_ground(pack):
    skeleton, kinds, motions = pack
    assert len(motions) == 20 and skeleton.num_joints == 15
    for name, text in motions.items():
        clip = deepmimic.motion(text, skeleton, kinds, name)
        frames = json.loads(text)["Frames"]
        assert clip.num_frames == len(frames) and 15 < clip.fps < 125, name
        assert np.isclose(clip.frame_times[-1], sum(f[0] for f in frames[:-1]))  # each frame at its own time
        _, pos = clip.global_transforms()
        ankles = [skeleton.names.index(n) for n in ("left_ankle", "right_ankle")]
        assert -3 < pos[:, ankles, 1].min() < 15, name  # cm: an ankle comes near the floor (Y = 0) in every clip
        assert np.allclose(np.linalg.norm(clip.rotations, axis=-1), 1.0)
    walk = deepmimic.motion(motions[ROOT + "motions/humanoid3d_walk.txt"], skeleton, kinds, "walk")
    travel = np.linalg.norm(walk.positions[-1, 0, [0, 2]] - walk.positions[0, 0, [0, 2]])
    assert 50 < travel < 300  # about 1.3 s of walking, in cm
    knee = skeleton.names.index("left_knee")
    assert np.allclose(walk.rotations[:, knee, 1:3], 0.0)  # a revolute knee turns about its Z axis only


def test_retargeted_by_shape_with_the_lafan1_joints_it_lacks_named(pack):
    skeleton, kinds, motions = pack
    clip = deepmimic.motion(motions[ROOT + "motions/humanoid3d_run.txt"], skeleton, kinds, "run")
    rt = retargeter_for(clip)
    assert rt.map.found == "by shape"
    assert {"LeftToe", "RightToe", "LeftShoulder", "RightShoulder"} <= set(rt.missing)
    assert not {"LeftFoot", "RightFoot", "LeftHand", "RightHand", "Head", "Hips"} & set(rt.missing)
    lafan = rt.to_lafan1(clip)
    _, pos = lafan.global_transforms()
    assert 140 < pos[:, lafan.skeleton.names.index("Head"), 1].mean() < 190  # a grown-up's head height, Y up, in cm


def test_a_broken_motion_file_is_one_clear_error(pack):
    skeleton, kinds, _ = pack
    with pytest.raises(FormatError, match="frames of 44 finite numbers"):
        deepmimic.motion(json.dumps({"Frames": [[0.03] * 43, [0.03] * 43]}), skeleton, kinds, "short.txt")
    with pytest.raises(FormatError, match="not a DeepMimic motion file"):
        deepmimic.motion("{}", skeleton, kinds, "empty.txt")
