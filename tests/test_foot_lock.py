"""Foot-contact clean-up (``--foot-lock``): planted feet stay put, keys and everything but the legs unchanged."""

import json

import numpy as np
import pytest
from helpers import ASSETS, clip_report

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.core.keys import KeySpec
from tweenkit.methods.foot_lock import keep_above_keys, legs_of, lock_feet
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip
from tweenkit.report.completion import mapped_joints


def _swaying_stance(bandai_clips, up: int):
    """A real standing pose (Bandai-Namco, both feet on the ground) as keys at frames 0 and 20; between
    them the whole body sways 5 cm sideways and back, the feet sliding with it (as an in-between might).
    ``up`` 2: the whole clip turned to stand along Z."""
    clip = formats.read(bandai_clips[0]).frames(np.zeros(21, dtype=np.int64))
    rotations, positions = clip.rotations.copy(), clip.positions.copy()
    positions[:, 0, 0] += 5.0 * np.sin(np.pi * np.arange(21) / 20)
    if up == 2:  # Y up -> Z up: +90 degrees about X
        turn = quat.from_euler(np.array([90.0, 0.0, 0.0]), "xyz")
        rotations[:, 0] = quat.mul(turn, rotations[:, 0])
        positions[:, 0] = quat.rotate(turn, positions[:, 0])
    return clip.replace(rotations=rotations, positions=positions, times=None)


@pytest.mark.parametrize("up", [1, 2])
def test_a_planted_foot_is_held_where_the_keys_put_it(bandai_clips, up):
    clip = _swaying_stance(bandai_clips, up)
    sk = clip.skeleton
    joints = mapped_joints(formats.read(bandai_clips[0]))[0]
    legs = legs_of(joints)
    keys = np.array([0, 20])
    out, changed = lock_feet(clip, keys, legs, up)
    grot_before, before = clip.global_transforms()
    grot, after = out.global_transforms()
    assert changed == 19 and len(legs) == 2
    leg_joints = {j for leg in legs for j in (leg.hip, leg.knee, leg.ankle)}
    for j in [joints[n] for n in ("LeftFoot", "LeftToe", "RightFoot", "RightToe")]:
        assert np.ptp(before[:, j, up]) < 1e-6  # standing: the feet keep their height along up
        assert np.abs(before[:, j, 0] - before[0, j, 0]).max() > 4.9  # it slid with the body
        assert np.abs(after[:, j] - after[0, j]).max() < 1e-4  # now it stays where the keys have it (cm)
        assert np.allclose(quat.angle(grot[:, j], grot_before[:, j]), 0.0, atol=1e-6)  # the foot keeps its orientation
    assert (
        np.degrees(quat.angle(out.rotations[10, legs[0].hip], clip.rotations[10, legs[0].hip])) > 2.0
    )  # the leg swings to reach
    others = [j for j in range(sk.num_joints) if j not in leg_joints]
    assert np.array_equal(out.rotations[:, others], clip.rotations[:, others])
    assert np.array_equal(out.positions, clip.positions)  # joints turn, nothing is stretched or moved
    assert np.array_equal(out.rotations[keys], clip.rotations[keys])


