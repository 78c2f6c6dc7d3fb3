"""Checkpoints: ``model.safetensors`` (weights only, never unpickled) + ``config.json``.

``config.json`` holds the model settings, the tweenkit version, the training settings and
step, and the validation history. A checkpoint is a folder with both files; a path to
the ``.safetensors`` file works too (the JSON lies beside it).
"""
from __future__ import annotations

import json
from pathlib import Path

from tweenkit.atomic import atomic_path, write_json
from tweenkit.errors import CheckpointError

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "data" / "twtr_default"
WEIGHTS, CONFIG, OPTIMIZER = "model.safetensors", "config.json", "optimizer.safetensors"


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
    write_json(info, folder / CONFIG)


def load(path: str | Path | None = None):
    """The model in eval mode and its config dict. Raises CheckpointError on any mismatch."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    from tweenkit.model.network import Twtr, TwtrConfig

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
