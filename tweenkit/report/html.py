"""``complete --report-html``: a page of pictures for a completion, with no script and no network.

Per clip, as in the paper's figure 2: a contact sheet of stills across the longest generated gap
(ground truth when there is one, the keys held, the output), drawn as SVG from the side the
character moves across; then the per-frame joint position error against the ground truth and
each foot's height with its ground contacts, output against ground truth.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np

from tweenkit.core.clip import Clip, forward_kinematics_blocks

STILLS = 8  # pictures per row: the gap's two keys and six frames between them
CELL = 120  # px
COLORS = {"ground truth": "#4a5563", "keys": "#9aa3ad", "output": "#2f7bd9"}


@dataclass
class Sheet:
    """One completed clip for the page: the output, its keys, what was generated, the ground truth
    (or None), its foot joints and up axis (1: Y, 2: Z)."""

    name: str
    output: Clip
    keys: np.ndarray
    generated: np.ndarray
    ground_truth: Clip | None
    feet: list[int]
    up: int
    report: dict


def _globals(clip: Clip) -> np.ndarray:
    return forward_kinematics_blocks(clip.rotations, clip.positions, clip.skeleton.parents)[1]


def _held_keys(pos: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Each frame shows the last key at or before it."""
    last = keys[np.clip(np.searchsorted(keys, np.arange(len(pos)), side="right") - 1, 0, len(keys) - 1)]
    return pos[last]


def _frames(sheet: Sheet) -> np.ndarray:
    """The longest generated gap's keys and STILLS - 2 frames evenly between them."""
    keys = np.unique(sheet.keys)
    if len(keys) < 2:
        return np.linspace(0, sheet.output.num_frames - 1, STILLS).round().astype(int)
    a = int(np.argmax(np.diff(keys)))
    return np.unique(np.linspace(keys[a], keys[a + 1], STILLS).round().astype(int))


def body_start(parents: np.ndarray) -> int:
    """The first joint of the body itself: past a chain of single-child joints at the top (a placement
    root such as ``joint_Root``, left at the origin while the character walks away)."""
    children = np.bincount(parents[parents >= 0], minlength=len(parents))
    j = 0
    while j < len(parents) - 1 and children[j] == 1 and parents[j + 1] == j:
        j += 1
    return j


def _still(pos: np.ndarray, parents: np.ndarray, axes: tuple[int, int], scale: float, color: str) -> str:
    """One pose (J, 3) as SVG lines, seen along the third axis: the body (:func:`body_start` on),
    centred on its own extent."""
    h, v = axes
    body = pos[body_start(parents) :]
    x = (pos[:, h] - (body[:, h].min() + body[:, h].max()) / 2) * scale + CELL / 2
    y = CELL - 8 - (pos[:, v] - body[:, v].min()) * scale
    start = body_start(parents)
    lines = "".join(
        f'<line x1="{x[p]:.1f}" y1="{y[p]:.1f}" x2="{x[j]:.1f}" y2="{y[j]:.1f}"/>' for j, p in enumerate(parents) if p >= start
    )
    return f'<svg width="{CELL}" height="{CELL}"><g stroke="{color}" stroke-width="2" stroke-linecap="round">{lines}</g></svg>'


def _plot(
    series: dict[str, np.ndarray], marks: np.ndarray, n: int, label: str, bands: dict[str, np.ndarray] | None = None
) -> str:
    """Lines over frames (one per series), key frames as ticks, contact runs as bands under them."""
    w, h = 900, 120
    top = max(max((float(np.nanmax(s)) for s in series.values() if len(s)), default=1.0), 1e-9)
    parts = [
        f'<line x1="{k / max(n - 1, 1) * w:.1f}" y1="0" x2="{k / max(n - 1, 1) * w:.1f}" y2="6" stroke="#666"/>' for k in marks
    ]
    for row, (name, on) in enumerate((bands or {}).items()):
        idx = np.nonzero(on)[0]
        parts += [
            f'<rect x="{i / max(n - 1, 1) * w:.1f}" y="{h - 6 - 5 * row}" width="{max(w / n, 1):.2f}" height="4" fill="{COLORS.get(name, "#888")}"/>'
            for i in idx
        ]
    for name, s in series.items():
        pts = " ".join(f"{i / max(n - 1, 1) * w:.1f},{h - 16 - (v / top) * (h - 26):.1f}" for i, v in enumerate(s))
        parts.append(f'<polyline fill="none" stroke="{COLORS.get(name, "#888")}" stroke-width="1.2" points="{pts}"/>')
    legend = ", ".join(f'<span style="color:{COLORS.get(k, "#888")}">{html.escape(k)}</span>' for k in series)
    return f'<p>{html.escape(label)} (max {top:.3g}) {legend}</p><svg width="{w}" height="{h}" style="background:#fafbfc">{"".join(parts)}</svg>'


