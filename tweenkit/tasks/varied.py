"""The varied-motion pack (``varied-motion.zip``) as training data on LaFAN1 (issue #23).

Five categories on three rigs: ReActIdle standing idles (BVH, 24 fps, no hands or toes), CMU salsa,
martial arts and Indian dance (the acRNN BVH conversions) and DeepMimic reference motions (JSON,
:mod:`tweenkit.tasks.deepmimic`). Each take is resampled to 30 fps (SLERP through its frames, as
``complete --fps 30`` does), retargeted onto LaFAN1 (a shipped map, or the shape-found one), cut
where a frame jumps (a capture glitch), and carries the LaFAN1 joints its rig lacks: training masks
them out of the truth and the losses (:class:`tweenkit.model.data.LafanSet`'s ``known``).

Rates. The acRNN CMU headers say 120 fps, but the motion is at 60: salsa footwork alternates the
feet at 2.1 Hz at 120 fps, a step every 0.24 s (faster than any salsa beat), and at 1.05 Hz at 60,
a step every 0.48 s (steps on six of eight beats at about 170 bpm). :data:`HEADER_RATES` corrects it.

Validation holds out whole takes: every fourth take of each category, in sorted order (:func:`split`).
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import PurePosixPath

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Clip
from tweenkit.errors import FormatError
from tweenkit.formats.bvh import parse_bvh
from tweenkit.model.data import LafanSet
from tweenkit.tasks import deepmimic

ROOT = "varied-motion/"
CATEGORIES = {  # category -> folders of the pack
    "idle": ("reactidle/acted", "reactidle/genuine"),
    "salsa": ("cmu_acrnn/salsa",),
    "martial": ("cmu_acrnn/martial",),
    "indian": ("cmu_acrnn/indian",),
    "deepmimic": ("deepmimic/motions",),
}
CHARACTER = ROOT + "deepmimic/characters/humanoid3d.txt"
HEADER_RATES = {"cmu_acrnn/": 60.0}  # folder -> the rate its headers get wrong
RATE = 30.0
VAL_EVERY = 4
JUMP_M_PER_S = 25.0  # a joint faster than this from one frame to the next is a glitch, not motion
MIN_FRAMES = 16  # shorter pieces (between glitches) are dropped: the shortest training window is 16 frames


@dataclass(frozen=True)
class Take:
    name: str  # category/file stem, e.g. "idle/010_genuine"
    category: str
    member: str  # its path in the zip


def takes(pack: zipfile.ZipFile) -> list[Take]:
    """Every take of the pack, by category, sorted."""
    found = []
    for category, folders in CATEGORIES.items():
        for folder in folders:
            prefix = ROOT + folder + "/"
            for member in sorted(m for m in pack.namelist() if m.startswith(prefix) and m.endswith((".bvh", ".txt"))):
                found.append(Take(f"{category}/{PurePosixPath(member).stem}", category, member))
    return found


def split(found: list[Take]) -> dict[str, list[Take]]:
    """Training and validation takes: every VAL_EVERY-th take of each category (from the second) is held out."""
    out: dict[str, list[Take]] = {"train": [], "val": []}
    for category in CATEGORIES:
        mine = [t for t in found if t.category == category]
        for k, take in enumerate(mine):
            out["val" if k % VAL_EVERY == 1 else "train"].append(take)
    return out


def read_take(pack: zipfile.ZipFile, take: Take) -> Clip:
    """A take at its true rate (DeepMimic: its own sample times), on its own rig."""
    text = pack.read(take.member).decode("utf-8", errors="replace")
    where = f"{pack.filename}:{take.member}"
    if take.category == "deepmimic":
        skeleton, kinds = deepmimic.character(pack.read(CHARACTER).decode(), CHARACTER)
        return deepmimic.motion(text, skeleton, kinds, where)
    clip = parse_bvh(text, where)
    rate = next((r for folder, r in HEADER_RATES.items() if take.member.startswith(ROOT + folder)), None)
    return clip.replace(fps=rate, times=None) if rate else clip


def resampled(clip: Clip, rate: float) -> Clip:
    """``clip`` at ``rate`` over its time span: SLERP through its frames (``complete --fps``'s way)."""
    from tweenkit.methods import Keyframes
    from tweenkit.methods.baselines import Slerp

    t = clip.frame_times
    times = t[0] + np.arange(int(round((t[-1] - t[0]) * rate)) + 1) / rate
    keys = Keyframes(clip.skeleton, t, quat.make_continuous(clip.rotations), clip.positions, None, None)
    rot, pos = Slerp().fill(keys, times)
    meta = clip.meta.replace(bvh=None, keyed=False, key_mask=None)  # per-frame file layout of the old frames: gone
    return clip.replace(rotations=rot, positions=pos, fps=rate, times=None, meta=meta)


def on_lafan1(clip: Clip) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """The clip at 30 fps on LaFAN1, cut at glitches: pieces of (rotations (T, 22, 4), root (T, 3)),
    and which LaFAN1 joints the rig has (22,) bool."""
    from tweenkit.retarget import retargeter_for

    at_rate = resampled(clip, RATE)
    rt = retargeter_for(at_rate)
    lafan = rt.to_lafan1(at_rate)
    known = np.array([n not in rt.missing for n in lafan.skeleton.names])
    _, pos = lafan.global_transforms()
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1) * RATE / 100  # m/s, the fastest joint
    cuts = np.nonzero(speed > JUMP_M_PER_S)[0]
    pieces, start = [], 0
    for cut in list(cuts) + [lafan.num_frames - 1]:
        stop = cut + 1 if cut == lafan.num_frames - 1 else cut - 1  # leave out the frames either side of a jump
        if stop - start >= MIN_FRAMES:
            pieces.append((lafan.rotations[start:stop].astype(np.float32), lafan.positions[start:stop, 0].astype(np.float32)))
        start = cut + 2
    return pieces, known


def load(path: str, part: str) -> LafanSet:
    """The ``part`` ("train" or "val") of the pack at ``path`` on LaFAN1, a piece per clip, each with
    its category (``groups``) and known joints (``known``)."""
    from tweenkit.core.clip import Skeleton
    from tweenkit.tasks.lafan1_cache import lafan_set

    names, rots, roots, groups, known = [], [], [], [], []
    try:
        pack = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as e:
        raise FormatError(f"not the varied-motion pack ({e})", path) from None
    with pack:
        for take in split(takes(pack))[part]:
            pieces, joints = on_lafan1(read_take(pack, take))
            for k, (r, p) in enumerate(pieces):
                names.append(f"{take.name}#{k}")
                rots.append(r)
                roots.append(p)
                groups.append(take.category)
                known.append(joints)
    data = lafan_set(names, rots, roots, Skeleton.lafan1())
    data.groups, data.known = groups, known
    return data
