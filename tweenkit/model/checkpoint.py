"""Checkpoints: ``model.safetensors`` (weights only, never unpickled) + ``config.json``, and
``model.onnx``, the same network for ONNX Runtime with the config in its metadata.

``config.json`` holds the model settings, the tweenkit version that wrote it, the training
settings and step, and the validation history. A checkpoint is a folder with these files; a
path to the ``.safetensors`` file works too (the JSON lies beside it), and a path to an
``.onnx`` file is a whole model by itself. Completing runs the ONNX file (no torch needed);
training, calibrating and exporting need the torch weights (``pip install 'tweenkit[train]'``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from tweenkit.atomic import atomic_path, write_json
from tweenkit.errors import CheckpointError, UsageError, require_extra
from tweenkit.version import __version__

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "data" / "twtr_default"
WEIGHTS, CONFIG, OPTIMIZER, ONNX = "model.safetensors", "config.json", "optimizer.safetensors", "model.onnx"
RUNTIMES = ("onnx", "torch")


def resolve(path: str | Path | None) -> tuple[Path, Path]:
    """(weights, config) paths of a checkpoint folder or weights file."""
    p = Path(path) if path else DEFAULT_CHECKPOINT
    if p.is_dir():
        return p / WEIGHTS, p / CONFIG
    return p, p.with_name(CONFIG)


def save(model, info: dict, folder: str | Path, optimizer_tensors: dict | None = None) -> None:
    """Write weights, config (and the optimizer's state) into ``folder``, each file atomically."""
    from safetensors.torch import save_file

    def tensors(d: dict) -> dict:
        return {k: v.detach().cpu().contiguous() for k, v in d.items()}

    folder = Path(folder)
    if optimizer_tensors:
        with atomic_path(folder / OPTIMIZER) as tmp:
            save_file(tensors(optimizer_tensors), str(tmp))
    with atomic_path(folder / WEIGHTS) as tmp:
        save_file(tensors(model.state_dict()), str(tmp), metadata={"format": "tweenkit-twtr"})
    write_json({**info, "version": __version__}, folder / CONFIG)


def onnx_path(path: str | Path | None) -> Path:
    """The ONNX file of a checkpoint: the path itself if it is one, else ``model.onnx`` in its folder."""
    p = Path(path) if path else DEFAULT_CHECKPOINT
    if p.suffix.lower() == ".onnx":
        return p
    return (p if p.is_dir() else p.parent) / ONNX


def load_network(path: str | Path | None = None, runtime: str = "onnx"):
    """The network of a checkpoint for inference and its config dict, through ONNX Runtime (the
    checkpoint's ``model.onnx``) or torch (its weights)."""
    if runtime not in RUNTIMES:
        raise UsageError(f"unknown runtime {runtime!r} (choose from {', '.join(RUNTIMES)})")
    if runtime == "torch":
        require_extra("torch", "train", "--runtime torch")
        return load(path)
    given = Path(path) if path else DEFAULT_CHECKPOINT
    if not given.exists():
        raise (UsageError if path else CheckpointError)("no such checkpoint", given)
    onnx = onnx_path(given)
    if not onnx.exists():
        raise CheckpointError(
            f"no {ONNX} in this checkpoint (write it with `tweenkit export-onnx`, or use --runtime torch)", given
        )
    from tweenkit.model import onnx_runtime

    return onnx_runtime.load(onnx)


def load(path: str | Path | None = None):
    """The torch model in eval mode and its config dict. Raises CheckpointError on any mismatch."""
    require_extra("torch", "train", "loading torch weights")
    if path is not None and Path(path).suffix.lower() == ".onnx":
        raise CheckpointError("an ONNX file holds no torch weights: name the checkpoint folder", path)
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    from tweenkit.model.config import TwtrConfig
    from tweenkit.model.network import Twtr

    weights, config_path = resolve(path)
    if not weights.exists():
        raise CheckpointError("no such checkpoint (expected model.safetensors)", weights)
    try:
        info = json.loads(config_path.read_text())
        config = TwtrConfig.from_dict(info["model"])
    except FileNotFoundError:
        raise CheckpointError("checkpoint has no config.json beside its weights", config_path) from None
    except (ValueError, KeyError, TypeError) as e:
        raise CheckpointError(f"config.json is not a TWTR config ({e})", config_path) from None
    if info.get("version", __version__).split(".")[0] != __version__.split(".")[0]:
        raise CheckpointError(f"written by tweenkit {info['version']}, which this version {__version__} cannot read", config_path)
    try:
        state = load_file(str(weights))
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"weights are corrupt ({e})", weights) from None
    model = Twtr(config)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as e:
        first = str(e).splitlines()[1].strip() if "\n" in str(e) else str(e)
        raise CheckpointError(f"weights do not match the config ({first})", weights) from None
    model.eval()
    return model, info


def average(paths: Sequence[str | Path], folder: str | Path) -> dict:
    """Write the element-wise mean of checkpoints' weights into ``folder`` as a new checkpoint, and
    return its config. The checkpoints must be fine-tunes of one model (the same settings and
    position statistics); the mean is uncalibrated (``tweenkit calibrate`` it next, which exports
    its ``model.onnx``)."""
    if len(paths) < 2:
        raise UsageError("averaging needs at least two checkpoints")
    models, infos = zip(*(load(path) for path in paths))
    for path, info in zip(paths[1:], infos[1:]):
        for key, what in (("model", "model settings"), ("position_stats", "position statistics")):
            if info.get(key) != infos[0].get(key):
                raise CheckpointError(f"its {what} differ from {paths[0]}'s: not fine-tunes of one model", path)
    states = [m.state_dict() for m in models]
    mean = {k: sum(s[k] for s in states) / len(states) if states[0][k].is_floating_point() else states[0][k] for k in states[0]}
    models[0].load_state_dict(mean)
    keep = ("format", "model", "position_stats", "data", "split", "config")
    info = {k: infos[-1][k] for k in keep if k in infos[-1]}
    info["averaged"] = [{"checkpoint": str(path), "step": i.get("step")} for path, i in zip(paths, infos)]
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for stale in (ONNX, OPTIMIZER):  # an earlier checkpoint's, which calibrate would otherwise keep
        (folder / stale).unlink(missing_ok=True)
    save(models[0], info, folder)
    return info
