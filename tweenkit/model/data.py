"""Clips on the LaFAN1 skeleton, and the training windows sampled from them (section 3.3, extended).

Each batch has one layout, so no batch needs padding:

* ``transition`` (the paper's): 10 context keys, n unknown frames, 1 target key, n drawn
  from [5, 44] with weight proportional to 1/n;
* ``sparse``: keys every k frames (k uniform in [5, 30]) over 2 or 3 gaps, as ``--every``
  produces;
* ``long``: as ``transition`` with n uniform in [45, 88], for gaps longer than the paper's.

The windows' sources may be drawn in shares (training's ``[sources]``): one table for every
layout, or one per layout (:func:`layout_shares`), so that, say, the varied motion fills the
sparse batches while the paper's transitions stay on the main data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.core.clip import Skeleton
from tweenkit.model import augment
from tweenkit.model.features import Window, make_window

N_CONTEXT = 10
LONG_GAP = 45  # the shortest gap of the ``long`` layout; ``transition`` draws shorter ones


@dataclass
class LafanSet:
    """Clips on the LaFAN1 skeleton: lists of (T_i, 22, 4) rotations and (T_i, 22, 3) positions;
    ``groups`` the source or category of each clip (None: one group), ``known`` the LaFAN1 joints
    each clip's rig has ((22,) bool; None: all), the others masked out of training's truth and losses."""

    names: list[str]
    rotations: list[np.ndarray]
    positions: list[np.ndarray]
    skeleton: Skeleton
    groups: list[str] | None = None
    known: list[np.ndarray] | None = None

    def __add__(self, other: LafanSet) -> LafanSet:
        def groups(s: LafanSet, default: str) -> list[str]:
            return s.groups or [default] * len(s.names)

        def known(s: LafanSet) -> list[np.ndarray]:
            return s.known or [np.ones(s.skeleton.num_joints, dtype=bool)] * len(s.names)

        return LafanSet(
            self.names + other.names,
            self.rotations + other.rotations,
            self.positions + other.positions,
            self.skeleton,
            groups(self, "main") + groups(other, "other"),
            known(self) + known(other),
        )


@dataclass
class Batch:
    window: Window
    gt_rot: np.ndarray  # (B, T, J, 4) canonical frame
    gt_root: np.ndarray  # (B, T, 3)
    gt_vel: np.ndarray  # (B, T, 3)
    known: np.ndarray  # (B, T)
    joints: np.ndarray | None = None  # (B, J) bool: the joints each window's rig has (None: all)


@dataclass
class LayoutMix:
    transition: float = 0.5
    sparse: float = 0.35
    long: float = 0.15


LAYOUTS = ("transition", "sparse", "long")
Shares = dict[str, float]


def layout_shares(shares: Shares | dict[str, Shares] | None) -> dict[str, Shares | None]:
    """The source shares of each layout in :data:`LAYOUTS`: ``shares`` is one table (group -> share)
    for them all, or a table per layout, where every layout needs its own."""
    if not shares:
        return dict.fromkeys(LAYOUTS)
    tables = [k for k, v in shares.items() if isinstance(v, dict)]
    if not tables:
        return dict.fromkeys(LAYOUTS, shares)
    if sorted(shares) != sorted(LAYOUTS) or len(tables) != len(shares):
        raise ValueError(f"per-layout source shares need one table for each of {', '.join(LAYOUTS)}, and only those")
    return {k: shares[k] for k in LAYOUTS}


def layout_kind(known: np.ndarray) -> str:
    """Which of :data:`LAYOUTS` a window's key mask (T,) is."""
    if known[:N_CONTEXT].all() and known.sum() == N_CONTEXT + 1:
        return "long" if len(known) - N_CONTEXT - 1 >= LONG_GAP else "transition"
    return "sparse"


def check_shares(shares: Shares, groups: set[str]) -> None:
    """Raise ValueError unless ``shares`` names exactly ``groups`` and its shares add up to something."""
    differ = sorted(set(shares) ^ groups)
    if differ:
        raise ValueError(f"the source shares and the data's groups differ: {', '.join(differ)}")
    if sum(shares.values()) <= 0:
        raise ValueError("the source shares add up to nothing")


def group_shares(data: LafanSet, shares: Shares | None) -> tuple[np.ndarray, np.ndarray] | None:
    """Each clip's group (clips,) and each group's share (groups,), from ``shares`` (group -> share of
    the sampled windows); None without shares, where every window counts once."""
    if not shares or not data.groups:
        return None
    check_shares(shares, set(data.groups))
    names = sorted(shares)
    index = {g: k for k, g in enumerate(names)}
    return np.array([index[g] for g in data.groups]), np.array([float(shares[g]) for g in names])


def transition_layout(n: int) -> tuple[int, np.ndarray]:
    """The paper's window: N_CONTEXT keys, ``n`` unknown frames, one target key (length, key mask)."""
    known = np.zeros(N_CONTEXT + n + 1, dtype=bool)
    known[:N_CONTEXT] = known[-1] = True
    return len(known), known


def sparse_layout(k: int, gaps: int) -> tuple[int, np.ndarray]:
    """Keys every ``k`` frames over ``gaps`` gaps, as ``--every`` gives (length, key mask)."""
    known = np.zeros(gaps * k + 1, dtype=bool)
    known[::k] = True
    return len(known), known


