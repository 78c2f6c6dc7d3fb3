"""Retarget maps: one TOML file per source skeleton family.

The shipped maps are the package data ``tweenkit.retarget_maps`` (the repository's
``retarget_maps/``); ``$TWEENKIT_MAPS`` names folders of your own (separated by the path
separator, ``:`` on POSIX), searched first: a map of yours with a shipped map's name replaces it.

A map names the family, lists the joints that recognise it (``require``), gives the
LaFAN1 joint -> source joint correspondence (``[joints]``; a LaFAN1 joint left out takes
its share of its chain's rotation), the source's up axis (``up = "Y"`` or ``"Z"``) and
units (``units = "auto"`` decides centimetres or metres from the leg length, or a number:
source units to centimetres). Joint names match case-insensitively after a namespace
prefix such as ``mixamorig:`` or ``mixamorig7:`` is stripped.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tweenkit.core.clip import Clip, Skeleton
from tweenkit.errors import RetargetError, UsageError

LAFAN1_JOINTS = Skeleton.lafan1().names


def maps_dirs() -> list[Path]:
    """Where maps are looked for: the folders of ``$TWEENKIT_MAPS``, then the shipped maps."""
    from importlib.resources import files

    user = [Path(p) for p in os.environ.get("TWEENKIT_MAPS", "").split(os.pathsep) if p]
    return user + [Path(str(files("tweenkit.retarget_maps")))]


def map_files() -> list[Path]:
    """Every map file in :func:`maps_dirs`, in search order."""
    return [p for d in maps_dirs() for p in sorted(d.glob("*.toml"))]


def _toml_str(value: str) -> str:
    return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'


def plain_name(name: str) -> str:
    """Joint name without namespace prefix, lower case: ``mixamorig7:LeftArm`` -> ``leftarm``."""
    return name.rsplit(":", 1)[-1].rsplit("|", 1)[-1].strip().lower()


@dataclass
class RetargetMap:
    name: str
    description: str
    require: list[str]
    joints: dict[str, str]  # LaFAN1 name -> source name
    up: str = "Y"
    units: str | float = "auto"
    path: Path | None = None
    found: str = "given"  # how it was chosen: "given" (--map), "by name" (detected from joint names), "by shape"

    def to_toml(self, comment: str = "") -> str:
        """The map as a retarget-map TOML file (what ``retarget --suggest-map`` writes)."""
        lines = [f"# {line}" for line in comment.splitlines()] + [
            f"name = {_toml_str(self.name)}",
            f"description = {_toml_str(self.description)}",
            f"up = {_toml_str(self.up)}",
            f"units = {_toml_str(self.units) if isinstance(self.units, str) else self.units}",
            "require = [" + ", ".join(map(_toml_str, self.require)) + "]",
            "",
            "[joints]",
        ]
        lines += [f"{t} = {_toml_str(s)}" for t, s in self.joints.items()]
        return "\n".join(lines) + "\n"

    @classmethod
    def load(cls, path: str | Path) -> RetargetMap:
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise RetargetError("no such retarget map", path) from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise RetargetError(f"not a valid TOML retarget map ({e})", path) from None
        joints = data.get("joints", {})
        unknown = [k for k in joints if k not in LAFAN1_JOINTS]
        if unknown:
            raise RetargetError(f"[joints] names {unknown[0]!r}, which is not a LaFAN1 joint", path)
        if "Hips" not in joints:
            raise RetargetError("[joints] must map Hips", path)
        up = str(data.get("up", "Y")).upper()
        if up not in ("Y", "Z"):
            raise RetargetError(f"up must be 'Y' or 'Z', not {up!r}", path)
        return cls(
            data.get("name", path.stem),
            data.get("description", ""),
            list(data.get("require", joints.values())),
            dict(joints),
            up,
            data.get("units", "auto"),
            path,
        )

    def missing(self, skeleton: Skeleton) -> list[str]:
        """Required joints the skeleton lacks."""
        have = {plain_name(n) for n in skeleton.names}
        return [r for r in self.require if plain_name(r) not in have]

    def source_indices(self, skeleton: Skeleton) -> dict[str, int]:
        """LaFAN1 joint -> index in ``skeleton`` for every mapped joint the skeleton has."""
        index = {plain_name(n): i for i, n in enumerate(skeleton.names)}
        return {t: index[plain_name(s)] for t, s in self.joints.items() if plain_name(s) in index}


def load_maps() -> list[RetargetMap]:
    """Every map, the first of each name in search order (so a map of yours replaces a shipped one)."""
    seen: dict[str, RetargetMap] = {}
    for p in map_files():
        m = RetargetMap.load(p)
        seen.setdefault(m.name, m)
    return list(seen.values())


def auto_map(skeleton: Skeleton, clip: Clip | None = None, path: str | Path | None = None) -> RetargetMap:
    """A map found from the skeleton's shape (:mod:`tweenkit.retarget.auto`), judged on up to 64 frames
    of ``clip`` (default: the rest pose alone)."""
    from tweenkit.retarget.auto import detect

    _, rest = skeleton.rest_pose().global_transforms()
    poses = rest
    if clip is not None:
        poses = clip.frames(np.unique(np.linspace(0, clip.num_frames - 1, 64).astype(np.int64))).global_transforms()[1]
    try:
        joints, up, confidence, how = detect(skeleton, poses, rest[0])
    except RetargetError as e:
        raise RetargetError(f"not recognised as a humanoid by its shape: {e.message}", path) from None
    names = {t: skeleton.names[joints[t]] for t in LAFAN1_JOINTS if t in joints}
    description = (
        f"found from the skeleton's shape (confidence {confidence:.2f}; every joint placed by the hierarchy "
        f"and bone lengths, left and right by {'the toes' if how['sides'] == 'geometry' else 'the joint names'})"
    )
    return RetargetMap("auto", description, list(names.values()), names, up, "auto", found="by shape")


def named_map(choice: str | Path) -> RetargetMap:
    """The map ``--map`` names: a TOML file, or a map's name. A name or file that is not there is a
    usage error (exit 2); a file that is there but is no map, a RetargetError (exit 1)."""
    p = Path(choice)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise UsageError("--map: no such retarget map file", p)
        return RetargetMap.load(p)
    for m in load_maps():
        if m.name == str(choice) or (m.path and m.path.stem == str(choice)):
            return m
    raise UsageError(f"--map: no retarget map called {str(choice)!r} (have: {', '.join(m.name for m in load_maps())}, or auto)")


def find_map(
    skeleton: Skeleton, choice: str | Path | None = None, path: str | Path | None = None, clip: Clip | None = None
) -> RetargetMap:
    """The map named (or at the path) ``choice`` ("auto": found from the shape), else the most specific
    map whose joint names the skeleton has, else one found from its shape (judged on ``clip``)."""
    if choice == "auto":
        return auto_map(skeleton, clip, path)
    if choice:
        return named_map(choice)
    maps = load_maps()
    fitting = [m for m in maps if not m.missing(skeleton)]
    if fitting:
        return dataclasses.replace(max(fitting, key=lambda m: len(m.require)), found="by name")
    try:
        return auto_map(skeleton, clip, path)
    except RetargetError as e:
        why = e.message
    ranked = sorted(maps, key=lambda m: len(m.missing(skeleton)) / max(len(m.require), 1))[:3]
    closest = "; ".join(
        f"{m.name} lacks {', '.join(m.missing(skeleton)[:4])}{' ...' if len(m.missing(skeleton)) > 4 else ''}" for m in ranked
    )
    raise RetargetError(
        f"no retarget map fits this skeleton ({skeleton.num_joints} joints) and it is {why}; closest maps: {closest}", path
    )
