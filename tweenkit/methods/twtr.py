"""TWTR inference for any clip length and key layout on the LaFAN1 skeleton.

Every gap between two consecutive keys becomes one window: with sparse keys it spans the
key before and the key after the gap as well (as training's ``sparse`` layout), with a
run of contiguous keys before the gap it takes up to 10 of them as context (as the
``transition`` layout). All windows of a clip run as one padded batch (the first window padded
in front where that puts every gap in the same columns, :func:`aligned_gaps`). Keys are exact.
The network runs at the rate it was trained at (30 fps), whatever the output's: each gap
between keys is cut into round(seconds x 30) network frames (so the keys land on network
frames exactly), and what the network changed on its input curves is resampled onto the output
times (SLERP between network frames) and put on the curves there (:meth:`TwtrMethod._onto`). On a
30 fps output with keys on its frames the two grids are the same.

A calibrated checkpoint records ``correction_weights``: how much of the network's correction
to keep per gap, fitted on validation windows (:mod:`tweenkit.model.correction`). Then the doubt
gate of issue #45 (``docs/rules/gate.txt``): with keys every N the network answers each window
as given, mirrored and played backwards (:meth:`TwtrMethod._answers`) and keeps of their mean what
their agreement warrants (:func:`correction.agreement`); each joint keeps the share its gap's two
keys' motion allows (:func:`correction.stillness`), turned no further than its keys turn
(:func:`correction.bounded`); and the answer rides on curves that hold where the keys hold
(:meth:`TwtrMethod._on_curves`).
"""

from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tweenkit import cancel, stages
from tweenkit.core import heap, quat
from tweenkit.core.clip import Skeleton
from tweenkit.core.timeline import blocks, key_output_frames, segments
from tweenkit.methods.base import Keyframes, Method
from tweenkit.methods.baselines import Cubic, Slerp
from tweenkit.model import augment, correction
from tweenkit.model.checkpoint import load_network
from tweenkit.model.config import Network
from tweenkit.model.features import Window, interpolate, make_window, uncanonicalize

CONTEXT = 10
MAX_WINDOW = 100
CHUNK = 64  # windows assembled at once from a clip
NETWORK_FPS = 30.0  # the training data's rate
TRIM_FRAMES = 20_000  # a network pass this long gives its temporaries' heap pages back before the output is made


