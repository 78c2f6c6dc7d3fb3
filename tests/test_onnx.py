"""TWTR through ONNX Runtime: the same outputs as the torch path, one file a whole model, the export."""

import json

import numpy as np
import pytest
from helpers import ASSETS, SHARED, need_shared

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.core.keys import KeySpec
from tweenkit.errors import CheckpointError, RetargetError
from tweenkit.methods.twtr import TwtrMethod
from tweenkit.model import checkpoint
from tweenkit.model.onnx_runtime import OnnxNetwork
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip
from tweenkit.retarget import skeleton_retargeter

RAD, CM = 1e-4, 1e-3  # the tolerances: per joint rotation, per position (the clip's units; cm here)


def _close(a_rot, a_pos, b_rot, b_pos) -> tuple[float, float]:
    return float(quat.angle(a_rot, b_rot).max()), float(np.abs(np.asarray(a_pos) - np.asarray(b_pos)).max())


def test_the_packaged_model_runs_through_onnx_runtime_by_default():
    method = TwtrMethod.load()
    assert isinstance(method.model, OnnxNetwork) and method.calibrated
    torch_info = json.loads((checkpoint.DEFAULT_CHECKPOINT / "config.json").read_text())
    assert method.info["correction_weights"] == torch_info["correction_weights"]  # the table travels in the file
    assert method.model.config.to_dict() == torch_info["model"]
    meta = method.model.session.get_modelmeta().custom_metadata_map
    assert meta["tweenkit_version"] and json.loads(meta["tweenkit"])["step"] == torch_info["step"]


def test_onnx_matches_torch_on_the_benchmark_windows():
    need_shared()
    from helpers import SPLIT, ZIP

    from tweenkit.tasks.benchmark import fill_windows
    from tweenkit.tasks.datasets import open_dataset
    from tweenkit.tasks.lafan1_cache import load_split
    from tweenkit.tasks.protocol import N_PAST, evaluation_windows

    rot, pos = evaluation_windows(load_split(open_dataset(ZIP, SPLIT), "test"))
    rot, pos = rot[::3], pos[::3]  # every third window of the test split, all four lengths
    onnx, torch_path = TwtrMethod.load(), TwtrMethod.load(runtime="torch")
    for n in (5, 15, 30, 45):
        known, trans = np.r_[np.arange(N_PAST), [N_PAST + n]], np.arange(N_PAST, N_PAST + n)
        a, b = fill_windows(onnx, rot, pos, known, trans), fill_windows(torch_path, rot, pos, known, trans)
        rad, cm = _close(*a, *b)
        assert rad < RAD and cm < CM, (n, rad, cm)


def test_windows_with_nothing_to_fill_come_back_as_they_went_in():
    """The exported graph runs its last layer only for frames unknown in some window; a batch with
    none (all keys, or keys and padding) still runs, and gives what torch gives: the input."""
    onnx, torch_path = (checkpoint.load_network(None, runtime)[0] for runtime in ("onnx", "torch"))
    rng = np.random.default_rng(1)
    B, T = 3, 12
    rot = quat.normalize(rng.normal(size=(B, T, 22, 4)))
    root, vel = rng.normal(size=(B, T, 3)) * 50, rng.normal(size=(B, T, 3))
    tta = np.maximum(T - 1 - np.arange(T), 0)[None].repeat(B, 0).astype(float)
    for kind in (np.zeros((B, T), np.int64), np.where(np.arange(T) < 8, 0, 2)[None].repeat(B, 0)):
        a, b = onnx.run(rot, root, vel, tta, kind), torch_path.run(rot, root, vel, tta, kind)
        rad, cm = _close(a[0], a[1], b[0], b[1])
        assert rad < RAD and cm < CM and _close(a[0], a[1], rot, root)[0] < RAD


def test_the_last_layer_skips_frames_not_wanted_and_older_files_still_run(tmp_path):
    """A clip's window around a gap holds the gaps beside it: the graph leaves its last layer out
    there (``want``), and the wanted frames' answers are those of the whole graph. A file exported
    before the graph took ``want`` (five inputs) still loads and runs."""
    import onnx
    from onnx import helper

    net, info = checkpoint.load_network(None, "onnx")
    rng = np.random.default_rng(2)
    B, T = 2, 31
    rot = quat.normalize(np.array([1.0, 0, 0, 0]) + 0.2 * rng.normal(size=(B, T, 22, 4)))
    root, vel = rng.normal(size=(B, T, 3)) * 50, rng.normal(size=(B, T, 3))
    kind = np.ones((B, T), np.int64)
    kind[:, [0, 10, 20, 30]] = 0
    tta = np.maximum(30 - np.arange(T), 0)[None].repeat(B, 0).astype(float)
    want = np.zeros((B, T), bool)
    want[:, 11:20] = True
    whole, part = net.run(rot, root, vel, tta, kind), net.run(rot, root, vel, tta, kind, want)
    assert np.array_equal(whole[0][want], part[0][want]) and np.array_equal(whole[1][want], part[1][want])
    assert _close(whole[0][~want], whole[1][~want], part[0][~want], part[1][~want])[0] > 1e-3  # skipped there

    model = onnx.load(str(checkpoint.DEFAULT_CHECKPOINT / "model.onnx"))
    model.graph.input.remove(next(i for i in model.graph.input if i.name == "want"))
    one = helper.make_node("Constant", [], ["one"], value=helper.make_tensor("one", onnx.TensorProto.INT64, [], [1]))
    model.graph.node.insert(0, helper.make_node("Equal", ["kind", "one"], ["want"]))
    model.graph.node.insert(0, one)
    old = tmp_path / "old.onnx"
    onnx.save(model, str(old))
    method = TwtrMethod.load(old)
    assert not method.model.wants and method.info == info
    again = method.model.run(rot, root, vel, tta, kind, want)  # want is not for it: every frame answered
    assert all(np.array_equal(a, b) for a, b in zip(whole, again))


