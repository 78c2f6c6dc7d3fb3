"""TWTR: learning, inference, checkpoints, distributed training, the packaged model."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import ASSETS, SHARED, SPLIT, ZIP, clip_report, need_shared, raw_block, split_names

from tweenkit.errors import CheckpointError
from tweenkit.model import checkpoint
from tweenkit.model.network import Twtr, TwtrConfig
from tweenkit.options import CompletionOptions

TINY = TwtrConfig(embed_p=8, embed_v=8, embed_q=4, heads=4, feedforward=128, dropout=0.0)
TINY_TOML = """
[train]
steps = 1
batch = 4
eval_every = 1
val_windows = 4
[model]
embed_p = 8
embed_v = 8
embed_q = 4
heads = 4
feedforward = 64
dropout = 0.0
"""


@pytest.fixture(scope="module")
def lafan_small(tmp_path_factory):
    """A few real Bandai-Namco clips retargeted and written in LaFAN1's layout."""
    need_shared()
    from tweenkit.tasks.lafan1_layout import export_lafan1_layout

    root = tmp_path_factory.mktemp("lafan_small")
    split = root / "split.json"
    split.write_text(json.dumps({"clips": {"train": split_names("train")[::300], "test": split_names("test")[::60]}}))
    export_lafan1_layout(ZIP, root / "data", split, workers=1)
    return root / "data"


@pytest.fixture(scope="module")
def real_windows(lafan_small):
    from tweenkit.tasks.datasets import open_dataset
    from tweenkit.tasks.lafan1_cache import load_split

    return load_split(open_dataset(lafan_small), "train", workers=1)


