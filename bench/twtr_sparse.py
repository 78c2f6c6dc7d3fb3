"""TWTR against SLERP on whole Bandai-Namco test clips (or val clips, for diagnosis), through `complete`
(retargeting there and back).

Run: .venv/bin/python bench/twtr_sparse.py [--checkpoint PATH] [--split test|val] [--cubic]
Settings: keys every 15 and every 30 frames; and benchmark-style gaps of 30, 45, 60 and 88
frames (10 context keys, the gap, 1 target, repeated). Per clip, the report's L2P
(positions normalised by the clip's own statistics), mean joint position error (cm) and
foot sliding (cm per frame at contacts), over the generated frames; the table shows means over
the clips long enough, and how many clips' joint error is above SLERP's ("lost").
"""

from __future__ import annotations

import argparse
import json
import zipfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from tweenkit.core.keys import KeySpec
from tweenkit.formats.bvh import parse_bvh
from tweenkit.methods import get_method
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete_clip

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


SETTINGS = {
    "every 15": KeySpec(every=15),
    "every 30": KeySpec(every=30),
    "gap 30": KeySpec(context=10, gap=30),
    "gap 45": KeySpec(context=10, gap=45),
    "gap 60": KeySpec(context=10, gap=60),
    "gap 88": KeySpec(context=10, gap=88),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument(
        "--split", default="test", choices=("test", "val"), help="val: for diagnosis, the test split stays for judging"
    )
    ap.add_argument("--cubic", action="store_true", help="also the cubic curves TWTR starts from (columns 'cubic')")
    args = ap.parse_args()
    split = json.loads((SHARED / "data" / "bandai-namco-motion-2.split.json").read_text())["clips"][args.split]
    methods = {"twtr": get_method("twtr", args.checkpoint), "slerp": get_method("slerp")}
    if args.cubic:
        methods["cubic"] = get_method("cubic")
    rows: dict[str, dict[str, list]] = {s: {m: [] for m in methods} for s in SETTINGS}
    with zipfile.ZipFile(SHARED / "data" / "bandai-namco-motion-2.zip") as z:
        for name in split:
            clip = parse_bvh(z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{name}.bvh").decode(), name)
            for setting, spec in SETTINGS.items():
                if spec.gap and clip.num_frames < spec.context + spec.gap + 1:
                    continue
                for m, method in methods.items():
                    rep = complete_clip(clip, CompletionOptions(spec), method=method).report.to_json()
                    rows[setting][m].append((rep["l2p"], rep["checks"]["foot_sliding"], rep["position_error"]))
    table = Table(title=f"TWTR vs SLERP on whole Bandai-Namco {args.split} clips (means over clips)")
    for col in (
        "keys",
        "clips",
        "L2P twtr",
        "L2P slerp",
        "ratio",
        "joint error cm twtr",
        "slerp",
        "lost",
        "foot sliding twtr",
        "slerp",
        *(["L2P cubic", "joint error cm cubic", "lost to cubic"] if args.cubic else []),
    ):
        table.add_column(col, justify="right")
    out = {}
    for setting, by_m in rows.items():
        t, s = np.array(by_m["twtr"]), np.array(by_m["slerp"])
        if not len(t):
            continue
        out[setting] = {
            "clips": len(t),
            "l2p_twtr": t[:, 0].mean(),
            "l2p_slerp": s[:, 0].mean(),
            "slide_twtr": t[:, 1].mean(),
            "slide_slerp": s[:, 1].mean(),
            "error_twtr": t[:, 2].mean(),
            "error_slerp": s[:, 2].mean(),
            "clips_lost": int((t[:, 2] > s[:, 2]).sum()),
        }
        o = out[setting]
        cubic = []
        if args.cubic:
            c = np.array(by_m["cubic"])
            o.update(l2p_cubic=c[:, 0].mean(), error_cubic=c[:, 2].mean(), clips_lost_cubic=int((t[:, 2] > c[:, 2]).sum()))
            cubic = [f"{o['l2p_cubic']:.3f}", f"{o['error_cubic']:.2f}", str(o["clips_lost_cubic"])]
        table.add_row(
            setting,
            str(len(t)),
            f"{o['l2p_twtr']:.3f}",
            f"{o['l2p_slerp']:.3f}",
            f"{o['l2p_twtr'] / o['l2p_slerp']:.2f}",
            f"{o['error_twtr']:.2f}",
            f"{o['error_slerp']:.2f}",
            str(o["clips_lost"]),
            f"{o['slide_twtr']:.3f}",
            f"{o['slide_slerp']:.3f}",
            *cubic,
        )
    Console().print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
