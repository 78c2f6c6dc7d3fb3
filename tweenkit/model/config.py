"""TWTR's settings, and what inference needs of a network, without torch.

:class:`TwtrConfig` is the model's shape and input filling (``config.json``'s ``model``);
:class:`Network` is what :class:`tweenkit.methods.twtr.TwtrMethod` runs: the torch module
(:mod:`tweenkit.model.network`) or its ONNX export run by ONNX Runtime
(:mod:`tweenkit.model.onnx_runtime`), the same numbers either way.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Protocol

import numpy as np


@dataclass
class TwtrConfig:
    joints: int = 22
    embed_p: int = 16
    embed_v: int = 16
    embed_q: int = 8
    heads: int = 8
    encoder_layers: int = 2
    decoder_layers: int = 2
    feedforward: int = 512
    dropout: float = 0.2
    attention_dropout: float = 0.0
    residual: bool = True
    residual_scale: float = 0.05
    pre_norm: bool = True
    interpolation: str = "slerp"
    envelope: bool = False  # corrections scaled by 4u(1-u) across each gap: nil at the keys
    basis: float = 10000.0

    @property
    def d_model(self) -> int:
        return self.embed_p + self.embed_v + self.joints * self.embed_q

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TwtrConfig:
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown model settings: {', '.join(sorted(unknown))}")
        return cls(**data)


class Network(Protocol):
    """A TWTR network: its config, and one batch of windows through it (numpy arrays, shapes as
    :meth:`tweenkit.model.network.Twtr.forward`), returning rotations, root positions and velocities.
    ``want`` (B, T) bool, where given, are the unknown frames whose answers the caller keeps: a
    network may answer the other unknown frames with anything (the ONNX graph skips its last layer
    there)."""

    config: TwtrConfig
    concurrency: int  # calls that may run at once (each on one thread)

    def run(
        self,
        rot: np.ndarray,
        root: np.ndarray,
        vel: np.ndarray,
        tta: np.ndarray,
        kind: np.ndarray,
        want: np.ndarray | None = None,
    ) -> tuple[np.ndarray, ...]: ...