class WindowSampler:
    """Batches of windows from ``data``; with ``aug`` (and the skeleton's canonical ``tpose (J, 4)``
    global rotations, for mirroring) each batch may be retimed (its speed
    warped), spliced, mirrored, given another posture, reversed and its root path scaled.
    ``shares`` (group -> share, or a table per layout: :func:`layout_shares`) draws each of
    ``data.groups`` in that share of the windows."""

    def __init__(
        self,
        data: LafanSet,
        seed: int = 0,
        mix: LayoutMix | None = None,
        interpolation: str = "slerp",
        aug: augment.Augment | None = None,
        tpose: np.ndarray | None = None,
        shares: Shares | dict[str, Shares] | None = None,
    ):
        self.skeleton = data.skeleton
        self.aug = aug
        self.tpose = tpose
        self.rot = np.concatenate(data.rotations)
        self.root = np.concatenate([p[:, 0] for p in data.positions])
        self.lengths = np.array([len(r) for r in data.rotations])
        self.starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]])
        self.known = np.stack(data.known) if data.known else None  # (clips, J)
        self.groups = {kind: group_shares(data, table) for kind, table in layout_shares(shares).items()}
        self.rng = np.random.default_rng(seed)
        self.mix = mix or LayoutMix()
        self.interpolation = interpolation
        n = np.arange(5, LONG_GAP)
        self.n_weights = (1.0 / n) / np.sum(1.0 / n)

    def layout(self) -> tuple[int, np.ndarray]:
        """A window length and its key mask (T,)."""
        kind = self.rng.choice(3, p=[self.mix.transition, self.mix.sparse, self.mix.long])
        if kind == 1:
            return sparse_layout(int(self.rng.integers(5, 31)), int(self.rng.integers(2, 4)))
        n = int(self.rng.choice(np.arange(5, LONG_GAP), p=self.n_weights)) if kind == 0 else int(self.rng.integers(LONG_GAP, 89))
        return transition_layout(n)

    def _offsets(self, T: int) -> np.ndarray:
        """Source-frame offsets (T,) of a window's frames: a retimed batch's at its speed, warped or not."""
        aug = self.aug
        if not (aug and self.rng.random() < aug.retime):
            return np.arange(T, dtype=float)
        speed = float(self.rng.uniform(*aug.speeds))
        if aug.warp and self.rng.random() < aug.warp:
            amplitude, cycles, phase = (
                self.rng.uniform(*aug.warp_range),
                self.rng.uniform(0.5, 2.0),
                self.rng.uniform(0, 2 * np.pi),
            )
            return augment.warped_offsets(T, speed, amplitude, cycles, phase)
        return np.arange(T) * speed

    def _starts(self, batch: int, counts: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
        """``batch`` window starts in the concatenated clips, each clip by how many windows it holds
        (``counts``) and its group's share in layout ``kind``; and the clips they are in."""
        p = counts.astype(float)
        if self.groups[kind] is not None:  # each group in its share of the windows this layout can take, whatever its size
            group, share = self.groups[kind]
            windows = np.bincount(group, weights=counts, minlength=len(share))
            p = np.where(windows[group] > 0, counts * share[group] / np.maximum(windows[group], 1), 0.0)
        clip = self.rng.choice(len(counts), size=batch, p=p / p.sum())
        return self.starts[clip] + (self.rng.random(batch) * counts[clip]).astype(np.int64), clip

    def _frames(self, start: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotations and roots of the windows from ``start (B,)`` at ``offsets (T,)``."""
        if np.array_equal(offsets, np.arange(len(offsets))):
            idx = start[:, None] + np.arange(len(offsets))[None]
            return self.rot[idx], self.root[idx]
        return augment.retime(self.rot, self.root, start, offsets)

    def sample(self, batch: int, layout: tuple[int, np.ndarray] | None = None) -> Batch:
        """``batch`` windows of one layout: ``layout`` (length, key mask) or one drawn from the mix."""
        T, known_1 = layout or self.layout()
        aug = self.aug
        offsets = self._offsets(T)
        span = int(np.ceil(offsets[-1])) + 1
        counts = np.maximum(self.lengths - span + 1, 0)
        if counts.sum() == 0:
            T, known_1 = transition_layout(5)
            offsets = np.arange(T, dtype=float)
            counts = np.maximum(self.lengths - T + 1, 0)
        kind = layout_kind(known_1)
        starts, clips = self._starts(batch, counts, kind)
        rot, root = self._frames(starts, offsets)
        if aug and aug.splice:
            which = self.rng.random(batch) < aug.splice
            donor, _ = self._frames(self._starts(batch, counts, kind)[0], offsets)
            rot = augment.splice(rot, donor, augment.upper_body(self.skeleton), which)
        if aug and self.tpose is not None and self.rng.random() < aug.mirror:
            rot, root = augment.mirror(rot, root, self.skeleton, self.tpose)
        if aug and aug.posture and self.tpose is not None and self.rng.random() < aug.posture:
            crouch = self.rng.uniform(*aug.crouch, batch)
            jitter = self.rng.normal(0.0, aug.jitter, (batch, len(self.skeleton.names), 3))
            rot, root = augment.posture(rot, root, self.skeleton, self.tpose, crouch, jitter)
        if aug and aug.reverse and self.rng.random() < aug.reverse:
            rot, root = augment.reverse(rot, root)
        if aug and self.rng.random() < aug.scale_root:
            root = augment.scale_root(root, self.rng.uniform(*aug.scales, batch))
        known = np.broadcast_to(known_1, (batch, T)).copy()
        valid = np.ones((batch, T), dtype=bool)
        window = make_window(rot, root, known, valid, self.interpolation)
        gt_vel = np.diff(window.canon_root, axis=1, prepend=window.canon_root[:, :1])
        joints = self.known[clips] if self.known is not None else None
        return Batch(window, window.canon_rot, window.canon_root, gt_vel, known, joints)
