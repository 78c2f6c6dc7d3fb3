"""Retargeting onto LaFAN1 and back, on real clips, with the figures the issue asks for."""

import json
import zipfile

import numpy as np
import pytest
from helpers import ASSETS, SPLIT, ZIP, need_shared, split_names

from tweenkit import formats
from tweenkit.core import metrics, quat
from tweenkit.core.clip import Clip, Skeleton, forward_kinematics
from tweenkit.errors import RetargetError
from tweenkit.formats.bvh import parse_bvh, read_bvh
from tweenkit.retarget import find_map, load_maps, onto_skeleton, retargeter_for, skeleton_retargeter

LAFAN = Skeleton.lafan1()
LIMBS = {
    "LeftForeArm",
    "LeftHand",
    "RightForeArm",
    "RightHand",
    "LeftLeg",
    "LeftFoot",
    "RightLeg",
    "RightFoot",
}  # child end of upper/lower arm and leg
# Bones from a joint to a child off its main chain: rigid offsets inside the pelvis and the rib
# cage. Their direction is fixed in the parent's frame, so only the rest geometry of the two rigs
# decides their angle; the tests check that this angle does not change over time. On Bandai the
# hips -> thigh branches sit at 0.949, the same left and right, so no pelvis rotation removes it;
# its chest -> shoulder branches meet the 0.99 and are held to it.
PELVIS_BRANCH = {"LeftUpLeg", "RightUpLeg"}
BRANCH = PELVIS_BRANCH | {"LeftShoulder", "RightShoulder"}


def bone_cosines(rt, clip):
    """Per mapped LaFAN1 bone: cosine per frame between source and LaFAN1 bone directions."""
    lafan = rt.to_lafan1(clip)
    _, ps = clip.global_transforms()
    ps = quat.rotate(rt.axis, ps)
    _, pt = lafan.global_transforms()
    out = {}
    for t in range(1, LAFAN.num_joints):
        p = int(LAFAN.parents[t])
        if t in rt.pairs and p in rt.pairs:
            ds = ps[:, rt.pairs[t]] - ps[:, rt.pairs[p]]
            dt = pt[:, t] - pt[:, p]
            n = np.linalg.norm(ds, axis=-1) * np.linalg.norm(dt, axis=-1)
            if np.all(n > 1e-9):
                out[LAFAN.names[t]] = np.sum(ds * dt, axis=-1) / n
    return out, lafan, ps, pt


def sliding(pos, feet):
    return metrics.foot_sliding(pos, feet, height=100.0)


