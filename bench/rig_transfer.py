"""Rig transfer: the same Bandai-Namco test clips, completed on other characters' skeletons.

Each clip goes Bandai-Namco -> LaFAN1 -> another rig (the rest skeleton of the first shared
asset each shipped map fits by name), is completed there with TWTR and with SLERP from keys ``--every N``, and the
ratio of their joint position errors is compared with the same ratio on the Bandai-Namco rig.
A correct pipeline gives the same quality on every rig. The ratio is given three ways: over
every joint of the rig (the report's ``position_error``: a rig with 30 finger joints weighs its
hands 30 times), over the rig's joints a LaFAN1 joint maps to (the body every rig shares), and on
LaFAN1 after the completed clip is retargeted back (what the network itself did). The last column is the round trip
Bandai-Namco -> LaFAN1 -> rig -> LaFAN1: the largest difference of any LaFAN1 local rotation
(degrees) over the joints the rig has.

    .venv/bin/python bench/rig_transfer.py [--every 10] [--clips-step 5] [--checkpoint DIR] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import zipfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.core.clip import Skeleton
from tweenkit.core.keys import KeySpec
from tweenkit.errors import TweenkitError
from tweenkit.formats.bvh import parse_bvh
from tweenkit.methods import get_method
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip
from tweenkit.retarget import find_map, onto_skeleton, retargeter_for

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def shipped_rigs() -> dict[str, Skeleton]:
    """The rest skeleton of the first shared asset each shipped map fits by name (Bandai-Namco's own aside)."""
    rigs: dict[str, Skeleton] = {}
    for path in sorted(p for d in ("bvh", "usd", "gltf") for p in (SHARED / "assets" / d).iterdir()):
        try:
            skeleton = formats.read(path).skeleton
            name = find_map(skeleton).name
        except TweenkitError:
            continue
        if name != "bandai-namco" and find_map(skeleton).found == "by name":
            rigs.setdefault(name, skeleton)
    return rigs


def round_trip_error(lafan, rig_clip) -> float:
    """Largest LaFAN1 local rotation difference (deg) after rig -> LaFAN1, over the joints the rig maps."""
    rt = retargeter_for(rig_clip)
    back = rt.to_lafan1(rig_clip)
    joints = sorted(rt.pairs)
    return float(np.degrees(quat.angle(back.rotations[:, joints], lafan.rotations[:, joints])).max())


def three_errors(done, source, lafan_truth) -> tuple[float, float, float]:
    """Mean joint position error of a completion over the generated frames: every rig joint, the
    mapped joints, and on LaFAN1 after retargeting the result back."""
    gen = done.generated
    rt = retargeter_for(source)
    _, got = done.clip.global_transforms()
    _, truth = source.global_transforms()
    mapped = sorted(rt.pairs.values())
    _, back = rt.to_lafan1(done.clip).global_transforms()

    def err(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.linalg.norm(a[gen] - b[gen], axis=-1).mean())

    return done.report.accuracy["position_error"], err(got[:, mapped], truth[:, mapped]), err(back, lafan_truth)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--clips-step", type=int, default=5, help="every Nth test clip")
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    names = json.loads((SHARED / "data" / "bandai-namco-motion-2.split.json").read_text())["clips"]["test"][:: args.clips_step]
    twtr, slerp = get_method("twtr", args.checkpoint), get_method("slerp")
    rigs = shipped_rigs()
    errors: dict[str, list[list[float]]] = {"bandai-namco": []}  # per clip: twtr's three errors, then slerp's
    trips: dict[str, list[float]] = {}
    spec = KeySpec(every=args.every)
    with zipfile.ZipFile(SHARED / "data" / "bandai-namco-motion-2.zip") as z:
        for name in names:
            clip = parse_bvh(z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{name}.bvh").decode(), name)
            lafan = retargeter_for(clip).to_lafan1(clip)
            _, lafan_truth = lafan.global_transforms()
            for rig, source in [("bandai-namco", clip)] + [(m, onto_skeleton(lafan, sk, m)) for m, sk in rigs.items()]:
                errors.setdefault(rig, []).append(
                    [
                        e
                        for m in (twtr, slerp)
                        for e in three_errors(complete_clip(source, CompletionOptions(spec), method=m), source, lafan_truth)
                    ]
                )
                if rig != "bandai-namco":
                    trips.setdefault(rig, []).append(round_trip_error(lafan, source))
    kinds = ("all joints", "mapped joints", "on LaFAN1")
    ratios = {
        rig: np.array(e)[:, :3].sum(axis=0) / np.array(e)[:, 3:].sum(axis=0) for rig, e in errors.items()
    }  # twtr's three / slerp's
    base = ratios["bandai-namco"]
    table = Table(
        title=f"Rig transfer: {len(names)} Bandai-Namco test clips, keys every {args.every}, twtr / slerp position error ({platform.machine()})"
    )
    table.add_column("rig")
    for k in kinds:
        table.add_column(k, justify="right")
        table.add_column("vs Bandai-Namco", justify="right")
    table.add_column("round trip max deg", justify="right")
    out = {}
    for rig, r in ratios.items():
        trip = max(trips[rig]) if rig in trips else 0.0
        out[rig] = {
            **{k: {"ratio": float(r[i]), "difference": float(r[i] - base[i])} for i, k in enumerate(kinds)},
            "round_trip_deg": trip,
        }
        table.add_row(
            rig,
            *[x for i in range(3) for x in (f"{r[i]:.3f}", f"{r[i] - base[i]:+.3f}")],
            "-" if rig not in trips else f"{trip:.2e}",
        )
    Console().print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