def _section(sheet: Sheet) -> str:
    out_pos = _globals(sheet.output)
    rows = {}
    truth = _globals(sheet.ground_truth) if sheet.ground_truth is not None else None
    if truth is not None:
        rows["ground truth"] = truth
    rows["keys"] = _held_keys(out_pos, np.unique(sheet.keys))
    rows["output"] = out_pos
    frames = _frames(sheet)
    moving = np.ptp(out_pos.mean(axis=1), axis=0)  # seen from the side: the horizontal axis the body moves along most
    level = [a for a in range(3) if a != sheet.up]
    h_axis = max(level, key=lambda a: moving[a])
    start = body_start(sheet.output.skeleton.parents)
    extent = max(float(np.ptp(p[f][start:, a])) for p in rows.values() for f in frames for a in (h_axis, sheet.up)) or 1.0
    scale = (CELL - 16) / extent
    keyset = set(int(k) for k in sheet.keys)
    head = "".join(f"<th>{f}{' (key)' if f in keyset else ''}</th>" for f in frames)
    body = "".join(
        f'<tr><th style="color:{COLORS[name]}">{name}</th>'
        + "".join(
            f"<td>{_still(pos[f], sheet.output.skeleton.parents, (h_axis, sheet.up), scale, COLORS[name])}</td>" for f in frames
        )
        + "</tr>"
        for name, pos in rows.items()
    )
    n = sheet.output.num_frames
    plots = []
    if truth is not None and truth.shape == out_pos.shape:
        error = np.linalg.norm(out_pos - truth, axis=-1).mean(axis=-1)
        plots.append(
            _plot({"output": error}, sheet.keys, n, "per-frame joint position error against the ground truth (clip units)")
        )
    for foot in sheet.feet:
        heights = {
            name: pos[:, foot, sheet.up] for name, pos in (("ground truth", truth), ("output", out_pos)) if pos is not None
        }
        size = max(float(np.ptp(out_pos[..., sheet.up])), 1e-6)
        contact = {name: (hgt - hgt.min()) < 0.03 * size for name, hgt in heights.items()}
        plots.append(
            _plot(heights, sheet.keys, n, f"{sheet.output.skeleton.names[foot]}: height, and ground contact as bands", contact)
        )
    checks = sheet.report.get("checks", {})
    figures = ", ".join(f"{k} {v:.4g}" for k, v in checks.items() if isinstance(v, (int, float)))
    return (
        f"<h2>{html.escape(sheet.name)}</h2><p>{html.escape(str(sheet.report.get('method', '')))}: "
        f"{sheet.report.get('frames_generated', 0)} of {n} frames generated. {html.escape(figures)}</p>"
        f"<table><tr><th></th>{head}</tr>{body}</table>{''.join(plots)}"
    )


def report_page(title: str, sheets: list[Sheet]) -> str:
    """The whole page."""
    style = (
        "body{font:14px system-ui,sans-serif;margin:20px;color:#1d232b}table{border-collapse:collapse}"
        "td,th{border:1px solid #e1e5ea;padding:2px;font-weight:normal;font-size:12px}svg{display:block}"
    )
    return (
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body><h1>{html.escape(title)}</h1>{''.join(_section(s) for s in sheets)}</body></html>"
    )
