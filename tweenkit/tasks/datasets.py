"""Datasets of clips: a folder or zip of files, with a split.

Splits come from a JSON file (``{"clips": {"train": [...], "val": [...], "test": [...]}}``,
clip names without extension, as ``bandai-namco-motion-2.split.json``) or, for LaFAN1's
own layout (``{action}_{subject}.bvh``), from the subject: subject1-4 train, subject5 test.
"""

from __future__ import annotations

import json
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from tweenkit import formats
from tweenkit.core.clip import Clip
from tweenkit.errors import FormatError, UsageError
from tweenkit.formats.bvh import parse_bvh

LAFAN1_NAME = re.compile(r"^(?P<action>[^_]+)_subject(?P<subject>\d+)$", re.IGNORECASE)
CLIP_SUFFIXES = {".bvh"}


@dataclass
class Dataset:
    """Clip names per split, and where to read each from."""

    root: Path
    entries: dict[str, str]  # clip name -> member path (zip) or file path
    splits: dict[str, list[str]] = field(default_factory=dict)
    split_source: str = ""
    _handle: zipfile.ZipFile | None = field(default=None, repr=False, compare=False)

    def names(self, split: str) -> list[str]:
        if split not in self.splits:
            raise UsageError(f"the split has no {split!r} part (it has {', '.join(self.splits)})", self.root)
        return self.splits[split]

    def read(self, name: str) -> Clip:
        """One clip by name (a zip stays open for the next read in this process)."""
        where = self.entries[name]
        if self.root.is_file():
            return parse_bvh(self._zip().read(where).decode("utf-8", errors="replace"), f"{self.root}:{where}")
        return formats.read(where)

    def _zip(self) -> zipfile.ZipFile:
        if self._handle is None:
            self._handle = zipfile.ZipFile(self.root)
        return self._handle

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_handle": None}


def _list_entries(root: Path) -> dict[str, str]:
    if not root.exists():
        raise FormatError("no such file or folder", root)
    if root.is_file():
        if not zipfile.is_zipfile(root):
            raise FormatError("not a folder or a zip of clips", root)
        with zipfile.ZipFile(root) as z:
            members = [m for m in z.namelist() if Path(m).suffix.lower() in CLIP_SUFFIXES and not Path(m).name.startswith(".")]
        return {Path(m).stem: m for m in sorted(members)}
    files = sorted(p for p in root.rglob("*") if p.suffix.lower() in CLIP_SUFFIXES and p.is_file())
    return {p.stem: str(p) for p in files}


def open_dataset(path: str | Path, split_path: str | Path | None = None) -> Dataset:
    """Open a folder or zip of clips with its split (JSON file, or LaFAN1 subjects)."""
    root = Path(path)
    entries = _list_entries(root)
    if not entries:
        raise FormatError("holds no BVH clips", root)
    if split_path:
        sp = Path(split_path)
        try:
            data = json.loads(sp.read_text())
            splits = {k: list(v) for k, v in data["clips"].items()}
        except FileNotFoundError:
            raise FormatError("no such split file", sp) from None
        except (ValueError, KeyError, TypeError, AttributeError):
            raise FormatError('not a split file (expected {"clips": {"train": [...], "test": [...]}})', sp) from None
        missing = [n for names in splits.values() for n in names if n not in entries]
        if missing:
            raise FormatError(f"the split names {len(missing)} clips that are not in {root.name} (first: {missing[0]})", sp)
        return Dataset(root, entries, splits, str(sp))
    subjects = {n: LAFAN1_NAME.match(n) for n in entries}
    if all(subjects.values()):
        train = [n for n, m in subjects.items() if m["subject"] != "5"]
        test = [n for n, m in subjects.items() if m["subject"] == "5"]
        return Dataset(root, entries, {"train": train, "test": test}, "LaFAN1 subjects (1-4 train, 5 test)")
    raise UsageError("give --split SPLIT.json (the clips are not in LaFAN1's {action}_subject{N} layout)", root)
