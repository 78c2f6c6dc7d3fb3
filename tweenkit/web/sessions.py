"""Editing sessions of the motion generator (the page of ``tweenkit serve``).

A session holds one clip as read, its keys, and every result generated from it. The page
edits keys (add, remove, move) and key poses (a joint rotated, or the pose of another frame
copied) and asks for a result: :meth:`Session.generate` applies the pose edits to a copy of the
clip, completes it from the keys, and keeps the result, which :meth:`Session.download` writes
in the input's format. The page does its own undo; the server keeps every result.
"""

from __future__ import annotations

import threading
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.core.clip import Clip
from tweenkit.core.keys import KeySpec
from tweenkit.errors import UsageError
from tweenkit.formats.document import Document
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import Completion, complete_clip
from tweenkit.report.completion import feet_and_up
from tweenkit.report.records import CompletionReport
from tweenkit.web.viewer import ViewClip, clip_data, encode_floats, with_errors

DEFAULT_EVERY = 10
EXAMPLE = Path(__file__).resolve().parent.parent / "data" / "examples" / "walk_turn_left_keys.bvh"  # 17 key poses at 3 fps
MAX_SESSIONS = 16  # the oldest goes when a new one would pass this


@dataclass
class Session:
    """One clip being edited, and what was generated from it."""

    id: str
    name: str  # the file's name, for downloads
    document: Document
    keys: np.ndarray
    results: list[Completion] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def clip(self) -> Clip:
        return self.document.clips[0]

    def describe(self) -> dict[str, Any]:
        """What the page needs to show and edit the clip: local rotations (w, x, y, z) and positions
        per frame, in the clip's own units, and how to stand it Y up in metres."""
        c = self.clip
        return {
            "id": self.id,
            "name": self.name,
            "frames": int(c.num_frames),
            "fps": float(c.fps),
            "joints": c.skeleton.names,
            "parents": [int(p) for p in c.skeleton.parents],
            "rotations": encode_floats(c.rotations),
            "positions": encode_floats(c.positions),
            "z_up": feet_and_up(c)[1] == 2,
            "keys": [int(k) for k in self.keys],
        }

    def generate(
        self, keys: list[int], options: CompletionOptions, poses: dict[int, list[list[float]]] | None = None
    ) -> dict[str, Any]:
        """Complete the clip from ``keys`` as ``options`` say (their own keys aside), with ``poses``
        (frame -> J local rotations, w first) replacing the rotations of those key frames; the
        result is kept and described for the page."""
        c = self.clip
        frames = np.unique(np.asarray(keys, dtype=np.int64))
        if len(frames) < 2 or frames[0] < 0 or frames[-1] >= c.num_frames:
            raise UsageError(f"keys must be at least two frames between 0 and {c.num_frames - 1}")
        rotations = c.rotations.copy()
        for frame, pose in (poses or {}).items():
            frame = int(frame)
            if frame not in set(frames.tolist()):
                raise UsageError(f"a pose is edited at frame {frame}, which is not a key")
            q = np.asarray(pose, dtype=np.float64)
            if q.shape != (c.skeleton.num_joints, 4) or not np.all(np.isfinite(q)) or np.any(np.linalg.norm(q, axis=-1) < 1e-6):
                raise UsageError(f"the pose at frame {frame} is not {c.skeleton.num_joints} rotations")
            rotations[frame] = quat.normalize(q)
        edited = c.replace(rotations=rotations)
        done = complete_clip(edited, options, key_frames=frames)
        with self.lock:
            self.results.append(done)
            index = len(self.results) - 1
        view = with_errors([ViewClip(f"result {index + 1} ({done.method})", done.clip, done.key_frames)], edited)[0]
        return {"result": index, "clip": clip_data(view, "#2f7bd9"), "report": done.report.to_json()}

    def download(self, index: int, folder: Path) -> tuple[Path, CompletionReport]:
        """Result ``index`` written in the input's format into ``folder``; its path and report."""
        if not 0 <= index < len(self.results):
            raise UsageError(f"no result {index} (this session has {len(self.results)})")
        done = self.results[index]
        out = folder / f"{Path(self.name).stem}_tweened{Path(self.name).suffix}"
        formats.save(self.document.with_clips([done.clip]), out)
        keys = f"{len(done.key_frames)} keys set in the generator"  # not the list: it travels in a header
        return out, CompletionReport(self.name, out.name, keys, self.document.info, [done.report])


class Sessions:
    """The server's sessions, the newest MAX_SESSIONS of them, by id."""

    def __init__(self, limit: int = MAX_SESSIONS):
        self.limit = limit
        self.items: OrderedDict[str, Session] = OrderedDict()
        self.lock = threading.Lock()

    def open(self, path: Path, name: str, every: int = DEFAULT_EVERY) -> Session:
        """A new session on the file at ``path`` (its first clip), keys every ``every`` frames."""
        document = formats.load(path)
        if len(document.clips) > 1:
            document = document.with_clips(document.clips[:1])
        keys = KeySpec(every=every).resolve(document.clips[0].num_frames)
        return self._add(Session(uuid.uuid4().hex, name, document, keys))

    def _add(self, session: Session) -> Session:
        with self.lock:
            self.items[session.id] = session
            while len(self.items) > self.limit:
                self.items.popitem(last=False)
        return session

    def open_example(self) -> Session:
        """A session on the bundled example: its key poses (3 fps) played at 30 fps on the cubic curves
        through them, the keys where they were, so that the page has a clip to edit at once."""
        keys_only = formats.read(EXAMPLE)
        done = complete_clip(keys_only, CompletionOptions(method="cubic", fps=30.0), key_frames=np.arange(keys_only.num_frames))
        return self._add(Session(uuid.uuid4().hex, EXAMPLE.name, Document(EXAMPLE, "bvh", [done.clip]), done.key_frames))

    def get(self, session_id: str) -> Session:
        with self.lock:
            session = self.items.get(session_id)
        if session is None:
            raise KeyError(session_id)
        return session
