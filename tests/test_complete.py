"""`tweenkit complete` on real clips: layout kept, keys exact, SLERP correct, errors clean."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ASSETS, TINY, clip_report, header, raw_block
from scipy.spatial.transform import Rotation, Slerp

from tweenkit.core import quat
from tweenkit.formats.bvh import read_bvh
from tweenkit.options import CompletionOptions


def independent_slerp(clip, keys):
    """Per joint, scipy's Slerp between consecutive keys."""
    T, J = clip.rotations.shape[:2]
    out = np.zeros((T, J, 4))
    for j in range(J):
        rots = Rotation.from_quat(clip.rotations[keys, j], scalar_first=True)
        out[:, j] = Slerp(keys, rots)(np.arange(T)).as_quat(scalar_first=True)
    return out


def test_complete_bandai_every_10(cli, bandai_clips, tmp_path):
    for src in bandai_clips[:3]:
        before = src.read_bytes()
        out, rep = tmp_path / f"{src.stem}.out.bvh", tmp_path / f"{src.stem}.json"
        res = cli("complete", src, "-o", out, "--method", "slerp", "--every", "10", "--report", rep)
        assert res.exit_code == 0, res.output
        assert src.read_bytes() == before  # the input is never modified
        text_in, text_out = src.read_text(), out.read_text()
        assert [h for h in header(text_in) if not h.startswith("OFFSET")] == [
            h for h in header(text_out) if not h.startswith("OFFSET")
        ]
        a, b = raw_block(text_in), raw_block(text_out)
        assert a.shape == b.shape
        keys = np.r_[np.arange(0, len(a), 10), len(a) - 1] if (len(a) - 1) % 10 else np.arange(0, len(a), 10)
        assert np.abs(b[keys] - a[keys]).max() < 1e-4  # key frames equal the input
        src_clip, out_clip = read_bvh(src), read_bvh(out)
        ref = independent_slerp(src_clip, np.unique(keys))
        assert np.degrees(quat.angle(out_clip.rotations, ref)).max() < 0.01
        report = clip_report(json.loads(rep.read_text()))
        assert {"l2p", "l2q", "npss"} <= set(report) and report["frames_generated"] == len(a) - len(np.unique(keys))
        assert report["checks"]["keyframe_error_deg"] < 1e-6


def test_sparse_keyframes_file_resampled_to_30_fps(cli, tmp_path):
    src = ASSETS / "bvh" / "ganimator_Joe_Baseball-Milling-Idle-edited-keyframes.bvh"
    out = tmp_path / "joe.bvh"
    res = cli("complete", src, "-o", out, "--fps", "30", "--method", "slerp")
    assert res.exit_code == 0, res.output
    keys_in, dense = read_bvh(src), read_bvh(out)
    assert dense.num_frames == 601 and dense.fps == pytest.approx(30.0)
    a, b = raw_block(src.read_text()), raw_block(out.read_text())
    assert np.abs(b[::30] - a).max() < 1e-4  # passes through every key
    assert np.degrees(quat.angle(dense.rotations[::30], keys_in.rotations)).max() < 1e-6
    # Between keys the motion is smooth: no frame jumps more than the largest key-to-key step / 30 * 2.
    step = np.degrees(quat.angle(dense.rotations[1:], dense.rotations[:-1])).max()
    key_step = np.degrees(quat.angle(keys_in.rotations[1:], keys_in.rotations[:-1])).max()
    assert step <= key_step / 30 * 2 + 1e-6


@pytest.mark.parametrize("method", ["slerp", "twtr"])
def test_fps_at_the_files_own_rate_changes_nothing(method, cli, tmp_path):
    """``--fps 30`` on a BVH whose Frame Time is 0.0333333 (most 30 fps files): the same keys, report
    and frames as without it (TWTR reported 4 keys of 14 and moved joints up to 6 units). A rate
    further off (30.1) does resample."""
    src = tmp_path / "clip.bvh"
    text = (ASSETS / "bvh" / "pfnn_hierarchy_fairmotion.bvh").read_text()
    assert "Frame Time: 0.0333333" in text
    rows = raw_block(text)
    moved = np.tile(rows, (3, 1))  # 180 frames with motion between the keys
    moved[:, 3:] += 20.0 * np.sin(np.arange(len(moved)) / 7.0)[:, None]
    head = text[: text.index("Frames:")]
    src.write_text(
        head + f"Frames: {len(moved)}\nFrame Time: 0.0333333\n" + "\n".join(" ".join(f"{v:.6f}" for v in r) for r in moved) + "\n"
    )
    runs = {}
    for name, extra in (("plain", []), ("fps", ["--fps", "30"]), ("near", ["--fps", "30.002"]), ("off", ["--fps", "30.1"])):
        out, rep = tmp_path / f"{name}.bvh", tmp_path / f"{name}.json"
        res = cli("complete", src, "-o", out, "--method", method, "--every", "10", "--report", rep, *extra)
        assert res.exit_code == 0, res.output
        runs[name] = (out.read_text(), clip_report(json.loads(rep.read_text())))
    plain, fps = runs["plain"][1], runs["fps"][1]
    assert plain["keys"] == 19 and fps["keys"] == 19 and fps["frames"] == plain["frames"] == 180
    for field in ("seconds", "output"):  # the run's own: its time and the output's name
        fps.pop(field), plain.pop(field)
    assert fps == plain
    assert runs["fps"][0] == runs["plain"][0] == runs["near"][0]
    assert runs["off"][0] != runs["plain"][0] and runs["off"][1]["fps"] == pytest.approx(30.1)