@dataclass
class TwtrMethod:
    model: Network
    info: dict = field(default_factory=dict)
    name: str = "twtr"
    needs_lafan1: bool = True
    floor: bool = True  # a generated foot never goes under the lowest a key puts it
    batch_size: int = 32  # windows per network call: at 32 a batch's activations stay in the caches
    # False: the network's one answer at the calibrated weight and nothing else (bench/twtr_gate_bound.py)
    gate: bool = True

    @classmethod
    def load(cls, checkpoint: str | Path | None = None, runtime: str = "onnx") -> TwtrMethod:
        """The checkpoint's network through ``runtime``: ONNX Runtime (its ``model.onnx``) or torch."""
        model, info = load_network(checkpoint, runtime)
        return cls(model, info)

    @property
    def calibrated(self) -> bool:
        """Whether the checkpoint says how much of the correction to keep per gap (:mod:`tweenkit.model.correction`)."""
        return bool(self.info.get("correction_weights"))

    @property
    def unmapped(self) -> Method:
        """The baseline a retargeted completion fills the joints LaFAN1 lacks with: the one TWTR's input is filled with."""
        return Cubic() if self.model.config.interpolation == "cubic" else Slerp()

    @property
    def curves(self) -> Method:
        """The curves the network's input is filled with, as it was trained on (cubic: Bessel's tangents unbounded)."""
        return Cubic(bounded=False) if self.model.config.interpolation == "cubic" else Slerp()

    def predict(
        self, rot: np.ndarray, root: np.ndarray, known: np.ndarray, valid: np.ndarray, wanted: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Windows (B, T, J, 4), (B, T, 3) with key/valid masks -> completed rotations and roots, keys
        exact. ``wanted`` (B, T): the unknown frames whose answers the caller keeps (None: all); the
        others keep the input's filling (the curves the network starts from)."""
        q, p = self._solve(rot, root, known, valid, wanted)
        k = known & valid
        return np.where(k[..., None, None], rot, q), np.where(k[..., None], root, p)

    def _solve(
        self, rot: np.ndarray, root: np.ndarray, known: np.ndarray, valid: np.ndarray, wanted: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The network's answer for the wanted frames of each window, through the doubt gate (the
        module's docstring), in batches, as many at once as the network runs concurrently (ONNX
        Runtime and numpy let go of the interpreter while they work)."""
        batches = [slice(s, s + self.batch_size) for s in range(0, len(rot), self.batch_size)]

        def solve(sl: slice) -> tuple[np.ndarray, np.ndarray]:
            keys = known[sl] & valid[sl]
            want = ~keys & valid[sl] if wanted is None else wanted[sl] & ~keys & valid[sl]
            (in_q, in_p, w), answers = self._answers(rot[sl], root[sl], known[sl], valid[sl], want)
            at = np.nonzero(want)  # the frames whose answer is kept (predict puts the keys back)
            weight = correction.weights_for(self.info["correction_weights"], keys) if self.calibrated else np.ones(keys.shape)
            if not self.gate:
                q, p = answers[0]
                q[at], p[at] = correction.blend(in_q[at], in_p[at], q[at], p[at], weight[at])
                return np.where(want[..., None, None], q, in_q), np.where(want[..., None], p, in_p)
            q, p, share, share_root = correction.agreement(in_q, in_p, answers, want)
            q = quat.slerp(in_q, q, np.broadcast_to(share[:, None], in_q.shape[:-1]))
            p = in_p + share_root[:, None, None] * (p - in_p)
            turn, shift = correction.gap_motion(w.rot, w.root, keys)
            moving, travelling = correction.stillness(turn, shift)
            w_rot, w_root = weight[at][:, None] * moving[at], weight[at] * travelling[at]
            q[at], p[at] = correction.blend(in_q[at], in_p[at], q[at], p[at], w_rot, w_root)
            q[at], p[at] = correction.bounded(in_q[at], in_p[at], q[at], p[at], turn[at], shift[at])
            rest = np.nonzero(~want & ~keys)  # elsewhere the input's filling, whichever runtime answered
            q[rest], p[rest] = in_q[rest], in_p[rest]
            return self._on_curves(q, p, in_q, in_p, w, keys, moving, travelling)

        workers = min(self.model.concurrency, len(batches))
        if workers > 1:
            with ThreadPoolExecutor(workers) as pool:
                parts = list(pool.map(solve, batches))
        else:
            parts = [solve(sl) for sl in batches]
        return np.concatenate([q for q, _ in parts]), np.concatenate([p for _, p in parts])

    def _answers(
        self, rot: np.ndarray, root: np.ndarray, known: np.ndarray, valid: np.ndarray, want: np.ndarray
    ) -> tuple[tuple[np.ndarray, np.ndarray, Window], list[tuple[np.ndarray, np.ndarray]]]:
        """The windows' input filling (rotations, root, and the canonical :class:`Window`) and the
        network's answers for them, all in the windows' own frame. Where a window's layout reads the
        same played backwards and mirrored (:func:`correction.reversible`: keys every N), four: as
        given, mirrored, played backwards, and both, each brought back; in-betweening is the same
        task under these symmetries, so where the answers part the network is guessing. After a
        context of keys (the paper's layout, which it was trained and judged on) it runs once."""
        sk, tpose = _lafan1()
        back = (slice(None), slice(None, None, -1))

        def run(r: np.ndarray, o: np.ndarray, k: np.ndarray, v: np.ndarray, wt: np.ndarray):
            w = make_window(r, o, k, v, self.model.config.interpolation)
            q, p, _ = self.model.run(w.rot, w.root, w.vel, w.tta, w.kind, wt)
            return w, uncanonicalize(q.astype(np.float64), p.astype(np.float64), w.yaw, w.origin, w.sign)

        w, given = run(rot, root, known, valid, want)
        answers = [given]
        both_ways = correction.reversible(known & valid, want)
        if self.gate and both_ways.any():  # the other windows count their one answer four times: its own mean, no spread
            m_rot, m_root = augment.mirror(rot, root, sk, tpose)
            _, (mq, mp) = run(m_rot, m_root, known, valid, want)
            _, (rq, rp) = run(rot[back], root[back], known[back], valid[back], want[back])
            _, (mrq, mrp) = run(m_rot[back], m_root[back], known[back], valid[back], want[back])
            others = (augment.mirror(mq, mp, sk, tpose), (rq[back], rp[back]), augment.mirror(mrq[back], mrp[back], sk, tpose))
            for q, p in others:
                answers.append(
                    (np.where(both_ways[:, None, None, None], q, given[0]), np.where(both_ways[:, None, None], p, given[1]))
                )
        in_q, in_p = uncanonicalize(w.rot.copy(), w.root.copy(), w.yaw, w.origin, w.sign)
        return (in_q, in_p, w), answers

    def _on_curves(
        self,
        q: np.ndarray,
        p: np.ndarray,
        in_q: np.ndarray,
        in_p: np.ndarray,
        w: Window,
        keys: np.ndarray,
        moving: np.ndarray,
        travelling: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """What the network changed on its input curves (``in_q``, ``in_p``: cubic curves with Bessel's
        tangents, as it was trained on) put on curves that hold still where the keys do: the cubic
        baseline's bounded curves (:mod:`tweenkit.core.hermite`) where a joint's keys hold, its input
        curves where they move (the ``moving`` and ``travelling`` shares of :func:`correction.stillness`),
        a blend between; the correction does not carry over from one curve to a much different one."""
        if self.model.config.interpolation != "cubic":
            return q, p
        held_q, held_p = interpolate(w.canon_rot, w.canon_root, keys, "cubic")
        held_q, held_p = uncanonicalize(held_q, held_p, w.yaw, w.origin, w.sign)
        base_q, base_p = correction.riding_curves(held_q, held_p, in_q, in_p, moving, travelling[..., None])
        return quat.mul(quat.mul(q, quat.conj(in_q)), base_q), p - in_p + base_p

    def fill_batch(
        self, rot: np.ndarray, pos: np.ndarray, known_idx: np.ndarray, trans_idx: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Benchmark windows: frames ``trans_idx`` from keys ``known_idx`` (context, then the target)."""
        end = int(trans_idx.max()) + 2  # up to and including the target frame
        known = np.zeros((len(rot), end), dtype=bool)
        known[:, known_idx[known_idx < end]] = True
        q, p = self.predict(rot[:, :end], pos[:, :end, 0], known, np.ones_like(known))
        out_pos = pos[:, trans_idx].copy()
        out_pos[:, :, 0] = p[:, trans_idx]
        return q[:, trans_idx], out_pos

    def fill(self, keys: Keyframes, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frames at ``times``, float32 (the network's own precision, half the memory of a long
        clip); the pipeline puts the user's keys back bit for bit."""
        if len(keys.times) < 2:
            return Slerp().fill(keys, times)
        grid = network_times(keys.times)
        rot, pos = self._fill_on(keys, grid)
        if len(grid) >= TRIM_FRAMES:  # bench/memory.py's 100,000-frame clip peaked 12-34 MiB lower
            heap.trim()
        if len(grid) == len(times) and np.allclose(grid, times, atol=1e-6):
            return rot, pos
        return self._onto(keys, grid, rot, pos, times)

    def _base(self, keys: Keyframes, times: np.ndarray, dtype) -> tuple[np.ndarray, np.ndarray]:
        """The curves the network's answer rides on at ``times`` (:meth:`_on_curves`), by the stillness
        share of each joint's two keys around each time (their turn: not the velocity a run of context
        keys implies, which only the network's own frames weigh)."""
        held_q, held_p = self.unmapped.fill(keys, times, dtype)
        if self.model.config.interpolation != "cubic":
            return held_q, held_p
        in_q, in_p = self.curves.fill(keys, times, dtype)
        i, _ = segments(keys.times, times)
        n = np.minimum(i + 1, len(keys.times) - 1)
        turn = np.degrees(quat.angle(keys.rotations[i], keys.rotations[n]))
        moving, travelling = correction.stillness(turn, np.linalg.norm(keys.positions[n, 0] - keys.positions[i, 0], axis=-1))
        base_q, base_p = correction.riding_curves(held_q, held_p, in_q, in_p, moving, travelling[:, None, None])
        return base_q.astype(dtype), base_p.astype(dtype)

    def _onto(
        self, keys: Keyframes, grid: np.ndarray, rot: np.ndarray, pos: np.ndarray, times: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The network's frames at ``grid`` carried onto the output's ``times``: what it changed on the
        curves it starts from (each joint's turn from the curve to its answer, the root's shift) is
        interpolated between network frames and put on the curves at ``times``. So at a network frame
        the output is the network's, and between keys a network frame apart (every 4 frames at 120 fps,
        every 2 at 60) it is the curves themselves, not a straight line between keys."""
        plain = replace(keys, mask=None, position_mask=None)  # the keys the network was given
        frames = np.arange(len(grid)) / NETWORK_FPS  # the network's own clock: a gap's frames are equal steps
        given = replace(plain, times=key_output_frames(keys.times, grid) / NETWORK_FPS)  # so its curves are these
        for b in blocks(len(grid)):  # the correction on the network's frames, in place
            c_rot, c_pos = self._base(given, frames[b], rot.dtype)
            rot[b] = quat.mul(rot[b], quat.conj(c_rot))
            pos[b] -= c_pos
        i, a = segments(grid, times)  # holds the first and last key outside the key range
        j = np.minimum(i + 1, len(grid) - 1)
        out_rot, out_pos = np.empty((len(times), *rot.shape[1:]), rot.dtype), np.empty((len(times), *pos.shape[1:]), pos.dtype)
        for b in blocks(len(times)):  # from the network's rate to the file's, a block at a time
            c_rot, c_pos = self._base(plain, times[b], rot.dtype)
            w = np.broadcast_to(a[b, None], (len(a[b]), rot.shape[1]))
            out_rot[b] = quat.mul(quat.slerp(rot[i[b]], rot[j[b]], w), c_rot)
            out_pos[b] = c_pos + pos[i[b]] + a[b, None, None] * (pos[j[b]] - pos[i[b]])
        return out_rot, out_pos

    def _fill_on(self, keys: Keyframes, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The network's frames at ``times``, a grid at its own rate with the keys on it."""
        kf = key_output_frames(keys.times, times)
        T, J = len(times), keys.rotations.shape[1]
        rot, pos = Slerp().fill(keys, times, np.float32)  # the starting point for every gap (float32, as the network works)
        known = np.zeros(T, dtype=bool)
        known[kf] = True
        rot[kf], pos[kf] = keys.rotations, keys.positions
        all_spans = gap_windows(kf)
        for c in range(0, len(all_spans), CHUNK):  # a chunk of windows at a time: a long clip's stay small
            cancel.check()
            stages.reached("twtr windows", c, len(all_spans))
            spans = all_spans[c : c + CHUNK]
            lead = aligned_gaps(spans)
            L = max(sh + e - s + 1 for sh, (s, _, _, e) in zip(lead, spans))
            w_rot = np.empty((len(spans), L, J, 4))
            w_root = np.empty((len(spans), L, 3))
            w_known = np.zeros((len(spans), L), dtype=bool)
            w_valid = np.zeros((len(spans), L), dtype=bool)
            w_wanted = np.zeros((len(spans), L), dtype=bool)  # the window's own gap (the others' are theirs)
            for i, (sh, (s, a, b, e)) in enumerate(zip(lead, spans)):
                n = sh + e - s + 1
                w_rot[i, :sh], w_root[i, :sh] = rot[s], pos[s, 0]
                w_rot[i, sh:n], w_root[i, sh:n] = rot[s : e + 1], pos[s : e + 1, 0]
                w_rot[i, n:], w_root[i, n:] = rot[e], pos[e, 0]
                w_known[i, sh:n], w_valid[i, sh:n] = known[s : e + 1], True
                w_wanted[i, sh + a + 1 - s : sh + b - s] = True
            q, p = self.predict(w_rot, w_root, w_known, w_valid, w_wanted)
            for i, (sh, (s, a, b, _)) in enumerate(zip(lead, spans)):
                rot[a + 1 : b] = q[i, sh + a + 1 - s : sh + b - s]
                pos[a + 1 : b, 0] = p[i, sh + a + 1 - s : sh + b - s]
        stages.reached("twtr windows", len(all_spans), len(all_spans))
        return rot, pos


@functools.cache
def _lafan1() -> tuple[Skeleton, np.ndarray]:
    """The LaFAN1 skeleton and its canonical T-pose global rotations (what mirroring needs)."""
    return Skeleton.lafan1(), augment.lafan1_tpose()


def network_times(key_times: np.ndarray, fps: float = NETWORK_FPS) -> np.ndarray:
    """Times of the network's frames: each gap between keys cut into round(seconds x fps) equal steps (at
    least 1), halves rounded up, so that equal gaps get equal steps whatever their times' last bits."""
    steps = np.maximum(1, np.floor(np.diff(key_times) * fps + 0.5 + 1e-6).astype(np.int64))
    seg = np.repeat(np.arange(len(steps)), steps)
    local = np.arange(len(seg)) - np.repeat(np.r_[0, np.cumsum(steps)[:-1]], steps)
    t = key_times[seg] + (key_times[seg + 1] - key_times[seg]) * local / steps[seg]
    return np.r_[t, key_times[-1]]


def aligned_gaps(spans: list[tuple[int, int, int, int]]) -> list[int]:
    """Padding frames to put before each window of ``spans`` (:func:`gap_windows`) so that every
    window's gap starts at the same column: the exported network's last layer runs on the columns
    some window of the batch wants (a clip's first window, with no gap before its own, would
    otherwise double them). None (zeros) where that would make the batch's windows longer."""
    lead = [a - s for s, a, _, _ in spans]
    shift = [max(lead) - x for x in lead]
    if max(sh + e - s for sh, (s, _, _, e) in zip(shift, spans)) > max(e - s for s, _, _, e in spans):
        return [0] * len(spans)
    return shift


def gap_windows(key_frames: np.ndarray) -> list[tuple[int, int, int, int]]:
    """(start, a, b, end) per gap (a, b) between consecutive keys: the window each gap is solved in."""
    k = np.asarray(key_frames)
    out = []
    for i in range(len(k) - 1):
        a, b = int(k[i]), int(k[i + 1])
        if b - a < 2:
            continue
        if i > 0 and a - k[i - 1] > 1 and b - k[i - 1] <= MAX_WINDOW:
            s = int(k[i - 1])
        else:
            s = a
            j = i
            while j > 0 and k[j - 1] == k[j] - 1 and a - k[j - 1] < CONTEXT:
                j -= 1
                s = int(k[j])
        e = b
        if i + 2 < len(k) and k[i + 2] - b > 1 and k[i + 2] - s <= MAX_WINDOW:
            e = int(k[i + 2])
        out.append((s, a, b, e))
    return out
