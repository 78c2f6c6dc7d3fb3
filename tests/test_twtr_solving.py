"""How TWTR solves windows: the facing it is turned to and the calibrated correction."""

import json

import numpy as np
import pytest
from helpers import need_shared

from tweenkit.core import quat
from tweenkit.methods.base import Keyframes
from tweenkit.methods.twtr import TwtrMethod
from tweenkit.model.checkpoint import DEFAULT_CHECKPOINT
from tweenkit.options import CompletionOptions


def _windows(rot, root, keys):
    known = np.zeros(len(rot), dtype=bool)
    known[keys] = True
    return rot[None], root[None], known[None], np.ones_like(known)[None]


def _turned(rot, root, yaw):
    rot = rot.copy()
    rot[..., 0, :] = quat.mul(yaw, rot[..., 0, :])
    return rot, quat.rotate(yaw, root)


def _info() -> dict:
    return json.loads((DEFAULT_CHECKPOINT / "config.json").read_text())


def test_a_character_facing_exactly_minus_x_is_solved_as_facing_any_other_way(lafan_walk):
    """Turning a window about the vertical turns the answer with it; facing -X exactly used to flip the
    character upside down (the turn from +X to -X has no unique axis)."""
    rot, root, keys = lafan_walk
    method = TwtrMethod.load()
    fwd = quat.rotate(rot[0, 0], np.array([0.0, 1.0, 0.0])) * [1, 0, 1]
    to_minus_x = quat.between(fwd / np.linalg.norm(fwd), np.array([-1.0, 0.0, 0.0]))
    q0, p0 = method.predict(*_windows(rot, root, keys))
    r1, t1 = _turned(rot, root, to_minus_x)
    q1, p1 = method.predict(*_windows(r1, t1, keys))
    q1, p1 = _turned(q1, p1, quat.conj(to_minus_x))
    assert np.degrees(quat.angle(q1, q0)).max() < 0.05 and np.abs(p1 - p0).max() < 0.05


@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_correction_weights_go_from_the_input_filling_to_the_whole_network(lafan_walk, weight, monkeypatch):
    """With every joint's keys taken as moving (the stillness share is tested on its own), the
    calibration weight goes from the network's input curves (0) to its whole answer (1)."""
    from tweenkit.model import correction

    monkeypatch.setattr(correction, "stillness", lambda turn, shift: (np.ones(turn.shape), np.ones(shift.shape)))
    rot, root, keys = lafan_walk
    model = TwtrMethod.load().model
    table = {name: {"gap": [1, 100], "weight": [weight, weight]} for name in ("context", "sparse")}
    bare = {k: v for k, v in _info().items() if k != "correction_weights"}
    calibrated = TwtrMethod(model, {**bare, "correction_weights": table})
    k = Keyframes(None, keys / 30.0, rot[keys], np.repeat(root[keys, None], rot.shape[1], axis=1))
    times = np.arange(len(rot)) / 30.0
    got_q, got_p = calibrated.fill(k, times)
    want_q, want_p = (
        calibrated.curves.fill(k, times) if weight == 0.0 else TwtrMethod(model, bare).fill(k, times)
    )  # 0: the curves its input is filled with
    assert np.degrees(quat.angle(got_q, want_q)).max() < 1e-3 and np.abs(got_p - want_p)[:, 0].max() < 1e-3
    if weight == 0.0:
        assert np.degrees(quat.angle(TwtrMethod(model, bare).fill(k, times)[0], want_q)).max() > 0.5  # the network does differ


