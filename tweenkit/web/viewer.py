"""`tweenkit view`: one self-contained page that plays clips in sync (three.js, bundled from npm
into ``tweenkit/web/dist`` and inlined, so the page needs nothing from the network).

Given one dense clip and a key option, the page shows the variants of the paper's figure 2:
ground truth, the keys (held), each method's in-betweens and, with ``smooth``, the last method
smoothed; each with the key frames marked and its per-frame joint position error against the
ground truth. Otherwise it plays the clips given, with the error against ``ground_truth`` where
the skeleton and frame count match.
"""

from __future__ import annotations

import base64
import http.server
import json
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from tweenkit import formats
from tweenkit.core.clip import Clip, forward_kinematics_blocks
from tweenkit.core.keys import KeySpec
from tweenkit.errors import RetargetError, UsageError
from tweenkit.formats.document import Document
from tweenkit.methods.baselines import ZeroVelocity
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip
from tweenkit.report.completion import feet_and_up

COLORS = ["#4a5563", "#b0b6bf", "#2f7bd9", "#e0752d", "#2ca25f", "#9b59b6", "#c0392b", "#16a2b8"]
CM_PER_M = 100.0


@dataclass
class Mesh:
    """A glTF file whose skinned mesh the page draws over a clip: the file's bytes and the glTF node
    of each clip joint."""

    data: bytes
    nodes: list[int]


@dataclass
class ViewClip:
    """One clip on the page: its label, the clip, its key frames, its per-frame error (cm) or None,
    and the skinned mesh it drives, if any."""

    label: str
    clip: Clip
    keys: np.ndarray
    error: np.ndarray | None = None
    mesh: Mesh | None = None


def mesh_of(doc: Document) -> Mesh | None:
    """The document's skinned mesh where its format offers one (:func:`tweenkit.formats.skinned_mesh`),
    else None (a .gltf with files beside it is drawn as a skeleton only)."""
    found = formats.skinned_mesh(doc)
    return Mesh(*found) if found else None


def variants(
    doc: Document,
    keys: KeySpec,
    methods: Sequence[str],
    smooth: int = 0,
    checkpoint: str | Path | None = None,
    runtime: str = "onnx",
    notes: list[str] | None = None,
) -> list[ViewClip]:
    """Ground truth, keys, each method and (with ``smooth``) the last method smoothed, as in the paper's
    figure 2, of the document's first clip (each with the document's skinned mesh, if it has one). A
    method that needs a retarget map none fits (TWTR on a fox) is left out, and why goes in ``notes``."""
    clip, look = doc.clips[0], {"mesh": mesh_of(doc)}
    key_idx = keys.resolve(clip.num_frames)
    held = complete_clip(clip, CompletionOptions(), method=ZeroVelocity(), key_frames=key_idx)
    out = [ViewClip("ground truth", clip, held.key_frames, **look), ViewClip("keys", held.clip, held.key_frames, **look)]
    shown = []
    for name in methods:
        try:
            done = complete_clip(clip, CompletionOptions(method=name, checkpoint=checkpoint, runtime=runtime), key_frames=key_idx)
        except RetargetError as e:
            if notes is None:
                raise
            notes.append(f"{name} is not shown: {e.message} (it works on humanoids a retarget map fits; --map names one)")
            continue
        shown.append(name)
        out.append(ViewClip(name, done.clip, done.key_frames, **look))
    if smooth and shown:
        options = CompletionOptions(method=shown[-1], smooth=smooth, checkpoint=checkpoint, runtime=runtime)
        done = complete_clip(clip, options, key_frames=key_idx)
        out.append(ViewClip(f"{shown[-1]} smoothed ({smooth})", done.clip, done.key_frames, **look))
    return with_errors(out, clip)


def with_errors(clips: list[ViewClip], ground_truth: Clip) -> list[ViewClip]:
    """Each clip's per-frame mean joint position error against ``ground_truth`` where they match in shape."""
    _, truth = forward_kinematics_blocks(ground_truth.rotations, ground_truth.positions, ground_truth.skeleton.parents)
    for vc in clips:
        if vc.clip.num_frames == ground_truth.num_frames and vc.clip.skeleton.num_joints == ground_truth.skeleton.num_joints:
            _, got = forward_kinematics_blocks(vc.clip.rotations, vc.clip.positions, vc.clip.skeleton.parents)
            vc.error = np.linalg.norm(got - truth, axis=-1).mean(axis=-1)
    return clips


def encode_floats(values: np.ndarray) -> str:
    """An array as base64 little-endian float32, as the page decodes it."""
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f4").tobytes()).decode("ascii")


