"""The studios-dev pack (``studios-dev.zip``): other studios' BVH clips, by source (issue #45).

The pack's README table gives each clip's source repository and kind (everyday, idle,
locomotion, sports, dance). Whole sources are held out: :data:`VALIDATION` is judged, never
trained or tuned on; the others may be mixed into training (:func:`load`), each clip at 30 fps
on LaFAN1 as the varied pack's takes are (:func:`tweenkit.tasks.varied.on_lafan1`), in the
group ``"studios"``. A clip no map fits (SlimeVR's armless rig) is left out.
"""

from __future__ import annotations

import re
import zipfile

from tweenkit.errors import FormatError, RetargetError
from tweenkit.formats.bvh import parse_bvh
from tweenkit.model.data import LafanSet

GROUP = "studios"
VALIDATION = ("facebookresearch/AnimatedDrawings", "perfume-dev/example-openFrameworks", "vrm-c/UniVRM", "kylemcdonald/ofxBvh")
_ROW = re.compile(r"^\| `clips/([^`]+)\.bvh` \| ([^|]+) \|(?:[^|]*\|){7} ([a-z]+) \|")


def catalogue(readme: str) -> dict[str, tuple[str, str]]:
    """Clip name -> (source repository, kind) from the pack's README table."""
    return {m[1]: (m[2].strip(), m[3]) for m in map(_ROW.match, readme.splitlines()) if m}


def training_clips(pack: zipfile.ZipFile) -> list[str]:
    """The clips of every source but the validation ones, sorted."""
    return sorted(n for n, (source, _) in catalogue(pack.read("README.md").decode()).items() if source not in VALIDATION)


def load(path: str) -> LafanSet:
    """The training sources' clips of the pack at ``path`` on LaFAN1, a piece per glitch-free stretch,
    all in the group ``"studios"``, with the LaFAN1 joints each rig has (``known``)."""
    from tweenkit.core.clip import Skeleton
    from tweenkit.tasks.lafan1_cache import lafan_set
    from tweenkit.tasks.varied import on_lafan1

    names, rots, roots, known = [], [], [], []
    try:
        pack = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as e:
        raise FormatError(f"not the studios-dev pack ({e})", path) from None
    with pack:
        for name in training_clips(pack):
            member = f"clips/{name}.bvh"
            try:
                pieces, joints = on_lafan1(parse_bvh(pack.read(member).decode("utf-8", errors="replace"), f"{path}:{member}"))
            except RetargetError:
                continue
            for k, (r, p) in enumerate(pieces):
                names.append(f"{GROUP}/{name}#{k}")
                rots.append(r)
                roots.append(p)
                known.append(joints)
    if not names:
        raise FormatError("holds no training clip a map fits", path)
    data = lafan_set(names, rots, roots, Skeleton.lafan1())
    data.groups, data.known = [GROUP] * len(names), known
    return data
