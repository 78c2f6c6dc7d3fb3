"""The report of a completion, typed: :class:`ClipReport` per completed clip, :class:`CompletionReport`
per file (one shape for one clip or many). ``to_json`` gives the documented JSON (``docs/report.md``,
schema :data:`SCHEMA`): what ``--json`` prints, ``--report`` writes, the HTTP API's report header and
batch summaries carry, and ``--fail-on`` gates read."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tweenkit.version import __version__

SCHEMA = "tweenkit.completion/1"

# Every number a clip's report can carry, by the name a ``--fail-on`` gate gives it (:func:`figure`):
# a gate naming anything else is refused before any file runs, so a misspelt gate cannot pass.
CHECKS = ("keyframe_error_deg", "bone_length_drift", "foot_sliding", "jerk", "foot_sliding_ground_truth")
FIGURES = (
    ("frames", "keys", "frames_generated", "fps", "seconds")
    + ("l2q", "l2p", "npss", "position_error")  # accuracy, where there is ground truth
    + CHECKS
    + tuple(f"checks.{c}" for c in CHECKS)
    + ("foot_lock.legs", "foot_lock.frames_changed", "floor.legs", "floor.frames_changed")
    + ("heldout_check.ratio", "heldout_check.held_out_keys", "heldout_check.in_between_frames")
)


@dataclass
class ClipReport:
    """One completed clip: what was done, the checks of the output and, where the input had frames
    between its keys to compare with, how far the generated frames are from them (``accuracy``)."""

    method: str
    frames: int
    keys: int
    frames_generated: int
    fps: float
    seconds: float
    checks: dict[str, float]  # keyframe_error_deg, bone_length_drift, foot_sliding, jerk (+ foot_sliding_ground_truth)
    accuracy: dict[str, Any] = field(default_factory=dict)  # l2q, l2p, npss, position_error, stats_source
    name: str | None = None  # the clip's name in its file (glTF animation, USD SkelAnimation)
    method_requested: str | None = None  # "auto" when the method was chosen per clip
    retarget: dict[str, Any] | None = None  # map, found, twist_deg, missing
    foot_lock: dict[str, int] | None = None  # legs, frames_changed
    floor: dict[str, int] | None = None  # legs, frames_changed: feet lifted to the lowest the keys put them
    heldout_check: dict[str, Any] | None = None  # in_between_frames or held_out_keys, position_error per method, ratio, best
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "method": self.method}
        if self.method_requested:
            out["method_requested"] = self.method_requested
        out |= {
            "frames": self.frames,
            "keys": self.keys,
            "frames_generated": self.frames_generated,
            "fps": self.fps,
            "seconds": self.seconds,
            **self.accuracy,
            "checks": dict(self.checks),
        }
        for key in ("retarget", "foot_lock", "floor", "heldout_check"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.notes:
            out["notes"] = list(self.notes)
        return out


@dataclass
class CompletionReport:
    """One file completed: where from and to, the key choice, what the reader found, and its clips."""

    input: str
    output: str
    key_spec: str
    source: dict[str, Any]
    clips: list[ClipReport]

    def to_json(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "tweenkit": __version__,
            "input": self.input,
            "output": self.output,
            "key_spec": self.key_spec,
            "source": self.source,
            "clips": [c.to_json() for c in self.clips],
        }


def figure(report: dict[str, Any], name: str) -> float | None:
    """A number in a clip's JSON report by name (``foot_sliding`` is found under ``checks`` too; dots go deeper)."""
    for root in (report, report.get("checks", {})):
        node: Any = root
        for part in name.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, (int, float)) and not isinstance(node, bool):
            return float(node)
    return None