@pytest.fixture(scope="module")
def bandai_test_clips():
    need_shared()
    with zipfile.ZipFile(ZIP) as z:
        return [parse_bvh(z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{n}.bvh").decode(), n) for n in split_names("test")]


def test_bandai_test_split_bone_directions_and_foot_sliding(bandai_test_clips):
    assert len(bandai_test_clips) == 262
    feet_t = [LAFAN.index(n) for n in ("LeftFoot", "LeftToe", "RightFoot", "RightToe")]
    worst_mean, worst_limb, worst_excess = 1.0, 1.0, 0.0
    total_src = total_tgt = 0.0
    for clip in bandai_test_clips:
        rt = retargeter_for(clip)
        assert rt.map.name == "bandai-namco"
        cos, lafan, ps, pt = bone_cosines(rt, clip)
        assert {"Spine", "Neck", "Head", "LeftArm", "LeftForeArm", "LeftHand", "LeftLeg", "LeftFoot", "LeftToe"} <= set(cos)
        for bone, c in cos.items():
            if bone in PELVIS_BRANCH:
                assert np.ptp(c) < 1e-6, (clip.meta, bone)  # rigid: the parent's rotation is carried exactly
                continue
            worst_mean = min(worst_mean, c.mean())
            if bone in LIMBS:
                worst_limb = min(worst_limb, c.min())
        feet_s = [rt.pairs[j] for j in feet_t]
        src = sliding(ps * rt.scale * rt.ratio, feet_s)
        tgt = sliding(pt, feet_t)
        total_src += src
        total_tgt += tgt
        worst_excess = max(worst_excess, tgt - 1.2 * src)
    assert worst_mean >= 0.99
    assert worst_limb >= 0.95
    # Over the split the retargeted feet slide no more than 1.2x the source's (scaled by the
    # hip-height ratio); per clip too, give or take 1 mm per frame for clips that stand still.
    assert total_tgt <= 1.2 * total_src
    assert worst_excess <= 0.1


def test_bandai_round_trip_rotations_and_end_effectors(bandai_test_clips):
    for clip in bandai_test_clips[::5]:
        rt = retargeter_for(clip)
        lafan = rt.to_lafan1(clip)
        rot, pos = rt.from_lafan1(lafan.rotations, lafan.positions, clip.rotations, clip.positions)
        g0, p0 = clip.global_transforms()
        g1, p1 = forward_kinematics(rot, pos, clip.skeleton.parents)
        mapped = list(rt.pairs.values())
        assert np.degrees(quat.angle(g0[:, mapped], g1[:, mapped])).max() < 1.0
        ends = [clip.skeleton.index(n) for n in ("Hand_L", "Hand_R", "Foot_L", "Foot_R", "Head")]
        assert np.linalg.norm(p0[:, ends] - p1[:, ends], axis=-1).max() * rt.scale < 1.0


REAL_FILES = {
    "bandai-namco": None,
    "mixamo": "bvh/ganimator_Joe_Walk-In-Circle.bvh",
    "mixamo-short-spine": "bvh/pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh",
    "cmu": "bvh/cmu_01_01_assimp.bvh",
    "cmu-3dsmax": "bvh/cmu_131_01_3dsmax.bvh",
    "cmu-daz": "bvh/cmu_08_01_trimmed_ganimator.bvh",
    "biovision": "bvh/Boxing_Toes_assimp.bvh",
    "biovision-chest2": "bvh/bvhpython_test_mocapbank.bvh",
    "khronos-figure": "usd/RiggedFigure_usdwg.usdz",
    "khronos-figure-reality-converter": "usd/CesiumMan_usdwg.usdz",
    "pixar-usdskel": "usd/pixar_testUsdImagingGLSkeleton_skeleton.usda",
}


@pytest.mark.parametrize("map_name, file", [(m, f) for m, f in REAL_FILES.items() if f])
def test_shipped_maps_on_real_files(map_name, file):
    clip = formats.read(ASSETS / file)
    rt = retargeter_for(clip)
    assert rt.map.name == map_name
    cos, lafan, _, pt = bone_cosines(rt, clip.frames(slice(0, 300)))
    chain = [b for b in cos if b not in BRANCH]
    assert len(chain) >= 10
    # Bone directions follow the source (bones whose source path has no extra joint are exact).
    assert np.mean([cos[b].mean() for b in chain]) > 0.995
    assert min(cos[b].mean() for b in chain) > 0.97
    # Heights come out in centimetres on LaFAN1's proportions, whatever the source units.
    hips = pt[:, 0, 1].mean()
    assert 60 < hips < 110


def lafan_clip_from(bandai_clip):
    return retargeter_for(bandai_clip).to_lafan1(bandai_clip)


def renamed(lafan: Clip, names: dict, extra_root: str | None = None, z_up: bool = False) -> Clip:
    """A LaFAN1 clip dressed as another rig: other joint names, optionally Z-up."""
    sk = Skeleton([names.get(n, n) for n in LAFAN.names], LAFAN.parents, LAFAN.offsets.copy())
    rot, pos = lafan.rotations.copy(), lafan.positions.copy()
    if z_up:
        to_z = quat.from_euler(np.array([90.0, 0, 0]), "XYZ")
        rot[:, 0] = quat.mul(to_z, rot[:, 0])
        pos[:, 0] = quat.rotate(to_z, pos[:, 0])
    return Clip(sk, rot, pos, fps=lafan.fps)


SMPL = {
    "Hips": "Pelvis",
    "LeftUpLeg": "L_Hip",
    "LeftLeg": "L_Knee",
    "LeftFoot": "L_Ankle",
    "LeftToe": "L_Foot",
    "RightUpLeg": "R_Hip",
    "RightLeg": "R_Knee",
    "RightFoot": "R_Ankle",
    "RightToe": "R_Foot",
    "Spine": "Spine1",
    "Spine1": "Spine2",
    "Spine2": "Spine3",
    "Neck": "Neck",
    "Head": "Head",
    "LeftShoulder": "L_Collar",
    "LeftArm": "L_Shoulder",
    "LeftForeArm": "L_Elbow",
    "LeftHand": "L_Wrist",
    "RightShoulder": "R_Collar",
    "RightArm": "R_Shoulder",
    "RightForeArm": "R_Elbow",
    "RightHand": "R_Wrist",
}
UNREAL = {
    "Hips": "pelvis",
    "LeftUpLeg": "thigh_l",
    "LeftLeg": "calf_l",
    "LeftFoot": "foot_l",
    "LeftToe": "ball_l",
    "RightUpLeg": "thigh_r",
    "RightLeg": "calf_r",
    "RightFoot": "foot_r",
    "RightToe": "ball_r",
    "Spine": "spine_01",
    "Spine1": "spine_02",
    "Spine2": "spine_03",
    "Neck": "neck_01",
    "Head": "head",
    "LeftShoulder": "clavicle_l",
    "LeftArm": "upperarm_l",
    "LeftForeArm": "lowerarm_l",
    "LeftHand": "hand_l",
    "RightShoulder": "clavicle_r",
    "RightArm": "upperarm_r",
    "RightForeArm": "lowerarm_r",
    "RightHand": "hand_r",
}


@pytest.mark.parametrize(
    "map_name, names, z_up", [("smpl", SMPL, False), ("unreal-mannequin", UNREAL, True), ("lafan1", {}, False)]
)
def test_maps_without_a_real_file(map_name, names, z_up, bandai_test_clips):
    """SMPL's and the UE mannequin's documented joint lists (and LaFAN1 itself) on real motion."""
    lafan = lafan_clip_from(bandai_test_clips[0])
    rig = renamed(lafan, names, z_up=z_up)
    rt = retargeter_for(rig)
    assert rt.map.name == map_name
    back = rt.to_lafan1(rig)
    g0, p0 = lafan.global_transforms()
    g1, p1 = back.global_transforms()
    # Same proportions, so the motion must come back unchanged (identity up to float error).
    assert np.abs(p0 - p1).max() < 1e-3  # cm
    assert np.degrees(quat.angle(g0, g1)).max() < 1e-4


def test_every_map_is_exercised():
    tested = {m for m, f in REAL_FILES.items()} | {"smpl", "unreal-mannequin", "lafan1"}
    assert {m.name for m in load_maps()} == tested


@pytest.mark.parametrize("file", ["ganimator_Elephant_idle1.bvh", "ganimator_Crabnew_Crab-dance-long.bvh"])
def test_no_map_fits_a_quadruped(file, cli, tmp_path):
    out = tmp_path / "o.bvh"
    res = cli("retarget", ASSETS / "bvh" / file, "-o", out)
    assert res.exit_code == 1 and not out.exists()
    assert "no retarget map fits this skeleton" in res.output and "closest maps:" in res.output and "lacks" in res.output
    assert "not recognised as a humanoid by its shape" in res.output
    with pytest.raises(RetargetError):
        find_map(read_bvh(ASSETS / "bvh" / file).skeleton)


def test_retarget_cli_writes_lafan1(cli, tmp_path):
    out = tmp_path / "joe_lafan1.bvh"
    res = cli("retarget", ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh", "-o", out)
    assert res.exit_code == 0, res.output
    clip = read_bvh(out)
    assert clip.skeleton.names == LAFAN.names and np.allclose(clip.skeleton.offsets, LAFAN.offsets, atol=1e-5)
    assert find_map(clip.skeleton).name == "lafan1"


@pytest.mark.slow
def test_lafan1_layout_export_of_the_whole_dataset(tmp_path):
    need_shared()
    from tweenkit.tasks.lafan1_layout import export_lafan1_layout

    out = tmp_path / "lafan1"
    summary = export_lafan1_layout(ZIP, out, SPLIT, workers=2)
    assert summary == {"written": 2902, "failed": 0, "errors": {}}
    files = sorted(out.glob("*.bvh"))
    assert len(files) == 2902
    subjects = {f.stem.split("_")[1] for f in files}
    assert subjects == {"subject1", "subject2", "subject3", "subject4", "subject5"}
    assert all(f.stem.count("_") == 1 for f in files)
    assert len([f for f in files if f.stem.endswith("subject5")]) == len(split_names("test"))
    for f in files:
        clip = read_bvh(f)
        assert clip.skeleton.names == LAFAN.names


# --- twist calibration: the same motion reaches LaFAN1 the same way from every rig (issue #10) ---------------


def reframed(clip: Clip, seed: int) -> Clip:
    """The same motion on a rig whose every joint frame is turned by a random rotation (another
    rig's conventions: the zero pose, the twist of every bone and the offsets change; the motion does not)."""
    sk = clip.skeleton
    rng = np.random.default_rng(seed)
    x = quat.normalize(rng.normal(size=(sk.num_joints, 4)))
    x[0] = quat.IDENTITY
    par = np.where(sk.parents >= 0, sk.parents, 0)
    x_par = np.where((sk.parents >= 0)[:, None], x[par], quat.IDENTITY)
    rot = quat.mul(quat.conj(x_par), quat.mul(clip.rotations, x))
    pos = quat.rotate(quat.conj(x_par), clip.positions)
    offsets = quat.rotate(quat.conj(x_par), sk.offsets)
    new = Skeleton(list(sk.names), sk.parents, offsets)
    return Clip(new, rot, pos, fps=clip.fps, translated=clip.translated)


def test_twist_calibration_makes_the_lafan1_clip_independent_of_the_rigs_joint_frames(bandai_test_clips):
    for i, clip in enumerate(bandai_test_clips[::60]):
        other = reframed(clip, seed=i)
        _, p0 = clip.global_transforms()
        _, p1 = other.global_transforms()
        assert np.abs(p0 - p1).max() < 1e-6  # the very same motion
        a, b = retargeter_for(clip).to_lafan1(clip), retargeter_for(other).to_lafan1(other)
        assert np.degrees(quat.angle(a.rotations, b.rotations)).max() < 0.5
        # Without calibration the two rigs' T-poses disagree about how each bone is turned.
        raw = skeleton_retargeter(other.skeleton).to_lafan1(other)
        assert np.degrees(quat.angle(a.rotations, raw.rotations)).max() > 20.0


def test_calibrated_knees_and_elbows_bend_about_the_canonical_axes(bandai_test_clips):
    """Knees bend about +X, the left elbow about -Y, the right about +Y (T-pose facing +Z), on Bandai-Namco
    (whose right leg came out turned 180 degrees and its arms 90 before calibration) and on a CMU and a Mixamo rig."""
    clips = [
        bandai_test_clips[0],
        formats.read(ASSETS / "bvh" / "cmu_01_01_assimp.bvh").frames(slice(0, 600)),
        formats.read(ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"),
    ]
    hinge = {"LeftLeg": [1, 0, 0], "RightLeg": [1, 0, 0], "LeftForeArm": [0, -1, 0], "RightForeArm": [0, 1, 0]}
    for clip in clips:
        rt = retargeter_for(clip)
        lafan = rt.to_lafan1(clip)
        g, _ = lafan.global_transforms()
        d = quat.mul(g, quat.conj(rt.t_rot))
        for name, axis in hinge.items():
            j = LAFAN.index(name)
            e = quat.mul(quat.conj(d[:, LAFAN.parents[j]]), d[:, j])
            e = e * np.sign(e[:, :1])
            bent = 2 * np.arccos(np.clip(e[:, 0], -1, 1)) > np.radians(20)
            mean_axis = (e[bent, 1:] / np.linalg.norm(e[bent, 1:], axis=-1, keepdims=True)).mean(axis=0)
            assert np.dot(mean_axis, axis) > 0.85, (clip.skeleton.names[0], name, mean_axis)


RIG_FILES = {m: f for m, f in REAL_FILES.items() if f}


@pytest.mark.parametrize("map_name", sorted(RIG_FILES))
def test_bandai_to_lafan1_to_rig_to_lafan1_gives_the_lafan1_clip_back(map_name, bandai_test_clips):
    """A rig with all 22 LaFAN1 joints gives every local rotation back. A rig with fewer (one spine joint,
    no clavicles) cannot carry the joints it lacks; the joints it has keep their global rotation within
    10 degrees (9.2 measured, the head of the one-spine-joint rig: its calibration is judged against a
    neck that had to be reconstructed)."""
    rig = formats.read(ASSETS / RIG_FILES[map_name]).skeleton
    for clip in bandai_test_clips[::90]:
        lafan = retargeter_for(clip).to_lafan1(clip)
        on_rig = onto_skeleton(lafan, rig, map_name)
        rt = retargeter_for(on_rig)
        assert rt.map.name == map_name
        back = rt.to_lafan1(on_rig)
        mapped = sorted(rt.pairs)
        if len(mapped) == 22:
            assert np.degrees(quat.angle(lafan.rotations, back.rotations)).max() < 1.0
            continue
        g0, _ = lafan.global_transforms()
        g1, _ = back.global_transforms()
        assert np.degrees(quat.angle(g0[:, mapped], g1[:, mapped])).max() < 10.0


def test_export_lafan1_verb_and_its_old_spelling(cli, bandai_clips, tmp_path):
    names = [p.stem for p in bandai_clips]
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"clips": {"train": names[:5], "test": names[5:]}}))
    folder = bandai_clips[0].parent
    res = cli("export", "lafan1", folder, "-o", tmp_path / "new", "--split", split)
    assert res.exit_code == 0, res.output
    written = sorted(p.name for p in (tmp_path / "new").glob("*.bvh"))
    assert len(written) == len(names) and sum(n.endswith("subject5.bvh") for n in written) == len(names) - 5
    old = cli("retarget", folder, "-o", tmp_path / "old", "--layout", "lafan1", "--split", split)
    assert old.exit_code == 0 and "now: tweenkit export lafan1" in old.output
    assert sorted(p.name for p in (tmp_path / "old").glob("*.bvh")) == written
    for name in written:
        assert (tmp_path / "old" / name).read_bytes() == (tmp_path / "new" / name).read_bytes()
