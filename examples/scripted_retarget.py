"""Scripted retargeting job: every BVH in a folder onto LaFAN1, completed, and back.

Usage: python examples/scripted_retarget.py IN_DIR OUT_DIR
"""

import sys
from pathlib import Path

import tweenkit
from tweenkit.retarget import retargeter_for

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
dst.mkdir(parents=True, exist_ok=True)
for path in sorted(src.glob("*.bvh")):
    try:
        clip = tweenkit.read(path)
        rt = retargeter_for(clip)  # detects the retarget map from the joint names
        tweenkit.write(rt.to_lafan1(clip), dst / f"{path.stem}_lafan1.bvh")
        done = tweenkit.complete_clip(clip, tweenkit.CompletionOptions(tweenkit.KeySpec(every=15), "slerp"))
        tweenkit.write(done.clip, dst / f"{path.stem}_completed.bvh")
        print(f"{path.name}: {rt.map.name} map, L2P {done.report.accuracy['l2p']:.3f}")
    except tweenkit.TweenkitError as e:
        print(f"error: {e}", file=sys.stderr)
