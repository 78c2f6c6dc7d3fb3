"""TWTR as one ONNX file: the network, its config, calibration table and version in its metadata.

The exported graph is :class:`InferenceGraph`: the same weights and the same arithmetic as
:class:`tweenkit.model.network.Twtr` in eval mode, written for ONNX Runtime's CPU kernels: every
projection one Gemm on (frames, features), each attention one ``Attention`` node (opset 23) on
heads side by side, instead of ``nn.MultiheadAttention``'s transposes (on two cores 25-40% more
windows per second than the direct export), and with the padding masks always applied
(a graph has no branch on the data; where nothing is padded they mask nothing). With the
envelope the last decoder layer runs only for the frames that are wanted (the input ``want``: the
unknown frames whose answers the caller keeps) in some window of the batch: at keys and padding
the envelope is 0 and the output is the input whatever the network says, and a whole clip's
window around a gap also holds the gaps beside it, which other windows answer (with keys every
10, 18 of its 27 unknown frames). Batch and window
length are dynamic. The metadata key ``tweenkit`` holds the checkpoint's ``config.json`` (the
model settings, ``correction_weights``, the training record) and ``tweenkit_version`` the
version that wrote it, so :mod:`tweenkit.model.onnx_runtime` needs nothing beside the file.
Needs torch, onnx and onnxscript (``pip install 'tweenkit[train]'``).
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import warnings
from collections.abc import Iterator
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from tweenkit.atomic import atomic_path
from tweenkit.model.network import Twtr
from tweenkit.model.onnx_runtime import INPUTS, METADATA_KEY
from tweenkit.version import __version__

OPSET = 23
OUTPUTS = ("out_rot", "out_root", "out_vel")
VERSION_KEY = "tweenkit_version"


@torch.library.custom_op("tweenkit::attention", mutates_args=())
def attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, mask: torch.Tensor, heads: int) -> torch.Tensor:
    """Multi-head attention on (B, T, E) queries, keys and values, heads side by side in E; ``mask``
    (B, 1, T, T) True where a query may attend to a key. Exported as one ONNX ``Attention`` node in
    this layout, with none of the transposes that splitting the heads in the graph would take."""
    B, T, E = q.shape

    def split(x: torch.Tensor) -> torch.Tensor:
        return x.reshape(B, -1, heads, E // heads).transpose(1, 2)

    return F.scaled_dot_product_attention(split(q), split(k), split(v), attn_mask=mask).transpose(1, 2).reshape(B, T, E)


@attention.register_fake
def _(q, k, v, mask, heads):
    return torch.empty_like(q)


def _attention_onnx(q, k, v, mask, heads: int):
    from onnxscript import opset23

    y, *_ = opset23.Attention(q, k, v, mask, q_num_heads=heads, kv_num_heads=heads)
    return y


def _attention(m: nn.MultiheadAttention, x: torch.Tensor, kv: torch.Tensor, mask: torch.Tensor, B: int) -> torch.Tensor:
    """``m`` (packed in-projection) on queries ``x`` (B * Tq, E) and keys/values ``kv`` (B * T, E),
    flat so that every projection is one Gemm."""
    E = x.shape[-1]
    w, b = m.in_proj_weight, m.in_proj_bias
    q, k, v = (F.linear(y, w[i * E : (i + 1) * E], b[i * E : (i + 1) * E]).reshape(B, -1, E) for i, y in enumerate((x, kv, kv)))
    return m.out_proj(attention(q, k, v, mask, m.num_heads).reshape(-1, E))


def _decoder_layer(
    layer: nn.Module, y: torch.Tensor, x: torch.Tensor, memory: torch.Tensor, mask: torch.Tensor, B: int
) -> torch.Tensor:
    """A pre-norm decoder layer on the frames ``y`` (B * Tq, E) of the decoder's input ``x``
    (B * T, E), attending to all of ``x`` and ``memory``; ``mask`` (B, 1, Tq, T)."""
    y = y + _attention(layer.self_attn, layer.norm1(y), layer.norm1(x), mask, B)
    y = y + _attention(layer.multihead_attn, layer.norm2(y), memory, mask, B)
    return y + layer.linear2(F.relu(layer.linear1(layer.norm3(y))))


class InferenceGraph(nn.Module):
    """:class:`Twtr`'s eval-mode forward in the form that exports (pre-norm layers, ReLU, as built)."""

    def __init__(self, model: Twtr):
        super().__init__()
        if not model.config.pre_norm:
            raise ValueError("only pre-norm TWTR models export")
        self.model = model.eval()

    def forward(self, q, p, v, tta, kind, want):
        m, (B, T) = self.model, kind.shape
        tokens = m.embed(q, p, v, tta, kind).reshape(B * T, -1)
        mask = (kind != 2)[:, None, None, :].expand(B, 1, T, T)  # padded frames are never attended to
        memory = tokens
        for layer in m.transformer.encoder.layers:
            h = layer.norm1(memory)
            memory = memory + _attention(layer.self_attn, h, h, mask, B)
            memory = memory + layer.linear2(F.relu(layer.linear1(layer.norm2(memory))))
        memory = m.transformer.encoder.norm(memory)
        y = tokens
        *layers, last = m.transformer.decoder.layers
        for layer in layers:
            y = _decoder_layer(layer, y, y, memory, mask, B)
        if not (m.config.residual and m.config.envelope):
            y = _decoder_layer(last, y, y, memory, mask, B)
            return m.decode(m.transformer.decoder.norm(y).reshape(B, T, -1), q, p, v, kind)
        # The last layer only for the frames wanted in some window: elsewhere the caller keeps nothing,
        # and at keys and padding the envelope is 0 and the output is the input whatever the network says.
        last_frame = torch.arange(T, device=kind.device) == T - 1  # never no frame: Attention takes no empty query
        cols = torch.nonzero((want & (kind == 1)).any(dim=0) | last_frame).squeeze(1)
        rows = (torch.arange(B, device=cols.device)[:, None] * T + cols[None]).reshape(-1)  # those frames of every window
        part = _decoder_layer(last, y[rows], y, memory, mask[:, :, cols], B)
        y = y.index_copy(0, rows, part)
        return m.decode(m.transformer.decoder.norm(y).reshape(B, T, -1), q, p, v, kind)


