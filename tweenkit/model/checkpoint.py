"""Checkpoints: ``model.safetensors`` (weights only, never unpickled) + ``config.json``.

``config.json`` holds the model settings, the tweenkit version, the training settings and
step, and the validation history. A checkpoint is a folder with both files; a path to
the ``.safetensors`` file works too (the JSON lies beside it).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from tweenkit.errors import CheckpointError

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "data" / "twtr_default"
WEIGHTS, CONFIG = "model.safetensors", "config.json"


def resolve(path: str | Path | None) -> tuple[Path, Path]:
    """(weights, config) paths of a checkpoint folder or weights file."""
    p = Path(path) if path else DEFAULT_CHECKPOINT
    if p.is_dir():
        return p / WEIGHTS, p / CONFIG
    return p, p.with_name(CONFIG)


def save(model, info: dict, folder: str | Path, extra_tensors: dict | None = None) -> None:
    """Write weights and config atomically into ``folder``."""
    from safetensors.torch import save_file

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    tmp_w = folder / f".{WEIGHTS}.tmp"
    save_file(state, str(tmp_w), metadata={"format": "tweenkit-twtr"})
    tmp_c = folder / f".{CONFIG}.tmp"
    tmp_c.write_text(json.dumps(info, indent=2))
    if extra_tensors:
        save_file({k: v.detach().cpu().contiguous() for k, v in extra_tensors.items()}, str(folder / "optimizer.safetensors"))
    os.replace(tmp_w, folder / WEIGHTS)
    os.replace(tmp_c, folder / CONFIG)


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
