"""Rig transfer: the same Bandai-Namco test clips, completed on other characters' skeletons.

Each clip goes Bandai-Namco -> LaFAN1 -> another rig (the rest skeleton of the first shared
asset each shipped map fits by name), is completed there with TWTR and with SLERP from keys ``--every N``, and the
ratio of their joint position errors is compared with the same ratio on the Bandai-Namco rig.
A correct pipeline gives the same quality on every rig. The last column is the round trip
Bandai-Namco -> LaFAN1 -> rig -> LaFAN1: the largest difference of any LaFAN1 local rotation
(degrees) over the joints the rig has.

    .venv/bin/python bench/rig_transfer.py [--every 10] [--clips-step 5] [--checkpoint DIR] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import zipfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(ROOT))

from tweenkit import formats, quat  # noqa: E402
from tweenkit.clip import Skeleton  # noqa: E402
from tweenkit.errors import TweenkitError  # noqa: E402
from tweenkit.formats.bvh import parse_bvh  # noqa: E402
from tweenkit.keys import KeySpec  # noqa: E402
from tweenkit.methods import get_method  # noqa: E402
from tweenkit.pipeline import complete_clip  # noqa: E402
from tweenkit.retarget import find_map, onto_skeleton, retargeter_for  # noqa: E402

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
    errors: dict[str, list[tuple[float, float]]] = {"bandai-namco": []}
    trips: dict[str, list[float]] = {}
    spec = KeySpec(every=args.every)
    with zipfile.ZipFile(SHARED / "data" / "bandai-namco-motion-2.zip") as z:
        for name in names:
            clip = parse_bvh(z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{name}.bvh").decode(), name)
            lafan = retargeter_for(clip).to_lafan1(clip)
            for rig, source in [("bandai-namco", clip)] + [(m, onto_skeleton(lafan, sk, m)) for m, sk in rigs.items()]:
                t = complete_clip(source, spec, twtr).report["position_error"]
                s = complete_clip(source, spec, slerp).report["position_error"]
                errors.setdefault(rig, []).append((t, s))
                if rig != "bandai-namco":
                    trips.setdefault(rig, []).append(round_trip_error(lafan, source))
    base = np.array(errors["bandai-namco"])
    base_ratio = float(base[:, 0].sum() / base[:, 1].sum())
    table = Table(title=f"Rig transfer: {len(names)} Bandai-Namco test clips, keys every {args.every} ({platform.machine()})")
    for col in ("rig", "twtr / slerp position error", "difference to Bandai-Namco", "round trip max deg"):
        table.add_column(col, justify="right")
    out = {}
    for rig, e in errors.items():
        e = np.array(e)
        ratio = float(e[:, 0].sum() / e[:, 1].sum())
        trip = max(trips[rig]) if rig in trips else 0.0
        out[rig] = {"ratio": ratio, "difference": ratio - base_ratio, "round_trip_deg": trip}
        table.add_row(rig, f"{ratio:.3f}", f"{ratio - base_ratio:+.3f}", "-" if rig not in trips else f"{trip:.2e}")
    Console().print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