@pytest.mark.slow
def test_tiny_model_overfits_one_real_window(real_windows):
    from tweenkit.model.data import WindowSampler
    from tweenkit.model.losses import twtr_loss

    torch.manual_seed(0)
    batch = WindowSampler(real_windows, seed=3).sample(1)
    w = batch.window
    model = Twtr(TINY)
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    f = lambda x, d=torch.float32: torch.as_tensor(x, dtype=d)  # noqa: E731
    offsets = f(real_windows.skeleton.offsets)
    args = (f(w.rot), f(w.root), f(w.vel), f(w.tta), f(w.kind, torch.long))
    losses = []
    for _ in range(600):
        q, p, v = model(*args)
        loss, _ = twtr_loss(
            q,
            p,
            v,
            f(batch.gt_rot),
            f(batch.gt_root),
            f(batch.gt_vel),
            f(~batch.known, torch.bool),
            offsets,
            real_windows.skeleton.parents,
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 10


def test_the_relative_loss_is_each_windows_loss_over_its_input_fillings(real_windows):
    """The input filling itself scores 1 on every window above the floor; coming closer to the truth scores less."""
    from tweenkit.model.data import WindowSampler
    from tweenkit.model.losses import twtr_loss, window_losses

    b = WindowSampler(real_windows, seed=5, interpolation="cubic").sample(8)
    f = lambda x, d=torch.float32: torch.as_tensor(x, dtype=d)  # noqa: E731
    w = b.window
    gt = (f(b.gt_rot), f(b.gt_root), f(b.gt_vel))
    rest = (f(~b.known, torch.bool), f(real_windows.skeleton.offsets), real_windows.skeleton.parents)
    filled = (f(w.rot), f(w.root), f(w.vel))
    per_window, _ = window_losses(*filled, *gt, *rest)
    loss, parts = twtr_loss(*filled, *gt, *rest, baseline=filled)
    under_floor = torch.clamp(per_window / (0.1 * per_window.mean()), max=1.0)  # a held pose's window counts less
    assert abs(loss.item() - under_floor.mean().item()) < 1e-5 and 0.5 < loss.item() <= 1.0 and parts["baseline"] > 0
    halfway = tuple(g + 0.5 * (x - g) for x, g in zip(filled[1:], gt[1:]))  # root positions and velocities halfway to the truth
    closer, _ = twtr_loss(gt[0], *halfway, *gt, *rest, baseline=filled)
    assert closer.item() < 1.0
    plain, _ = twtr_loss(*filled, *gt, *rest)
    weights = f(~b.known).sum(1)
    assert abs(plain.item() - float((per_window * weights).sum() / weights.sum())) < 1e-4  # the paper's mean over unknown frames


def test_untrained_residual_model_starts_near_slerp_and_keeps_keys(real_windows):
    from tweenkit.methods.base import Keyframes
    from tweenkit.methods.baselines import Slerp
    from tweenkit.methods.twtr import TwtrMethod

    longest = int(np.argmax([len(r) for r in real_windows.rotations]))
    rot, pos = real_windows.rotations[longest][:80], real_windows.positions[longest][:80]
    assert len(rot) == 80
    keys = np.array([0, 1, 2, 20, 47, 79])
    k = Keyframes(real_windows.skeleton, keys / 30, rot[keys], pos[keys])
    t = np.arange(80) / 30
    m = TwtrMethod(Twtr(TwtrConfig()).eval())
    r1, p1 = m.fill(k, t)
    r0, p0 = Slerp().fill(k, t)
    # float32, the network's own precision; the pipeline puts the user's keys back bit for bit (test_complete)
    assert (
        r1.dtype == np.float32
        and np.array_equal(r1[keys], rot[keys].astype(np.float32))
        and np.array_equal(p1[keys], pos[keys].astype(np.float32))
    )
    assert np.isfinite(r1).all() and np.abs(p1 - p0).max() < 10.0  # cm: corrections start small (residual_scale)


def test_the_envelope_scales_each_correction_by_its_place_in_the_gap():
    """With ``envelope`` the same weights correct each frame by 4u(1-u) of what they would without:
    nothing at the keys, all of it halfway, and little next to a key."""
    from dataclasses import replace

    from tweenkit.model.network import gap_envelope

    kind = torch.tensor([[0, 0, 1, 1, 1, 0, 1, 1, 1, 1, 1, 0, 2, 2]])
    expected = [0, 0, 0.75, 1, 0.75, 0, 5 / 9, 8 / 9, 1, 8 / 9, 5 / 9, 0, 0, 0]
    assert torch.allclose(gap_envelope(kind)[0], torch.tensor(expected))
    torch.manual_seed(0)
    plain = Twtr(TINY).eval()
    shaped = Twtr(replace(TINY, envelope=True)).eval()
    shaped.load_state_dict(plain.state_dict())
    B, T, J = 1, kind.shape[1], TINY.joints
    q = torch.nn.functional.normalize(torch.randn(B, T, J, 4), dim=-1)
    p, v, tta = torch.randn(B, T, 3) * 50, torch.randn(B, T, 3), torch.arange(T, 0, -1).float()[None]
    with torch.no_grad():
        _, p_plain, _ = plain(q, p, v, tta, kind)
        _, p_shaped, _ = shaped(q, p, v, tta, kind)
    e = gap_envelope(kind)[..., None]
    assert torch.allclose(p_shaped - p, e * (p_plain - p), atol=1e-4) and (p_plain - p).abs().amin(-1)[0, 2:5].gt(0).all()


def test_padded_frames_are_masked_as_key_padding_masks_would_and_change_nothing(monkeypatch):
    """The decoder's attention masks (used because torch's key-padding check imports sympy, 0.4 s)
    mask exactly what key padding masks do; a window's answer does not depend on the padding after it."""
    torch.manual_seed(0)
    model = Twtr(TINY).eval()
    kind = torch.tensor([[0, 0, 1, 1, 1, 0, 1, 1, 0, 2, 2, 2], [0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0]])
    B, T = kind.shape
    q = torch.nn.functional.normalize(torch.randn(B, T, TINY.joints, 4), dim=-1)
    p, v, tta = torch.randn(B, T, 3) * 50, torch.randn(B, T, 3), torch.arange(T, 0, -1).float().expand(B, T)
    with torch.no_grad():
        got = model(q, p, v, tta, kind)
        alone = model(q[:1, :9], p[:1, :9], v[:1, :9], tta[:1, :9], kind[:1, :9])  # the first window without its padding
        monkeypatch.setattr(
            model,
            "_padding_masks",
            lambda pad: {k: pad for k in ("src_key_padding_mask", "tgt_key_padding_mask", "memory_key_padding_mask")},
        )
        want = model(q, p, v, tta, kind)
    for g, w, a in zip(got, want, alone):
        assert torch.allclose(g, w, atol=1e-5)
        assert torch.allclose(g[:1, :9], a, atol=1e-5)


def test_checkpoint_round_trip_and_errors(tmp_path):
    model = Twtr(TINY)
    checkpoint.save(model, {"model": TINY.to_dict()}, tmp_path / "ok")
    loaded, info = checkpoint.load(tmp_path / "ok")
    for a, b in zip(model.state_dict().values(), loaded.state_dict().values()):
        assert torch.equal(a, b)
    # corrupt weights
    bad = tmp_path / "corrupt"
    bad.mkdir()
    (bad / "config.json").write_text(json.dumps({"model": TINY.to_dict()}))
    (bad / "model.safetensors").write_bytes(b"\x00\x01garbage" * 10)
    with pytest.raises(CheckpointError, match="weights are corrupt"):
        checkpoint.load(bad)
    # weights of another size
    other = tmp_path / "other"
    checkpoint.save(Twtr(TwtrConfig(embed_q=6, heads=4)), {"model": TINY.to_dict()}, other)
    with pytest.raises(CheckpointError, match="do not match the config"):
        checkpoint.load(other)
    (other / "config.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="not a TWTR config"):
        checkpoint.load(other)
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        checkpoint.load(tmp_path / "missing")


def test_average_writes_the_mean_of_fine_tunes_weights_and_refuses_other_models(cli, tmp_path):
    stats = {"mean": [0.0], "std": [1.0]}
    states = []
    for seed in (1, 2, 3):
        torch.manual_seed(seed)
        model = Twtr(TINY)
        checkpoint.save(model, {"model": TINY.to_dict(), "position_stats": stats, "step": seed}, tmp_path / f"s{seed}")
        states.append(model.state_dict())
    res = cli("average", tmp_path / "s1", tmp_path / "s2", tmp_path / "s3", "-o", tmp_path / "mean")
    assert res.exit_code == 0, res.output
    mean, info = checkpoint.load(tmp_path / "mean")
    for key, value in mean.state_dict().items():
        torch.testing.assert_close(value, sum(s[key] for s in states) / 3)
    assert [a["step"] for a in info["averaged"]] == [1, 2, 3] and "correction_weights" not in info
    res = cli("average", tmp_path / "s1", tmp_path / "s2", "-o", tmp_path / "mean")
    assert res.exit_code == 2 and "--force" in res.output
    (tmp_path / "mean" / "model.onnx").write_bytes(b"an earlier mean's network")  # calibrate would keep a stale one
    assert cli("average", tmp_path / "s1", tmp_path / "s2", "-o", tmp_path / "mean", "--force").exit_code == 0
    assert not (tmp_path / "mean" / "model.onnx").exists()
    assert [a["step"] for a in checkpoint.load(tmp_path / "mean")[1]["averaged"]] == [1, 2]
    checkpoint.save(Twtr(TINY), {"model": TINY.to_dict(), "position_stats": {"mean": [1.0], "std": [1.0]}}, tmp_path / "other")
    res = cli("average", tmp_path / "s1", tmp_path / "other", "-o", tmp_path / "bad")
    assert res.exit_code == 1 and "other" in res.output and "position statistics differ" in res.output
    assert not (tmp_path / "bad").exists()
    res = cli("average", tmp_path / "s1", "-o", tmp_path / "bad")
    assert res.exit_code == 2 and "at least two" in res.output


def test_cli_reports_a_bad_checkpoint(cli, tmp_path, bandai_clips):
    res = cli(
        "complete",
        bandai_clips[0],
        "-o",
        tmp_path / "o.bvh",
        "--every",
        "10",
        "--method",
        "twtr",
        "--checkpoint",
        tmp_path / "nothing",
    )
    assert res.exit_code == 2 and "no such checkpoint" in res.output and not (tmp_path / "o.bvh").exists()  # a usage error
    folder = tmp_path / "empty"
    folder.mkdir()
    res = cli("complete", bandai_clips[0], "-o", tmp_path / "o.bvh", "--every", "10", "--method", "twtr", "--checkpoint", folder)
    assert res.exit_code == 1 and "no model.onnx" in res.output and not (tmp_path / "o.bvh").exists()  # a bad file


def test_a_negative_samplers_setting_is_refused_with_the_config(tmp_path):
    from tweenkit.errors import UsageError
    from tweenkit.tasks.train import TrainConfig

    cfg_path = tmp_path / "bad.toml"
    cfg_path.write_text(TINY_TOML.replace("[train]", "[train]\nsamplers = -1"))
    with pytest.raises(UsageError, match="samplers = -1"):
        TrainConfig.from_file(cfg_path)


@pytest.mark.slow
@pytest.mark.parametrize("samplers", [0, 1])
def test_torchrun_two_processes_train_one_step(lafan_small, tmp_path, samplers):
    """DDP on CPU (gloo), each process drawing its batches itself or in a worker process of its own."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML.replace("[train]", f"[train]\nsamplers = {samplers}"))
    torchrun = Path(sys.executable).with_name("torchrun")
    env = {**os.environ, "TWEENKIT_CACHE": str(lafan_small.parent / "cache"), "OMP_NUM_THREADS": "1"}
    run = subprocess.run(
        [
            torchrun,
            "--nproc_per_node=2",
            f"--master_port={29531 + samplers}",  # one port each: the first run's may still be closing
            "-m",
            "tweenkit.cli",
            "-q",
            "train",
            "--data",
            lafan_small,
            "-o",
            tmp_path / "ddp",
            "--config",
            cfg,
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    info = json.loads((tmp_path / "ddp" / "config.json").read_text())
    assert info["step"] == 1 and (tmp_path / "ddp" / "model.safetensors").exists()
    assert info["config"]["train"]["samplers"] == samplers
    loaded, _ = checkpoint.load(tmp_path / "ddp")
    assert isinstance(loaded, Twtr)


def test_packaged_model_beats_slerp_on_real_test_windows():
    """The default checkpoint, on benchmark windows from test clips it never saw."""
    need_shared()
    from tweenkit.methods.baselines import Slerp
    from tweenkit.methods.twtr import TwtrMethod
    from tweenkit.tasks.benchmark import evaluate
    from tweenkit.tasks.datasets import open_dataset
    from tweenkit.tasks.lafan1_cache import load_split
    from tweenkit.tasks.protocol import evaluation_windows, position_stats

    model = TwtrMethod.load()
    ds = open_dataset(ZIP, SPLIT)
    ds.splits = {"test": split_names("test")[::8]}
    test = load_split(ds, "test", workers=1)
    rot, pos = evaluation_windows(test)
    mean, std = position_stats(rot, pos, test.skeleton.parents)
    for n in (5, 15, 30):
        ours = evaluate(model, rot, pos, n, mean, std, test.skeleton.parents)
        base = evaluate(Slerp(), rot, pos, n, mean, std, test.skeleton.parents)
        assert ours["l2p"] < base["l2p"] and ours["l2q"] < base["l2q"], (n, ours, base)


def test_twtr_complete_keeps_keys_exact(cli, bandai_clips, tmp_path):
    src, out = bandai_clips[3], tmp_path / "twtr.bvh"
    res = cli("complete", src, "-o", out, "--method", "twtr", "--every", "12")
    assert res.exit_code == 0, res.output
    a, b = raw_block(src.read_text()), raw_block(out.read_text())
    keys = sorted(set(range(0, len(a), 12)) | {len(a) - 1})
    assert a.shape == b.shape and np.abs(b[keys] - a[keys]).max() < 1e-4
    assert np.abs(b - a).max() > 1e-3  # and the in-betweens were generated, not copied


def test_giving_freed_memory_back_after_a_long_network_pass_changes_no_frame(bandai_clips, monkeypatch):
    """A long clip's network pass ends by giving the heap's free pages back (tweenkit.core.heap.trim);
    with the threshold lowered so a short clip takes that path, the completion is the same, bit for bit."""
    from tweenkit import formats
    from tweenkit.core import heap
    from tweenkit.core.keys import KeySpec
    from tweenkit.methods import twtr
    from tweenkit.pipeline import complete_clip

    clip = formats.read(bandai_clips[3])
    options = CompletionOptions(KeySpec(every=10), "twtr")
    before = complete_clip(clip, options).clip
    trims, real = [], heap.trim
    monkeypatch.setattr(twtr, "TRIM_FRAMES", 2)
    monkeypatch.setattr(heap, "trim", lambda: (trims.append(1), real()))
    after = complete_clip(clip, options).clip
    assert trims == [1]
    assert np.array_equal(before.rotations, after.rotations) and np.array_equal(before.positions, after.positions)


def test_padding_that_lines_the_gaps_up_changes_no_frame_beyond_float32(bandai_clips, monkeypatch):
    """A clip's first window is padded in front so its gap sits in the same columns as the others'
    (the network's last layer then runs on half the columns); with that padding at the back, as
    before, every frame is the same within the network's float32 precision, and the aligned
    windows are no longer than the unaligned ones."""
    from tweenkit import formats
    from tweenkit.core.keys import KeySpec
    from tweenkit.methods import twtr
    from tweenkit.pipeline import complete_clip

    spans = twtr.gap_windows(np.arange(0, 61, 10))
    lead = twtr.aligned_gaps(spans)
    assert lead[0] == 10 and not any(lead[1:])
    assert max(sh + e - s for sh, (s, _, _, e) in zip(lead, spans)) == max(e - s for s, _, _, e in spans)
    assert not any(twtr.aligned_gaps(twtr.gap_windows(np.array([0, 30, 32, 34]))))  # it would lengthen them

    clip = next(c for c in map(formats.read, bandai_clips) if c.num_frames > 3 * 30 + 1)  # three gaps at every 30
    for every in (10, 30):  # at every 30 the first window's padding is 30 frames
        options = CompletionOptions(KeySpec(every=every), "twtr")
        aligned = complete_clip(clip, options).clip
        monkeypatch.setattr(twtr, "aligned_gaps", lambda spans: [0] * len(spans))
        behind = complete_clip(clip, options).clip
        monkeypatch.undo()
        assert 0 < np.abs(aligned.rotations - behind.rotations).max() < 1e-5  # the layout changed; the frames did not
        assert np.abs(aligned.positions - behind.positions).max() < 1e-3  # cm


def test_training_resumes_from_its_checkpoint(lafan_small, tmp_path, monkeypatch):
    from tweenkit.tasks.train import TrainConfig, train

    monkeypatch.setenv("TWEENKIT_CACHE", str(lafan_small.parent / "cache"))
    cfg_path = tmp_path / "tiny.toml"
    cfg_path.write_text(TINY_TOML)
    cfg = TrainConfig.from_file(cfg_path)
    out = tmp_path / "run"
    first = train(lafan_small, None, out, cfg, workers=1)
    assert first["step"] == 1
    weights = (out / "model.safetensors").read_bytes()
    cfg.steps = 3
    second = train(lafan_small, None, out, cfg, workers=1)
    assert second["step"] == 3  # went on from step 1, not from scratch
    info = json.loads((out / "config.json").read_text())
    assert [h["step"] for h in info["history"]] == [1, 2, 3]
    assert (out / "model.safetensors").read_bytes() != weights


def test_batches_drawn_in_worker_processes_are_the_in_process_samplers_in_turn(real_windows):
    """``samplers = 2``: worker n draws what the in-process sampler seeded ``seed + n * WORKER_SEEDS``
    would, and the stream takes the workers' batches in turn, the same every run."""
    from itertools import islice

    from tweenkit.model.prefetch import WORKER_SEEDS
    from tweenkit.tasks.train import TrainConfig, batches

    cfg = TrainConfig(batch=3, samplers=2)
    got = [list(islice(batches(real_windows, cfg, 5), 4)) for _ in range(2)]
    cfg.samplers = 0
    here = [list(islice(batches(real_windows, cfg, 5 + n * WORKER_SEEDS), 2)) for n in (0, 1)]
    want = [here[0][0], here[1][0], here[0][1], here[1][1]]
    for run in got:
        for a, b in zip(run, want, strict=True):
            assert a.known.shape == b.known.shape and np.array_equal(a.known, b.known)
            assert np.array_equal(a.gt_rot, b.gt_rot) and np.array_equal(a.window.rot, b.window.rot)
    assert not np.array_equal(want[0].gt_rot[:, :3], want[1].gt_rot[:, :3])  # the workers draw different windows


def test_a_new_run_starts_from_the_weights_init_names(lafan_small, tmp_path, monkeypatch):
    from safetensors.torch import load_file

    from tweenkit.errors import UsageError
    from tweenkit.tasks.train import TrainConfig, train

    monkeypatch.setenv("TWEENKIT_CACHE", str(lafan_small.parent / "cache"))
    cfg_path = tmp_path / "tiny.toml"
    cfg_path.write_text(TINY_TOML)
    cfg = TrainConfig.from_file(cfg_path)
    train(lafan_small, None, tmp_path / "first", cfg, workers=1)
    cfg.lr, cfg.seed = 0.0, 7  # no update: the second run's weights are the first's, not a fresh draw
    cfg.model.interpolation = "cubic"  # fine-tuning may change what the input is filled with
    train(lafan_small, None, tmp_path / "second", cfg, workers=1, init=tmp_path / "first")
    a, b = (load_file(str(tmp_path / d / "model.safetensors")) for d in ("first", "second"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert json.loads((tmp_path / "second" / "config.json").read_text())["model"]["interpolation"] == "cubic"
    cfg.model.embed_q = 8
    with pytest.raises(UsageError, match="do not fit"):
        train(lafan_small, None, tmp_path / "third", cfg, workers=1, init=tmp_path / "first")


def test_a_120_fps_clip_gives_the_same_twtr_result_as_its_30_fps_version():
    """The network runs at its 30 fps training rate whatever the file's: keys every 40 frames at 120 fps
    are the same 10-frame gaps to it as keys every 10 at 30 fps."""
    from tweenkit import formats
    from tweenkit.core import quat
    from tweenkit.core.keys import KeySpec
    from tweenkit.pipeline import complete_clip

    need_shared()
    clip = formats.read(ASSETS / "bvh" / "xia_neutral_01_000.bvh")
    assert abs(clip.fps - 120) < 0.01
    at30 = complete_clip(clip, CompletionOptions(KeySpec(), "slerp", fps=30), exact_key_times=False).clip
    at120 = clip.frames(slice(0, (at30.num_frames - 1) * 4 + 1))
    fast = complete_clip(at120, CompletionOptions(KeySpec(every=40), "twtr")).clip
    slow = complete_clip(at30, CompletionOptions(KeySpec(every=10), "twtr")).clip
    assert np.degrees(quat.angle(fast.rotations[::4], slow.rotations)).max() < 0.5
    assert np.abs(fast.global_transforms()[1][::4] - slow.global_transforms()[1]).max() < 0.1  # cm
    # ... and between the 30 fps frames the 120 fps output is a smooth resampling, not a held pose.
    step = np.degrees(quat.angle(fast.rotations[1:], fast.rotations[:-1])).max()
    assert step < np.degrees(quat.angle(slow.rotations[1:], slow.rotations[:-1])).max() / 2


def test_keys_one_network_frame_apart_come_back_as_the_curves_the_network_rides_on(lafan_walk):
    """Keys every 4 frames at 120 fps are one network frame apart: nothing for the network to fill,
    so the in-betweens are the curves its answers ride on (its input curves where a joint's keys
    move, the bounded cubic ones where they hold), not SLERP between keys."""
    from tweenkit.core import quat
    from tweenkit.methods.base import Keyframes
    from tweenkit.methods.baselines import Slerp
    from tweenkit.methods.twtr import TwtrMethod

    rot, root, _ = lafan_walk
    pos = np.repeat(root[:, None], rot.shape[1], axis=1)
    keys, t = np.arange(0, len(rot), 4), np.arange(len(rot)) / 120.0
    k = Keyframes(None, t[keys], rot[keys], pos[keys])
    method = TwtrMethod.load(None)
    got, _ = method.fill(k, t)
    base, _ = method._base(k, t, np.float64)
    line, _ = Slerp().fill(k, t)
    assert np.degrees(quat.angle(got, base)).max() < 1e-3
    assert np.degrees(quat.angle(line, base)).max() > 0.1  # where SLERP's path is another


@pytest.mark.parametrize("fps", [60, 120])
def test_between_network_frames_the_correction_rides_on_the_curves(lafan_walk, fps, monkeypatch):
    """At 60 and 120 fps keys every 5 and 10 frames are two and a half network frames apart (three
    steps, all gaps alike). With the network's correction switched off, TWTR's output at every frame
    is its input curves at the output's own times: nothing is lost going to the network's rate and back."""
    from tweenkit.core import quat
    from tweenkit.methods.base import Keyframes
    from tweenkit.methods.baselines import Cubic
    from tweenkit.methods.twtr import TwtrMethod
    from tweenkit.model import correction

    rot, root, _ = lafan_walk
    pos = np.repeat(root[:, None], rot.shape[1], axis=1)
    every = fps // 12
    keys, t = np.arange(0, len(rot), every), np.arange(len(rot)) / fps
    k = Keyframes(None, t[keys], rot[keys], pos[keys])
    monkeypatch.setattr(correction, "weights_for", lambda table, known: np.zeros(known.shape))
    monkeypatch.setattr(correction, "stillness", lambda turn, shift: (np.ones(turn.shape), np.ones(shift.shape)))
    r, p = TwtrMethod.load(None).fill(k, t)
    c, cp = Cubic(bounded=False).fill(k, t)  # the network's input curves (every joint's keys taken as moving)
    assert np.degrees(quat.angle(r, c)).max() < 1e-3 and np.abs(p[:, 0] - cp[:, 0]).max() < 1e-3


def test_the_report_says_when_a_method_on_lafan1_does_worse_than_slerp(bandai_clips):
    from dataclasses import dataclass

    from tweenkit import read
    from tweenkit.core.keys import KeySpec
    from tweenkit.methods.baselines import ZeroVelocity
    from tweenkit.pipeline import complete_clip, heldout_check
    from tweenkit.retarget import retargeter_for

    @dataclass
    class HoldOnLafan1(ZeroVelocity):  # a poor method: holds each key, through retargeting like TWTR
        name: str = "hold"
        needs_lafan1: bool = True

    # Keys picked from a dense clip: the check is against the clip's own in-between frames, the
    # errors the completions' accuracy reports give.
    clip = read(bandai_clips[2])
    done = complete_clip(clip, CompletionOptions(KeySpec(every=10)), method=HoldOnLafan1())
    check = done.report.heldout_check
    slerp = complete_clip(clip, CompletionOptions(KeySpec(every=10), "slerp")).report.accuracy["position_error"]
    assert check["in_between_frames"] == len(done.generated) and check["ratio"] > 1.0
    assert np.allclose(check["position_error"]["hold"], done.report.accuracy["position_error"], rtol=1e-5)
    assert np.allclose(check["position_error"]["slerp"], slerp, rtol=1e-5)
    assert any("did worse than slerp on this clip's own" in n for n in done.report.notes) and done.notes
    # Without them (here: called as for a key-only file), every other run of keys is left out; with
    # runs of context keys it fills the long gaps they leave, not the one-frame holes between
    # context keys, where holding a key is as good as anything.
    clip = read(bandai_clips[4])
    spec = CompletionOptions(KeySpec(context=10, gap=30))
    keys = spec.keys.resolve(clip.num_frames)
    check = heldout_check(clip, keys, [HoldOnLafan1()], retargeter_for(clip, None, frames=keys))
    slerp_at_gap_30 = complete_clip(clip, spec).report.accuracy["position_error"]
    assert check["held_out_keys"] >= 11 and check["ratio"] > 1.0
    assert check["position_error"]["slerp"] > slerp_at_gap_30  # gaps as long as the clip's own, or longer
    for path in (bandai_clips[2], bandai_clips[4]):  # a raised hand (little motion), a walk
        rep = complete_clip(read(path), CompletionOptions(KeySpec(every=10), "twtr")).report
        assert bool(rep.notes) == (rep.heldout_check["ratio"] > 1.0)  # said exactly when it lost
    assert rep.heldout_check["ratio"] < 0.5 and not rep.notes  # on the walk TWTR is well ahead


def test_auto_is_the_method_that_fills_the_held_out_keys_best(cli, bandai_clips, tmp_path):
    res = cli("complete", bandai_clips[0], "-o", tmp_path / "a.bvh", "--every", "10", "--method", "auto", "--json")
    report = clip_report(json.loads(res.stdout))
    assert res.exit_code == 0 and report["method_requested"] == "auto"
    error = report["heldout_check"]["position_error"]
    assert set(error) == {"twtr", "cubic", "slerp"} and report["method"] == min(error, key=error.get)
    assert any(n.startswith(f"auto: {report['method']} filled") for n in report["notes"])
    crab = ASSETS / "bvh" / "ganimator_Crabnew_Crab-dance-long.bvh"
    res = cli("complete", crab, "-o", tmp_path / "crab.bvh", "--every", "10", "--method", "auto", "--json")
    assert res.exit_code == 0, res.output
    report = clip_report(json.loads(res.stdout))
    error = report["heldout_check"]["position_error"]
    assert set(error) == {"cubic", "slerp"} and report["method"] == min(error, key=error.get)  # no map: no twtr
    assert "no retarget map fits" in report["notes"][0] and "chose between cubic and slerp" in res.stderr
    res = cli("complete", crab, "-o", tmp_path / "crab2.bvh", "--every", "10", "--method", "twtr")
    assert res.exit_code == 1 and "no retarget map fits" in res.output and not (tmp_path / "crab2.bvh").exists()
    res = cli("complete", crab, "-o", tmp_path / "crab3.bvh", "--every", "10", "--json")
    assert res.exit_code == 0 and clip_report(json.loads(res.stdout))["method"] == "cubic"  # the default


@pytest.mark.parametrize(
    "file, every, bound",
    [
        ("ganimator_Joe_Walk-In-Circle.bvh", 15, 0.6),
        ("xia_neutral_01_000.bvh", 15, 0.65),
        ("bvhpython_test_mocapbank.bvh", 5, 0.65),
    ],
)
def test_twtr_beats_slerp_on_characters_it_never_saw(file, every, bound):
    """What holds of the asset figures (docs/benchmarks.md) at 30 fps: on a Mixamo and a CMU walk, keys
    every 15, and on a low-hipped idle of a Biovision rig, keys every 5, TWTR's joint position error is
    well below SLERP's (0.49, 0.52 and 0.52 measured; the idle was 1.88 before the posture augmentation),
    with less foot sliding."""
    from tweenkit import formats
    from tweenkit.core.keys import KeySpec
    from tweenkit.pipeline import complete_clip

    clip = complete_clip(
        formats.read(ASSETS / "bvh" / file), CompletionOptions(KeySpec(), "slerp", fps=30), exact_key_times=False
    ).clip
    twtr = complete_clip(clip, CompletionOptions(KeySpec(every=every), "twtr")).report
    slerp = complete_clip(clip, CompletionOptions(KeySpec(every=every), "slerp")).report
    t, s = twtr.accuracy["position_error"], slerp.accuracy["position_error"]
    assert t < bound * s, (t, s)
    assert twtr.checks["foot_sliding"] <= slerp.checks["foot_sliding"]


def test_training_mixes_the_varied_and_studios_packs_in_their_shares(lafan_small, tmp_path, monkeypatch):
    """Issues #23 and #45: the packs' clips join the training clips, each group drawn in its share,
    the joints a rig lacks masked out of the loss; the shares are recorded with the checkpoint."""
    from tweenkit.tasks.train import TrainConfig, train

    pack, studios = SHARED / "data" / "varied-motion.zip", SHARED / "data" / "studios-dev.zip"
    if not pack.exists() or not studios.exists():
        pytest.skip("the varied-motion or studios-dev pack is not in ../shared")
    monkeypatch.setenv("TWEENKIT_CACHE", str(lafan_small.parent / "cache"))
    shares = "[sources]\nmain = 0.4\nidle = 0.15\nsalsa = 0.1\nmartial = 0.1\nindian = 0.05\ndeepmimic = 0.1\nstudios = 0.1\n"
    packs = f'steps = 2\nvaried = "{pack}"\nstudios = "{studios}"'
    (tmp_path / "mixed.toml").write_text(TINY_TOML.replace("steps = 1", packs) + shares)
    cfg = TrainConfig.from_file(tmp_path / "mixed.toml")
    last = train(lafan_small, None, tmp_path / "run", cfg, workers=1)
    assert last["step"] == 2 and np.isfinite(last["loss"])
    info = json.loads((tmp_path / "run" / "config.json").read_text())
    assert info["config"]["sources"]["idle"] == 0.15 and info["config"]["train"]["varied"] == str(pack)
    assert info["config"]["sources"]["studios"] == 0.1 and info["config"]["train"]["studios"] == str(studios)


def test_the_self_check_of_a_key_only_file_leaves_out_every_other_key(bandai_clips):
    """A key-only file's keys are consecutive frames far apart in time: each is a run of its own,
    so the check still leaves every other one out (runs of consecutive frames are for dense clips)."""
    from tweenkit import read
    from tweenkit.core.keys import KeySpec
    from tweenkit.pipeline import complete_clip

    clip = read(bandai_clips[4])
    keys = np.arange(0, clip.num_frames, 10)
    keyed = clip.frames(keys)
    keyed = keyed.replace(meta=keyed.meta.replace(keyed=True))
    check = complete_clip(keyed, CompletionOptions(KeySpec(), "twtr", fps=clip.fps)).report.heldout_check
    assert check is not None and check["held_out_keys"] == min((len(keys) - 1) // 2, 16) >= 3


def test_the_estimate_of_a_key_only_file_calls_a_tie_no_loss(bandai_clips):
    """On held-out keys (an estimate, from gaps twice the file's own) a method a hair behind SLERP is
    no loss: SLERP a hundredth of a second late, 1.01 of SLERP's error there on a raised-hands clip,
    gets no note; a method that holds each key (far behind) does."""
    from dataclasses import dataclass

    from tweenkit import read
    from tweenkit.core.keys import KeySpec
    from tweenkit.methods.baselines import Slerp, ZeroVelocity
    from tweenkit.pipeline import complete_clip

    @dataclass
    class LateSlerp(Slerp):
        name: str = "late"
        needs_lafan1: bool = True

        def fill(self, keys, times, dtype=np.float64):
            return Slerp.fill(self, keys, np.maximum(times - 0.01, keys.times[0]), dtype)

    @dataclass
    class HoldOnLafan1(ZeroVelocity):
        name: str = "hold"
        needs_lafan1: bool = True

    clip = read(bandai_clips[0])
    keyed = clip.frames(np.arange(0, clip.num_frames, 10))
    keyed = keyed.replace(meta=keyed.meta.replace(keyed=True))
    options = CompletionOptions(KeySpec(), fps=clip.fps)
    late = complete_clip(keyed, options, method=LateSlerp()).report
    assert 1.0 < late.heldout_check["ratio"] < 1.05 and not late.notes
    hold = complete_clip(keyed, options, method=HoldOnLafan1()).report
    assert hold.heldout_check["ratio"] > 1.05 and any("held-out keys" in n for n in hold.notes)
