"""TWTR, the Tween Transformer (the paper's section 3.1), in torch.

Input encoding: three two-layer ReLU FFNs, hidden 16 for each joint's local quaternion
(one FFN shared by all joints), 8 for the root position and 8 for the root velocity,
output sizes ``embed_q``, ``embed_p``, ``embed_v``; concatenated into one token per frame
of size ``d_model = embed_p + embed_v + J * embed_q``. Added to it: the sinusoidal
encoding of time to arrival (basis 10000) and a learnable embedding of the frame's kind
(key / unknown / ignored).

Transformer: a standard ``nn.Transformer`` encoder-decoder. The encoder reads the token
sequence; the decoder input is the same token sequence (the masked, interpolated
input), so every frame is generated in one pass. Ignored frames are masked from
attention with key-padding masks on both; no causal mask is used, since the
in-betweens depend on the keys after them as much as on those before.

Output decoding: the decoder's tokens split back into root position, root velocity and
per-joint slices, each through a two-layer ReLU FFN with the same hidden sizes, giving
3, 3 and 4 values. Addition (``residual = true``, as the Delta-Interpolator does): the
network predicts corrections to the interpolated input rather than absolute values, so an
untrained network starts near the interpolation baseline. With ``envelope`` the corrections
are also scaled by 4u(1-u) across each gap (u the frame's fraction of the way between its keys),
so they vanish at the keys as the interpolation's own error does: the frames next to a key
follow from it smoothly instead of jumping by whatever the network adds. The corrections are scaled by
``residual_scale`` (0.05): residuals are small (a few hundredths in quaternion components,
a few cm at the root), and with the heads' ordinary initialisation the gradients reach
every layer from the first step (with near-zero heads instead, nothing upstream learned).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import torch
from torch import nn

from tweenkit.model.config import TwtrConfig

POS_SCALE = 100.0  # cm -> network units (m)
VEL_SCALE = 5.0  # cm/frame -> network units


def ffn(inp: int, hidden: int, out: int) -> nn.Sequential:
    """L(x) = Linear(ReLU(Linear(x))), equation (1)."""
    return nn.Sequential(nn.Linear(inp, hidden), nn.ReLU(), nn.Linear(hidden, out))


def tta_encoding(tta: torch.Tensor, d: int, basis: float) -> torch.Tensor:
    """Equation (3): sin/cos of tta / basis^(2i/d), (B, T) -> (B, T, d)."""
    i = torch.arange(0, d, 2, dtype=tta.dtype, device=tta.device)
    freq = torch.pow(torch.tensor(basis, dtype=tta.dtype, device=tta.device), -i / d)
    angles = tta[..., None] * freq
    enc = torch.stack([torch.sin(angles), torch.cos(angles)], dim=-1)  # interleaved: sin at even places, cos at odd
    return enc.reshape(*tta.shape, -1)[..., :d]


def gap_envelope(kind: torch.Tensor) -> torch.Tensor:
    """4u(1-u) for every frame, u its fraction of the way between the keys (kind 0) around it (B, T):
    0 at the keys, 1 halfway. Frames before the first or after the last key get 0. The keys around
    each frame come from a (B, T, T) comparison rather than a running max, which ONNX lacks."""
    T = kind.shape[1]
    idx = torch.arange(T, device=kind.device)
    key = (kind == 0)[:, None, :]  # (B, 1, T): frame s is a key
    before = idx[None, :] <= idx[:, None]  # (T, T): s <= t
    after = idx[None, :] >= idx[:, None]
    prev = torch.where(key & before, idx, -1).amax(dim=-1)
    nxt = torch.where(key & after, idx, T).amin(dim=-1)
    inside = (prev >= 0) & (nxt < T)
    u = (idx - prev).to(torch.float32) / (nxt - prev).clamp_min(1).to(torch.float32)
    return torch.where(inside, 4 * u * (1 - u), torch.zeros_like(u))


class Twtr(nn.Module):
    concurrency = 1  # torch parallelises each call itself

    def __init__(self, config: TwtrConfig):
        super().__init__()
        self.config = c = config
        if c.d_model % c.heads:
            raise ValueError(f"d_model {c.d_model} is not divisible by heads {c.heads}")
        self.enc_p, self.enc_v, self.enc_q = ffn(3, 8, c.embed_p), ffn(3, 8, c.embed_v), ffn(4, 16, c.embed_q)
        self.kind = nn.Embedding(3, c.d_model)
        nn.init.normal_(self.kind.weight, std=0.02)
        # As in Vaswani et al., the content embedding is scaled by sqrt(d_model) so that the
        # positional encoding (unit amplitude) does not drown the pose in the token.
        self.content_scale = math.sqrt(c.d_model)
        with warnings.catch_warnings():  # nested-tensor fast path notice for pre-norm layers
            warnings.simplefilter("ignore", UserWarning)
            self.transformer = nn.Transformer(
                d_model=c.d_model,
                nhead=c.heads,
                num_encoder_layers=c.encoder_layers,
                num_decoder_layers=c.decoder_layers,
                dim_feedforward=c.feedforward,
                dropout=c.dropout,
                batch_first=True,
                norm_first=c.pre_norm,
            )
        for module in self.transformer.modules():
            if isinstance(module, nn.MultiheadAttention):
                module.dropout = c.attention_dropout
        self.dec_p, self.dec_v, self.dec_q = ffn(c.embed_p, 8, 3), ffn(c.embed_v, 8, 3), ffn(c.embed_q, 16, 4)

    def _padding_masks(self, pad: torch.Tensor) -> dict:
        """The transformer's masks for padded frames ``pad (B, T)``, none when nothing is padded. The
        decoder gets them as attention masks, the same masking as key padding masks, whose check in
        torch imports sympy on its first call (0.4 s of a one-clip ``complete``)."""
        if not bool(pad.any()):
            return {}
        B, T = pad.shape
        blocked = pad[:, None, None, :].expand(B, self.config.heads, T, T).reshape(B * self.config.heads, T, T)
        return {"src_key_padding_mask": pad, "tgt_mask": blocked, "memory_mask": blocked}

    def embed(self, q: torch.Tensor, p: torch.Tensor, v: torch.Tensor, tta: torch.Tensor, kind: torch.Tensor) -> torch.Tensor:
        """The input tokens (B, T, d_model): encoded pose, time to arrival and frame kind."""
        c = self.config
        B, T = q.shape[:2]
        tokens = torch.cat([self.enc_p(p / POS_SCALE), self.enc_v(v / VEL_SCALE), self.enc_q(q).reshape(B, T, -1)], dim=-1)
        return tokens * self.content_scale + tta_encoding(tta, c.d_model, c.basis) + self.kind(kind)

    def decode(self, out: torch.Tensor, q: torch.Tensor, p: torch.Tensor, v: torch.Tensor, kind: torch.Tensor):
        """The transformer's output tokens -> q (normalised), p, v, as corrections to the input with ``residual``."""
        c = self.config
        B, T = q.shape[:2]
        ps, vs = p / POS_SCALE, v / VEL_SCALE
        dp, dv = out[..., : c.embed_p], out[..., c.embed_p : c.embed_p + c.embed_v]
        dq = out[..., c.embed_p + c.embed_v :].reshape(B, T, c.joints, c.embed_q)
        op, ov, oq = self.dec_p(dp), self.dec_v(dv), self.dec_q(dq)
        if c.residual:
            r = c.residual_scale
            scale = r * gap_envelope(kind)[..., None] if c.envelope else torch.full_like(ps[..., :1], r)  # (B, T, 1)
            op, ov, oq = scale * op + ps, r * ov + vs, scale[..., None] * oq + q
        oq = oq / oq.norm(dim=-1, keepdim=True).clamp_min(1e-8)
        return oq, op * POS_SCALE, ov * VEL_SCALE

    def forward(self, q: torch.Tensor, p: torch.Tensor, v: torch.Tensor, tta: torch.Tensor, kind: torch.Tensor):
        """q (B, T, J, 4) interpolated local quaternions, p/v (B, T, 3) root position/velocity (cm),
        tta (B, T), kind (B, T) long. Returns q (normalised), p, v of the same shapes."""
        tokens = self.embed(q, p, v, tta, kind)
        return self.decode(self.transformer(tokens, tokens, **self._padding_masks(kind == 2)), q, p, v, kind)

    def run(
        self,
        rot: np.ndarray,
        root: np.ndarray,
        vel: np.ndarray,
        tta: np.ndarray,
        kind: np.ndarray,
        want: np.ndarray | None = None,
    ) -> tuple[np.ndarray, ...]:
        """The :class:`tweenkit.model.config.Network` call: numpy in, numpy out (float64), no gradients
        (every frame answered, ``want`` or not)."""
        with torch.no_grad():
            out = self(*(torch.as_tensor(x, dtype=torch.float32) for x in (rot, root, vel, tta)), torch.as_tensor(kind))
        return tuple(x.double().numpy() for x in out)
