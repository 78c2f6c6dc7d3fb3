"""The LaFAN1 conversion cache: keyed by what the clips hold, bounded per dataset and split."""

from __future__ import annotations

import json
import os
import zipfile

import pytest
from helpers import ZIP, need_shared, split_names

from tweenkit.tasks import lafan1_cache
from tweenkit.tasks.datasets import open_dataset


@pytest.fixture
def clips() -> dict[str, bytes]:
    """Four real Bandai-Namco clips, by name."""
    need_shared()
    with zipfile.ZipFile(ZIP) as z:
        return {n: z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{n}.bvh") for n in split_names("test")[::80][:4]}


def _write(path, clips: dict[str, bytes], split: list[str]) -> None:
    with zipfile.ZipFile(path, "w") as z:
        for n, data in clips.items():
            z.writestr(f"data/{n}.bvh", data)
    path.with_suffix(".json").write_text(json.dumps({"clips": {"test": split}}))


def test_the_cache_is_keyed_by_content_and_keeps_the_newest_few(tmp_path, monkeypatch, clips):
    monkeypatch.setenv("TWEENKIT_CACHE", str(tmp_path / "cache"))
    converted = []
    convert = lafan1_cache._convert
    monkeypatch.setattr(lafan1_cache, "_convert", lambda job: converted.append(job[1]) or convert(job))
    zip_path, names = tmp_path / "clips.zip", list(clips)

    def load(split: list[str], split_file: str | None = None) -> list[str]:
        converted.clear()
        data = lafan1_cache.load_split(open_dataset(zip_path, split_file or zip_path.with_suffix(".json")), "test", workers=1)
        assert data.names == split
        return list(converted)

    cached = lambda: sorted((tmp_path / "cache").glob("*.npz"))  # noqa: E731
    _write(zip_path, clips, names[:2])
    assert load(names[:2]) == names[:2] and len(cached()) == 1
    first = cached()[0]
    _write(zip_path, clips, names[:2])  # written again: a new file time, the same contents
    os.utime(zip_path, (1, 1))
    os.utime(first, (2, 2))
    assert load(names[:2]) == [] and cached() == [first] and first.stat().st_mtime > 2  # used: marked so
    monkeypatch.chdir(tmp_path)
    assert load(names[:2], "clips.json") == [] and cached() == [first]  # the split file named another way
    changed = {**clips, names[0]: clips[names[0]].replace(b"\n", b"\r\n")}  # the same clip names, other bytes
    _write(zip_path, changed, names[:2])
    assert load(names[:2]) == names[:2] and len(cached()) == 2
    os.utime(first, (2, 2))  # the first conversion, long unused ...
    for k in (3, 4):  # ... is the one removed when the KEEP + 1st is written
        _write(zip_path, clips, names[:k])
        assert load(names[:k]) == names[:k]
    assert len(cached()) == lafan1_cache.KEEP and first not in cached()
    _write(zip_path, clips, names[:3])  # a kept conversion is still used
    assert load(names[:3]) == []