@pytest.mark.parametrize("method", ["zerovel", "lerp", "slerp", "cubic"])
def test_every_method_keeps_keys_exact(method, cli, bandai_clips, tmp_path):
    src = bandai_clips[0]
    out = tmp_path / "o.bvh"
    a = raw_block(src.read_text())
    keys = [0, 7, 40, 41, len(a) - 1]
    assert cli("complete", src, "-o", out, "-m", method, "--keys", ",".join(map(str, keys))).exit_code == 0
    b = raw_block(out.read_text())
    assert np.abs(b[keys] - a[keys]).max() < 1e-4
    assert np.abs(b[8:40] - a[8:40]).max() > 1e-2  # the in-betweens were generated, not copied from the input
    if method == "zerovel":
        assert np.abs(b[8:40] - b[7]).max() < 1e-4
    elif method in ("lerp", "slerp"):  # both interpolate the root's translation linearly between its keys
        assert np.abs(b[23, :3] - (a[7, :3] + (23 - 7) / (40 - 7) * (a[40, :3] - a[7, :3]))).max() < 1e-4


def write(tmp_path, text, name="bad.bvh"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, code, message",
    [
        ("", 1, "empty file"),
        (TINY.replace("1.5e0 2 3 -10 20 190 5 6 7\n", ""), 1, "truncated MOTION block"),
        (TINY.replace(" 5 6 7\n1.5e0", " 5 6\n1.5e0"), 1, "frame 0 has 8 values"),
        (TINY.replace("1.5e0 2 3", "1.5e0 x 3"), 1, "non-numeric value"),
        (TINY.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Qrotation"), 1, "unknown channel 'Qrotation'"),
    ],
)
def test_bad_files_exit_1_with_one_line_and_no_output(text, code, message, cli, tmp_path):
    src = write(tmp_path, text)
    out = tmp_path / "out.bvh"
    res = cli("complete", src, "-o", out, "--every", "1")
    assert res.exit_code == code
    assert message in res.output and f"error: {src}:" in res.output
    assert len(res.output.strip().splitlines()) == 1 and "Traceback" not in res.output
    assert not out.exists() and list(tmp_path.iterdir()) == [src]


def test_usage_errors_exit_2(cli, tmp_path):
    src = write(tmp_path, TINY, "ok.bvh")
    out = tmp_path / "out.bvh"
    res = cli("complete", src, "-o", out, "--keys", "0,5")
    assert res.exit_code == 2 and "key frame 5 is out of range" in res.output and not out.exists()
    res = cli("complete", src, "-o", out, "--every", "1", "--method", "magic")
    assert res.exit_code == 2 and "unknown method 'magic'" in res.output
    res = cli("complete", src, "-o", out)
    assert res.exit_code == 2 and "--keys" in res.output


def test_missing_input_and_existing_output(cli, tmp_path):
    res = cli("complete", tmp_path / "nope.bvh", "-o", tmp_path / "o.bvh", "--every", "2")
    assert res.exit_code == 1 and "no such file" in res.output
    src = write(tmp_path, TINY, "ok.bvh")
    out = write(tmp_path, "keep me", "o.bvh")
    res = cli("complete", src, "-o", out, "--every", "1")
    assert res.exit_code == 2 and "--force" in res.output and out.read_text() == "keep me"
    assert cli("complete", src, "-o", out, "--every", "1", "--force").exit_code == 0
    assert out.read_text().startswith("HIERARCHY")


def test_console_script_and_help(tmp_path):
    exe = Path(sys.executable).with_name("tweenkit")
    assert exe.exists()
    help_text = subprocess.run([exe, "complete", "--help"], capture_output=True, text=True, check=True).stdout
    for opt in ("--method", "--keys", "--every", "--context", "--gap", "--fps", "--report", "--smooth", "--foot-lock", "--force"):
        assert opt in help_text
    train_help = subprocess.run(
        [exe, "train", "--help"], capture_output=True, text=True, check=True, env={**os.environ, "COLUMNS": "200"}
    ).stdout
    assert "[train], [model], [mix], [augment] and [sources]" in train_help  # brackets are not taken for markup
    src = write(tmp_path, TINY, "ok.bvh")
    run = subprocess.run([exe, "complete", src, "-o", tmp_path / "o.bvh", "--every", "9"], capture_output=True, text=True)
    assert run.returncode == 0 and (tmp_path / "o.bvh").exists()
    run = subprocess.run(
        [exe, "complete", tmp_path / "none.bvh", "-o", tmp_path / "x.bvh", "--every", "9"], capture_output=True, text=True
    )
    assert run.returncode == 1 and run.stderr.startswith("error: ") and "Traceback" not in run.stderr


def test_python_api(bandai_clips, tmp_path):
    import tweenkit

    clip = tweenkit.read(bandai_clips[1])
    done = tweenkit.complete_clip(clip, tweenkit.CompletionOptions(tweenkit.KeySpec(every=15), "slerp"))
    keys = done.key_frames
    assert list(keys) == sorted(set(range(0, clip.num_frames, 15)) | {clip.num_frames - 1})
    assert np.degrees(quat.angle(done.clip.rotations[keys], clip.rotations[keys])).max() < 1e-6
    tweenkit.write(done.clip, tmp_path / "api.bvh")
    back = tweenkit.read(tmp_path / "api.bvh")
    assert back.num_frames == clip.num_frames
    assert np.degrees(quat.angle(back.rotations, done.clip.rotations)).max() < 1e-3
    # The file API and the clip API agree, and the figure is a plausible L2P (SLERP on a 15-frame gap).
    file_report = tweenkit.complete(
        bandai_clips[1], tmp_path / "f.bvh", tweenkit.CompletionOptions(tweenkit.KeySpec(every=15), "slerp")
    ).report
    l2p = done.report.accuracy["l2p"]
    assert file_report.clips[0].accuracy["l2p"] == pytest.approx(l2p) and 0.05 < l2p < 10


def test_working_in_blocks_gives_the_same_files_and_reports_as_working_whole(monkeypatch, tmp_path, bandai_clips):
    """Long clips are read, filled, retargeted back, measured and written a block of frames at a
    time; with blocks of 7 frames a short clip crosses dozens of block edges and must come out the same."""
    import tweenkit.core.timeline as timeline
    from tweenkit import formats, pipeline
    from tweenkit.core.keys import KeySpec

    def run(tag: str):
        out = tmp_path / f"{tag}.bvh"
        result = pipeline.complete(bandai_clips[0], out, CompletionOptions(KeySpec(every=10), "twtr"))
        return out.read_text(), result.report.clips[0].accuracy, formats.read(out)

    whole_text, whole_report, whole = run("whole")
    monkeypatch.setattr(timeline, "BLOCK_FRAMES", 7)
    block_text, block_report, blocked = run("blocks")
    assert formats.read(bandai_clips[0]).num_frames > 40  # several blocks
    assert block_text.split("MOTION")[0] == whole_text.split("MOTION")[0]
    assert np.allclose(blocked.rotations, whole.rotations, atol=1e-9) and np.allclose(
        blocked.positions, whole.positions, atol=1e-9
    )
    angles_whole = np.loadtxt(whole_text.split("Frame Time:")[1].splitlines()[1:])
    angles_block = np.loadtxt(block_text.split("Frame Time:")[1].splitlines()[1:])
    assert np.abs(angles_whole - angles_block).max() < 1e-5  # unwrapped angles go on across block edges
    for name in ("l2p", "l2q", "position_error", "npss"):
        assert block_report[name] == pytest.approx(whole_report[name], rel=1e-6)


def test_angles_unwrap_the_same_across_block_edges(monkeypatch, tmp_path):
    """A clip from glTF has no source angles to stay near: the BVH writer unwraps them, block after block."""
    import tweenkit.core.timeline as timeline
    from tweenkit import pipeline

    pipeline.convert(ASSETS / "gltf" / "CesiumMan_embedded.gltf", tmp_path / "whole.bvh")
    monkeypatch.setattr(timeline, "BLOCK_FRAMES", 5)
    pipeline.convert(ASSETS / "gltf" / "CesiumMan_embedded.gltf", tmp_path / "blocks.bvh")
    whole, blocks = ((tmp_path / f"{n}.bvh").read_text() for n in ("whole", "blocks"))
    assert whole == blocks
    angles = np.loadtxt(whole.split("Frame Time:")[1].splitlines()[1:])
    assert len(angles) > 20 and np.abs(np.diff(angles, axis=0)).max() < 180  # no jump of a turn anywhere


def test_work_called_off_stops_and_leaves_no_output(tmp_path):
    import threading

    from tweenkit import cancel
    from tweenkit.core.keys import KeySpec
    from tweenkit.pipeline import complete

    flag = threading.Event()
    flag.set()
    out = tmp_path / "o.bvh"
    with cancel.watching(flag), pytest.raises(cancel.Cancelled):
        complete(ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh", out, CompletionOptions(KeySpec(every=10), "twtr"))
    assert not out.exists() and not list(tmp_path.iterdir())