def test_foot_lock_on_a_real_walk_slides_less_and_keeps_the_keys(cli, tmp_path):
    """A Mixamo walk at 60 fps (no part of training), keys every 30: TWTR's feet slide, locked ones less."""
    clip = formats.read(ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh")
    plain = complete_clip(clip, CompletionOptions(KeySpec(every=30), "twtr"))
    locked = complete_clip(clip, CompletionOptions(KeySpec(every=30), "twtr", foot_lock=True))
    keys = plain.key_frames
    assert locked.report.foot_lock["legs"] == 2 and locked.report.foot_lock["frames_changed"] > 0
    assert np.array_equal(locked.clip.rotations[keys], clip.rotations[keys])
    assert np.array_equal(locked.clip.positions, plain.clip.positions)
    assert locked.report.checks["keyframe_error_deg"] == 0.0
    assert (
        locked.report.checks["foot_sliding"] < 0.95 * plain.report.checks["foot_sliding"]
    )  # 0.92 with the doubt gate (0.87 before)
    assert locked.report.accuracy["position_error"] < plain.report.accuracy["position_error"]
    assert locked.report.checks["bone_length_drift"] < 1e-5
    changed = np.nonzero(np.any(locked.clip.rotations != plain.clip.rotations, axis=(0, 2)))[0]
    assert 0 < len(changed) <= 6  # hips, knees and ankles only
    res = cli(
        "complete",
        ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh",
        "-o",
        tmp_path / "w.bvh",
        "--every",
        "15",
        "--foot-lock",
        "--json",
    )
    assert res.exit_code == 0 and clip_report(json.loads(res.stdout))["foot_lock"]["frames_changed"] > 0


def test_foot_lock_without_a_map_says_so_and_leaves_the_feet(cli, tmp_path):
    crab = ASSETS / "bvh" / "ganimator_Crabnew_Crab-dance-long.bvh"
    res = cli("complete", crab, "-o", tmp_path / "crab.bvh", "--every", "10", "--foot-lock", "--json")
    assert res.exit_code == 0, res.output
    report = clip_report(json.loads(res.stdout))
    assert "foot_lock" not in report and any("--foot-lock needs the legs" in n for n in report["notes"])
    assert "--foot-lock needs the legs" in res.stderr
    plain = cli("complete", crab, "-o", tmp_path / "crab2.bvh", "--every", "10")
    assert plain.exit_code == 0 and (tmp_path / "crab.bvh").read_bytes() == (tmp_path / "crab2.bvh").read_bytes()


def test_foot_lock_on_a_gltf_keeps_its_keys(tmp_path):
    """A keyed glTF (every sample a key, the keys at their own times), resampled to 60 fps with the lock."""
    from tweenkit.pipeline import complete

    res = complete(
        ASSETS / "gltf" / "CesiumMan_embedded.gltf",
        tmp_path / "walk.glb",
        CompletionOptions(method="slerp", fps=60.0, foot_lock=True),
    )
    report = res.report.clips[0]
    assert report.foot_lock["legs"] == 2 and report.foot_lock["frames_changed"] > 0
    assert report.checks["keyframe_error_deg"] == 0.0
    src, done = formats.read(ASSETS / "gltf" / "CesiumMan_embedded.gltf"), formats.read(tmp_path / "walk.glb")
    at = np.searchsorted(done.frame_times, src.frame_times - 1e-6)
    assert np.allclose(done.frame_times[at], src.frame_times, atol=1e-5)
    assert np.allclose(np.abs(np.sum(done.rotations[at] * src.rotations, axis=-1)), 1.0, atol=1e-6)  # every key as it was


def test_the_report_measures_the_feet_of_the_map_the_user_gave(cli, tmp_path):
    """Foot figures (and the --fail-on gates on them) use the joints the user's --map calls feet,
    the ones --foot-lock holds, not a map the report would find on its own."""
    src = ASSETS / "gltf" / "CesiumMan_embedded.gltf"
    found = cli("map", "suggest", src).stdout
    (tmp_path / "found.toml").write_text(found)
    hands = found.replace('LeftFoot = "node9"', 'LeftFoot = "node18"').replace('RightFoot = "node5"', 'RightFoot = "node15"')
    hands = hands.replace('LeftToe = "node10"\n', "").replace('RightToe = "node6"\n', "")
    (tmp_path / "hands.toml").write_text(hands)  # the hands called feet: a different set of joints to measure

    def sliding(map_file: str) -> float:
        res = cli(
            "complete", src, "-o", tmp_path / f"{map_file}.glb", "--every", "5", "--map", tmp_path / map_file, "--json", "-f"
        )
        assert res.exit_code == 0, res.output
        return clip_report(json.loads(res.stdout))["checks"]["foot_sliding"]

    assert sliding("found.toml") != pytest.approx(sliding("hands.toml"), rel=1e-3)


def _dipping_stance(bandai_clips):
    """A real standing pose as keys at frames 0 and 20, the root sinking 3 cm between them (as an
    in-between that puts the feet through the floor might)."""
    clip = formats.read(bandai_clips[0]).frames(np.zeros(21, dtype=np.int64))
    positions = clip.positions.copy()
    positions[:, 0, 1] -= 3.0 * np.sin(np.pi * np.arange(21) / 20)
    return clip.replace(positions=positions, times=None)


def test_no_generated_foot_goes_under_the_lowest_the_keys_put_it(bandai_clips):
    clip = _dipping_stance(bandai_clips)
    joints = mapped_joints(formats.read(bandai_clips[0]))[0]
    legs = legs_of(joints)
    feet = [joints[n] for n in ("LeftFoot", "LeftToe", "RightFoot", "RightToe")]
    keys = np.array([0, 20])
    out, changed = keep_above_keys(clip, keys, legs, 1)
    _, before = clip.global_transforms()
    grot_before = clip.global_transforms()[0]
    grot, after = out.global_transforms()
    assert changed == 19
    assert before[1:20, feet, 1].min() < before[keys][:, feet, 1].min() - 2.9  # it sank ...
    assert (after[:, feet, 1] >= before[keys][:, feet, 1].min(axis=0) - 1e-6).all()  # ... and now stands on the keys' floor
    assert np.allclose(quat.angle(grot[:, feet], grot_before[:, feet]), 0.0, atol=1e-6)  # the feet keep their orientation
    assert np.array_equal(out.rotations[keys], clip.rotations[keys]) and np.array_equal(out.positions, clip.positions)
    assert np.abs(after[:, 0] - before[:, 0]).max() == 0.0  # the body stays where it was: the legs bend


def test_the_floor_of_a_long_clip_is_the_floor_of_a_short_one(bandai_clips, monkeypatch):
    """A clip of one block has its legs' globals worked out once; a longer one its feet's heights,
    then each lifted leg's globals, a block at a time. Both give the same bits."""
    from tweenkit.methods import foot_lock

    clip = _dipping_stance(bandai_clips)
    legs = legs_of(mapped_joints(formats.read(bandai_clips[0]))[0])
    short, n_short = keep_above_keys(clip, np.array([0, 20]), legs, 1)
    monkeypatch.setattr(foot_lock, "BLOCK_FRAMES", 8)  # the clip's 21 frames now count as long
    long, n_long = keep_above_keys(clip, np.array([0, 20]), legs, 1)
    assert n_short == n_long == 19 and np.array_equal(short.rotations, long.rotations)


def test_feet_that_stay_above_the_keys_floor_are_left_alone(bandai_clips):
    clip = formats.read(bandai_clips[0]).frames(np.zeros(21, dtype=np.int64))
    positions = clip.positions.copy()
    positions[:, 0, 1] += 3.0 * np.sin(np.pi * np.arange(21) / 20)  # rising between the keys: nothing to lift
    rising = clip.replace(positions=positions, times=None)
    legs = legs_of(mapped_joints(formats.read(bandai_clips[0]))[0])
    out, changed = keep_above_keys(rising, np.array([0, 20]), legs, 1)
    assert changed == 0 and np.array_equal(out.rotations, rising.rotations)


def test_twtr_keeps_the_idle_validation_takes_feet_on_the_keys_floor_and_does_no_worse_than_slerp():
    """The held-out ReActIdle takes of the varied-motion pack (standing idles, never trained on) at
    30 fps, keys every 15 and 30: no generated ankle goes lower than the lowest any key puts it, and
    TWTR's joint position error is at most SLERP's (measured: 0.81-0.97 of it; the model before the
    varied-motion training lost all 12 runs, at 1.4-4.0x)."""
    import zipfile

    from helpers import SHARED

    from tweenkit.tasks import varied

    pack_path = SHARED / "data" / "varied-motion.zip"
    if not pack_path.exists():
        pytest.skip("the varied-motion pack is not in ../shared")
    with zipfile.ZipFile(pack_path) as pack:
        idles = [t for t in varied.split(varied.takes(pack))["val"] if t.category == "idle"]
        assert len(idles) >= 4
        for take in idles:
            clip = varied.resampled(varied.read_take(pack, take), varied.RATE).frames(slice(0, 600))
            for every in (15, 30):
                done = complete_clip(clip, CompletionOptions(KeySpec(every=every), "twtr"))
                joints, up = done.rig
                feet = [joints[n] for n in ("LeftFoot", "RightFoot", "LeftToe", "RightToe") if n in joints]
                _, keys = clip.frames(done.key_frames).global_transforms()
                _, generated = done.clip.frames(done.generated).global_transforms()
                assert len(feet) >= 2
                assert (generated[:, feet, up].min(axis=0) >= keys[:, feet, up].min(axis=0) - 1e-6).all(), (take.name, every)
                slerp = complete_clip(clip, CompletionOptions(KeySpec(every=every), "slerp"))
                assert done.report.accuracy["position_error"] <= slerp.report.accuracy["position_error"], (take.name, every)