@pytest.mark.parametrize("posture,unfamiliar", [(False, 0.0), (True, 0.0), (True, 0.5)])
def test_calibrate_writes_a_weight_per_layout_and_gap(tmp_path, monkeypatch, posture, unfamiliar):
    import shutil

    from helpers import SPLIT, ZIP, split_names

    from tweenkit.tasks import calibrate as cal
    from tweenkit.tasks.datasets import open_dataset
    from tweenkit.tasks.lafan1_cache import load_split

    need_shared()
    monkeypatch.setenv("TWEENKIT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(cal, "CONTEXT_GAPS", (3, 20))
    monkeypatch.setattr(cal, "SPARSE_GAPS", (5, 15))
    ds = open_dataset(ZIP, SPLIT)
    ds.splits = {"val": split_names("val")[::40]}
    val = load_split(ds, "val", workers=1)
    folder = tmp_path / "ck"
    shutil.copytree(DEFAULT_CHECKPOINT, folder)
    _with_posture(folder, 0.5)
    made = []  # (windows, augmentation) of every part of every setting
    answered = cal.answered_windows
    monkeypatch.setattr(
        cal,
        "answered_windows",
        lambda m, d, lay, n, seed, aug, tpose, shares: made.append((n, aug)) or answered(m, d, lay, n, seed, aug, tpose, shares),
    )
    table = cal.calibrate(folder, val, windows=16, posture=posture, unfamiliar_share=unfamiliar)
    parts = {(n, None if a is None else (a.posture, a.splice, a.warp)) for n, a in made}
    want = (
        {(16, None)}
        if not posture
        else {(16, (1.0, 0.0, 0.0))}
        if not unfamiliar
        else {(8, (1.0, 0.0, 0.0)), (8, (1.0, 1.0, 1.0))}
    )
    assert parts == want and len(made) == 4 * len(want)  # every one of the 4 settings from each part
    info = json.loads((folder / "config.json").read_text())
    assert info["correction_weights"] == table and set(table) == {"context", "sparse"}
    assert table["context"]["gap"] == [3, 20] and all(0.0 <= w <= 1.0 for t in table.values() for w in t["weight"])
    assert info["calibration"]["windows"] == 16 and info["calibration"]["posture"] is posture
    assert info["calibration"]["unfamiliar"] == unfamiliar
    assert TwtrMethod.load(folder).info["correction_weights"] == table  # model.onnx carries the table too


def test_calibrating_on_both_datasets_records_its_sources(tmp_path, monkeypatch):
    """``calibrate --varied``: windows from the Bandai-Namco val clips and each category of the
    pack's validation takes, recorded in the checkpoint; a LaFAN1 joint a take's rig lacks counts in no error."""
    import shutil

    from helpers import SHARED, SPLIT, ZIP, split_names

    from tweenkit.tasks import calibrate as cal
    from tweenkit.tasks import varied
    from tweenkit.tasks.datasets import open_dataset
    from tweenkit.tasks.lafan1_cache import load_split

    need_shared()
    pack = SHARED / "data" / "varied-motion.zip"
    if not pack.exists():
        pytest.skip("the varied-motion pack is not in ../shared")
    monkeypatch.setenv("TWEENKIT_CACHE", str(tmp_path / "cache"))
    ds = open_dataset(ZIP, SPLIT)
    ds.splits = {"val": split_names("val")[::40]}
    takes = varied.load(str(pack), "val")
    data = load_split(ds, "val", workers=1) + takes
    method = TwtrMethod.load(DEFAULT_CHECKPOINT)
    layout = cal._layout("sparse", 10)
    errors = cal.blend_errors(data, *cal.answered_windows(method, data, layout, 64, 3, shares=cal.VARIED_SHARES))
    assert errors.shape == (len(cal.STEPS), 64) and np.isfinite(errors).all()
    assert any(not k.all() for k in takes.known)  # ReActIdle has no hands or toes, DeepMimic no clavicles either
    # Idle windows only: their rig has no toes or hands, and those joints count in no error. The
    # same windows with every joint counted (the sampler's joint masks dropped) score otherwise.
    from dataclasses import replace

    from tweenkit.model.data import WindowSampler

    idle_only = {g: 1.0 if g == "idle" else 1e-9 for g in cal.VARIED_SHARES}
    masked = cal.blend_errors(data, *cal.answered_windows(method, data, layout, 16, 5, shares=idle_only))
    sample = WindowSampler.sample
    monkeypatch.setattr(WindowSampler, "sample", lambda self, *a, **k: replace(sample(self, *a, **k), joints=None))
    unmasked = cal.blend_errors(data, *cal.answered_windows(method, data, layout, 16, 5, shares=idle_only))
    monkeypatch.setattr(WindowSampler, "sample", sample)
    assert np.isfinite(masked).all() and not np.allclose(masked, unmasked)
    folder = tmp_path / "ck"
    shutil.copytree(DEFAULT_CHECKPOINT, folder)
    monkeypatch.setattr(cal, "CONTEXT_GAPS", (5,))
    monkeypatch.setattr(cal, "SPARSE_GAPS", (10,))
    cal.calibrate(folder, data, windows=16, shares=cal.VARIED_SHARES)
    assert json.loads((folder / "config.json").read_text())["calibration"]["sources"] == cal.VARIED_SHARES


def _with_posture(folder, p: float) -> None:
    """The checkpoint's training settings rewritten to say it was (or was not, p = 0) trained with postures."""
    path = folder / "config.json"
    info = json.loads(path.read_text())
    info["config"].setdefault("augment", {}).update(posture=p, crouch=[0.0, 25.0], jitter=5.0)
    path.write_text(json.dumps(info))


def test_calibrate_posture_needs_a_checkpoint_trained_with_postures(cli, tmp_path):
    import shutil

    from helpers import SPLIT, ZIP

    need_shared()
    folder = tmp_path / "ck"
    shutil.copytree(DEFAULT_CHECKPOINT, folder)
    _with_posture(folder, 0.0)
    res = cli("calibrate", "--data", ZIP, "--split", SPLIT, "-c", folder, "--posture")
    assert res.exit_code == 2 and "posture augmentation" in res.output and folder.name in res.output  # a usage error
    assert "Traceback" not in res.output and len(res.output.strip().splitlines()) == 1


def test_the_calibration_weight_is_chosen_by_the_geometric_mean_over_windows():
    from tweenkit.tasks.calibrate import STEPS, best_weight

    errors = np.ones((len(STEPS), 4))
    errors[0] = [0.5, 0.5, 0.5, 3.0]  # no correction: three windows halve their error, one triples it
    errors[-1] = [1.0, 1.0, 1.0, 0.4]  # the whole correction: better in the mean (0.85 against 1.125)
    assert best_weight(errors) == 0.0


def test_calibrate_unfamiliar_needs_posture(cli, tmp_path):
    import shutil

    from helpers import SPLIT, ZIP

    need_shared()
    folder = tmp_path / "ck"
    shutil.copytree(DEFAULT_CHECKPOINT, folder)
    res = cli("calibrate", "--data", ZIP, "--split", SPLIT, "-c", folder, "--unfamiliar", "0.5")
    assert res.exit_code == 2 and "--unfamiliar needs --posture" in res.output and "Traceback" not in res.output


def test_calibrate_names_a_missing_checkpoint_before_reading_any_data(cli, tmp_path):
    from helpers import SPLIT, ZIP

    need_shared()
    res = cli("calibrate", "--data", ZIP, "--split", SPLIT, "-c", tmp_path / "nowhere")
    assert res.exit_code == 1 and "nowhere" in res.output and "no such checkpoint" in res.output
    assert "Traceback" not in res.output and len(res.output.strip().splitlines()) == 1


@pytest.mark.parametrize("asset", ["ganimator_Joe_Walk-In-Circle.bvh", "cmu_01_01_assimp.bvh"])
def test_a_held_pose_comes_back_held(asset):
    """Keys that stand still imply no motion: 90 frames of one pose, keys every 30, come back within
    0.5 degrees and 0.1 cm of the key at every generated frame (before the stillness share, the
    network moved Joe by 5.4 degrees and 3.8 cm)."""
    from helpers import ASSETS

    from tweenkit import formats
    from tweenkit.core.keys import KeySpec
    from tweenkit.pipeline import complete_clip

    need_shared()
    clip = formats.read(ASSETS / "bvh" / asset)
    frame = clip.num_frames // 2
    held = clip.replace(
        rotations=np.repeat(clip.rotations[frame : frame + 1], 91, 0),
        positions=np.repeat(clip.positions[frame : frame + 1], 91, 0),
        meta=clip.meta.replace(bvh=None),
        times=None,
    )
    done = complete_clip(held, CompletionOptions(KeySpec(every=30), "twtr")).clip
    assert done.num_frames == 91
    _, want = held.global_transforms()
    _, got = done.global_transforms()
    assert np.degrees(quat.angle(done.rotations, held.rotations)).max() < 0.5
    assert np.linalg.norm(got - want, axis=-1).max() < 0.1 * _cm(clip)


def _cm(clip) -> float:
    """One centimetre in the clip's units (BVH rigs here are in cm or inches; the map's unit scale says)."""
    from tweenkit.retarget import skeleton_retargeter

    return 1.0 / skeleton_retargeter(clip.skeleton).scale


def test_each_joints_share_of_the_correction_follows_how_far_the_keys_of_its_gap_move():
    """Per frame, the share comes from the two keys of its own gap: a joint that moves only in the
    window's second gap keeps the correction there and gets none in the first (keys 0 and 15 equal)."""
    from tweenkit.model import correction

    T, J = 31, 3
    rot = np.tile(quat.IDENTITY, (2, T, J, 1))
    root = np.zeros((2, T, 3))
    known = np.zeros((2, T), dtype=bool)
    known[:, [0, 15, 30]] = True
    axis = np.array([0.0, 0.0, 1.0])
    rot[0, 30, 1] = quat.from_axis_angle(axis, np.radians(0.2))  # joint 1 barely moves: still
    rot[0, 30, 2] = quat.from_axis_angle(axis, np.radians(10.0))  # joint 2 moves in the second gap: all of it there
    rot[1, 15, 0] = quat.from_axis_angle(axis, np.radians(1.75))  # halfway between STILL and MOVING, both gaps
    root[1, 30] = [1.75, 0.0, 0.0]
    root[1, 20] = [50.0, 0.0, 0.0]  # not a key: the keys' motion is what counts
    moving, travelling = correction.stillness(*correction.gap_motion(rot, root, known))
    first, second = 7, 22  # a frame in each gap
    assert np.allclose(moving[0, first], [0.0, 0.0, 0.0]) and np.allclose(moving[0, second], [0.0, 0.0, 1.0])
    assert np.allclose(moving[1, first], [0.5, 0.0, 0.0]) and np.allclose(moving[1, second], [0.5, 0.0, 0.0])
    assert np.allclose(travelling[:, first], [0.0, 0.0]) and np.allclose(travelling[:, second], [0.0, 0.5])


def test_a_context_whose_joint_turns_keeps_the_correction_though_the_next_key_is_back():
    """A context implies the motion of its velocity: a joint that starts turning 0.3 degrees a frame
    at the end of 10 context keys keeps all of the correction over the gap after them, though the
    key after the gap is back at the pose the context started from. Keys every N frames (and runs of
    fewer than four keys) imply no velocity: their shares are the keys' own motion, as before."""
    from tweenkit.model import correction

    T, J = 41, 2
    axis = np.array([0.0, 1.0, 0.0])
    rot = np.tile(quat.IDENTITY, (3, T, J, 1))
    rot[:, :10, 0] = quat.from_axis_angle(axis, np.radians(np.r_[np.zeros(7), 0.3, 0.6, 0.9]))[:, None].swapaxes(0, 1)
    rot[:, 20, 0] = quat.from_axis_angle(axis, np.radians(40.0))  # a key only in the spaced layouts
    root = np.zeros((3, T, 3))
    known = np.zeros((3, T), dtype=bool)
    known[0, :10] = known[0, 40] = True  # context 10: 0.3 degrees a frame over 31 frames, 9.3 degrees
    known[1, [0, 10, 20, 30, 40]] = True  # keys every 10: joint 0 moves 40 degrees at a key
    known[2, [0, 8, 9, 40]] = True  # a run of two keys: too short to tell a velocity
    assert np.allclose(correction.implied_turn(rot, known)[0], [np.radians(0.3 * 31), 0.0], atol=1e-9)
    assert not correction.implied_turn(rot, known)[1:].any()
    moving, _ = correction.stillness(*correction.gap_motion(rot, root, known))
    assert np.allclose(moving[0, 25], [1.0, 0.0])  # the context's velocity across the gap after it
    assert np.allclose(moving[1, 15], [1.0, 0.0]) and np.allclose(moving[1, 35], [0.0, 0.0])  # 40 degrees at key 20 only
    assert np.allclose(moving[2, 25], [0.16, 0.0])  # its keys' 0.9 degrees across the gap 9-40