def _asset_clips():
    """Every shared BVH asset a map fits, at 30 fps (as bench/twtr_assets.py runs them)."""
    for path in sorted((ASSETS / "bvh").glob("*.bvh")):
        clip = formats.read(path)
        try:
            skeleton_retargeter(clip.skeleton)
        except RetargetError:
            continue
        if abs(clip.fps - 30.0) > 1e-3:
            clip = complete_clip(clip, CompletionOptions(KeySpec(), "slerp", fps=30.0), exact_key_times=False).clip
        if clip.num_frames >= 60:
            yield path.stem, clip


@pytest.mark.slow
def test_onnx_matches_torch_on_every_shared_asset_run():
    need_shared()
    runs = 0
    for name, clip in _asset_clips():
        for every in (5, 10, 15, 30):
            a, b = (
                complete_clip(clip, CompletionOptions(KeySpec(every=every), "twtr", runtime=r)).clip for r in ("onnx", "torch")
            )
            rad, cm = _close(a.rotations, a.positions, b.rotations, b.positions)
            assert rad < RAD and cm < CM, (name, every, rad, cm)
            runs += 1
    assert runs >= 70  # 19 clips x 4 spacings as the asset table has them (76)


def test_an_onnx_file_is_a_whole_model(tmp_path, cli, bandai_clips):
    """--checkpoint FILE.onnx alone, anywhere, gives what the packaged folder gives."""
    import shutil

    alone = tmp_path / "elsewhere" / "twtr.onnx"
    alone.parent.mkdir()
    shutil.copy(checkpoint.DEFAULT_CHECKPOINT / "model.onnx", alone)
    outs = []
    for extra in ([], ["--checkpoint", str(alone)]):
        out = tmp_path / f"o{len(outs)}.bvh"
        res = cli("complete", bandai_clips[0], "-o", out, "--every", "10", "--method", "twtr", *extra)
        assert res.exit_code == 0, res.output
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]


def test_bad_onnx_files_and_runtimes_are_one_line_errors(tmp_path, cli, bandai_clips):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    with pytest.raises(CheckpointError, match="not an ONNX model"):
        TwtrMethod.load(bad)
    folder = tmp_path / "no_onnx"
    folder.mkdir()
    for f in ("model.safetensors", "config.json"):
        (folder / f).write_bytes((checkpoint.DEFAULT_CHECKPOINT / f).read_bytes())
    res = cli("complete", bandai_clips[0], "-o", tmp_path / "o.bvh", "--every", "10", "--method", "twtr", "--checkpoint", folder)
    assert res.exit_code == 1 and "no model.onnx in this checkpoint" in res.output and "export-onnx" in res.output
    res = cli(
        "complete", bandai_clips[0], "-o", tmp_path / "o.bvh", "--every", "10", "--method", "twtr", "--runtime", "tensorflow"
    )
    assert res.exit_code == 2 and "unknown runtime 'tensorflow'" in res.output
    assert not (tmp_path / "o.bvh").exists()


def test_export_onnx_writes_a_model_that_matches_its_checkpoint(tmp_path, cli, bandai_clips):
    """A tiny checkpoint exported by the command: dynamic batch and window length, same numbers as torch."""
    from tweenkit.model.config import TwtrConfig
    from tweenkit.model.network import Twtr

    folder = tmp_path / "tiny"
    config = TwtrConfig(
        embed_p=8, embed_v=8, embed_q=4, heads=4, feedforward=64, dropout=0.0, interpolation="cubic", envelope=True
    )
    import torch

    torch.manual_seed(3)
    model = Twtr(config).eval()
    checkpoint.save(model, {"format": "tweenkit-twtr", "model": config.to_dict()}, folder)
    res = cli("export-onnx", folder)
    assert res.exit_code == 0, res.output
    onnx, _ = checkpoint.load_network(folder)
    rng = np.random.default_rng(0)
    for B, T in ((1, 12), (5, 73)):
        rot = quat.normalize(rng.normal(size=(B, T, 22, 4)))
        root, vel = rng.normal(size=(B, T, 3)) * 50, rng.normal(size=(B, T, 3))
        kind = np.ones((B, T), dtype=np.int64)
        kind[:, [0, T // 2, T - 1]] = 0
        kind[0, T - 3 :] = 2  # padding, masked
        tta = np.maximum(T - 1 - np.arange(T), 0)[None].repeat(B, 0).astype(float)
        a, b = onnx.run(rot, root, vel, tta, kind), model.run(rot, root, vel, tta, kind)
        valid = kind != 2
        rad, cm = _close(a[0][valid], a[1][valid], b[0][valid], b[1][valid])
        assert rad < RAD and cm < CM, (B, T, rad, cm)
    res = cli("export-onnx", folder, "-o", folder / "model.onnx")
    assert res.exit_code == 2 and "exists" in res.output


def test_training_commands_without_torch_name_the_extra(monkeypatch, cli, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "torch" else real(name, *a))
    data = SHARED / "data" / "bandai-namco-motion-2.zip"
    for args in (
        ["train", "--data", data, "-o", tmp_path / "run"],
        ["calibrate", "--data", data, "-c", tmp_path],
        ["export-onnx", checkpoint.DEFAULT_CHECKPOINT, "-o", tmp_path / "m.onnx"],
    ):
        res = cli(*args)
        assert res.exit_code == 2, res.output
        assert res.output.strip().count("\n") == 0 and "pip install 'tweenkit[train]'" in res.output, res.output