def clip_data(vc: ViewClip, color: str, meshes: list[bytes] | None = None) -> dict[str, Any]:
    """What the page needs of a clip: global joint positions in metres, Y up, and its frame rate; with
    a mesh (its file added to ``meshes`` once), the global rotations and glTF nodes that drive it."""
    clip = vc.clip
    rot, pos = forward_kinematics_blocks(clip.rotations, clip.positions, clip.skeleton.parents)
    if feet_and_up(clip)[1] == 2:  # a Z-up rig: turn it Y-up for the page
        pos = pos[..., [0, 2, 1]] * np.array([1, 1, -1], dtype=np.float32)
    data = {
        "label": vc.label,
        "color": color,
        "parents": [int(p) for p in clip.skeleton.parents],
        "fps": float(clip.fps),
        "frames": int(clip.num_frames),
        "joints": int(clip.skeleton.num_joints),
        "positions": encode_floats(pos / CM_PER_M),
        "keys": [int(k) for k in vc.keys],
        "error": encode_floats(vc.error / CM_PER_M) if vc.error is not None else None,
    }
    if vc.mesh is not None and meshes is not None:  # glTF is Y up: its rotations go as they are
        if vc.mesh.data not in meshes:
            meshes.append(vc.mesh.data)
        data |= {"mesh": meshes.index(vc.mesh.data), "nodes": vc.mesh.nodes, "rotations": encode_floats(rot)}
    return data


def script(name: str) -> str:
    """A built front-end bundle shipped in the package."""
    return dist_file(f"{name}.js").decode("utf-8")


def page(title: str, bundle: str, data: dict[str, Any], panel: str = "") -> str:
    """A whole HTML page: the shared template, the data as JSON and the bundle inlined."""
    template = (resources.files("tweenkit") / "web" / "page.html").read_text(encoding="utf-8")
    safe = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return (
        template.replace("{{TITLE}}", title)
        .replace("{{PANEL}}", panel)
        .replace("{{DATA}}", safe)
        .replace("{{SCRIPT}}", script(bundle))
    )


def view_page(clips: list[ViewClip], title: str = "tweenkit view", notes: Sequence[str] = ()) -> str:
    """The page of ``tweenkit view`` for these clips (each glTF file inlined once, with three.js's Draco
    decoder where one is Draco-compressed), ``notes`` shown above them."""
    meshes: list[bytes] = []
    data = [clip_data(vc, COLORS[i % len(COLORS)], meshes) for i, vc in enumerate(clips)]
    found = {"clips": data, "meshes": [base64.b64encode(m).decode("ascii") for m in meshes], "notes": list(notes)}
    if any(DRACO in m for m in meshes):
        found["draco"] = {k: base64.b64encode(dist_file(name)).decode("ascii") for k, name in DRACO_FILES.items()}
    return page(title, "view", found)


DRACO = b"KHR_draco_mesh_compression"  # the extension's name, in a glTF's JSON (a GLB's JSON chunk is plain text)
DRACO_FILES = {"js": "draco_wasm_wrapper.js", "wasm": "draco_decoder.wasm"}  # three.js's decoder, copied by the build


def dist_file(name: str) -> bytes:
    """A file of the built front end shipped in the package."""
    try:
        return (resources.files("tweenkit") / "web" / "dist" / name).read_bytes()
    except FileNotFoundError:
        raise UsageError(
            f"the page's scripts are not built: run 'npm install && npm run build' in the source tree ({name})"
        ) from None


def load_clips(paths: Sequence[Path], ground_truth: Path | None = None) -> list[ViewClip]:
    """Clips from files, labelled by file (and animation), with errors against ``ground_truth``."""
    out = []
    for path in paths:
        doc = formats.load(path)
        for clip in doc.clips:
            label = path.name + (f" ({clip.meta.name})" if len(doc.clips) > 1 and clip.meta.name else "")
            out.append(ViewClip(label, clip, np.zeros(0, dtype=np.int64), mesh=mesh_of(doc)))
    if ground_truth is not None:
        truth_doc = formats.load(ground_truth)
        truth = truth_doc.clips[0]
        out = with_errors(
            [ViewClip(f"{ground_truth.name} (ground truth)", truth, np.zeros(0, dtype=np.int64), mesh=mesh_of(truth_doc))] + out,
            truth,
        )
    return out


def serve_page(html: str, host: str = "127.0.0.1", port: int = 0) -> http.server.ThreadingHTTPServer:
    """Serve one page at ``/`` on ``host`` (port 0: a free one) in a background thread."""
    body = html.encode("utf-8")

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 (the standard library's name)
            if self.path not in ("/", "/index.html"):
                self.send_error(404)
                return
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: Any) -> None:
            pass

    server = http.server.ThreadingHTTPServer((host, port), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server