def export_onnx(model: Twtr, info: dict, path: str | Path) -> Path:
    """Write ``model`` with ``info`` (its ``config.json``) in the metadata to ``path``, atomically."""
    import onnx

    graph = InferenceGraph(model)
    B, T, J = 2, 41, model.config.joints
    kind = torch.ones(B, T, dtype=torch.long)
    kind[:, [0, -1]] = 0
    example = (torch.zeros(B, T, J, 4), torch.zeros(B, T, 3), torch.zeros(B, T, 3), torch.zeros(B, T), kind, kind == 1)
    batch, frames = torch.export.Dim("batch"), torch.export.Dim("frames", min=2, max=4096)
    with torch.no_grad(), _quiet():
        program = torch.onnx.export(
            graph,
            example,
            dynamo=True,
            opset_version=OPSET,
            input_names=list(INPUTS),
            output_names=list(OUTPUTS),
            dynamic_shapes=tuple({0: batch, 1: frames} for _ in INPUTS),
            external_data=False,
            verbose=False,
            custom_translation_table={torch.ops.tweenkit.attention.default: _attention_onnx},
        )
    proto = program.model_proto
    set_metadata(proto, info)
    path = Path(path)
    with atomic_path(path) as tmp:
        onnx.save(proto, str(tmp))
    return path


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """The exporter's progress lines (stdout), warnings and log records kept off the user's terminal."""
    logging.disable(logging.WARNING)
    try:
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logging.disable(logging.NOTSET)


def export_checkpoint(checkpoint_path: str | Path | None, output: str | Path | None = None) -> Path:
    """Export a checkpoint (folder or weights file) to ``output``, by default its folder's ``model.onnx``."""
    from tweenkit.model import checkpoint

    model, info = checkpoint.load(checkpoint_path)
    return export_onnx(model, info, output or checkpoint.onnx_path(checkpoint_path))


def set_metadata(proto, info: dict) -> None:
    """Put ``info`` and this version into an ONNX ModelProto's metadata (replacing what was there)."""
    import onnx

    props = {p.key: p.value for p in proto.metadata_props}
    onnx.helper.set_metadata_props(proto, {**props, METADATA_KEY: json.dumps(info), VERSION_KEY: __version__})


def update_metadata(path: str | Path, info: dict) -> None:
    """Rewrite the metadata of the ONNX file at ``path`` (after calibration), atomically."""
    import onnx

    proto = onnx.load(str(path))
    set_metadata(proto, info)
    with atomic_path(Path(path)) as tmp:
        onnx.save(proto, str(tmp))
