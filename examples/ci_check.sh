#!/usr/bin/env bash
# An asset-pipeline step: complete a clip and fail the build if the result is off.
# Fails when tweenkit fails (exit 1 bad file, 2 bad usage) or when the report shows a key
# that moved or foot sliding above the limit. Usage: examples/ci_check.sh CLIP.bvh [MAX_SLIDE]
set -euo pipefail
clip=${1:?clip}; max_slide=${2:-2.0}
TK=${TWEENKIT:-tweenkit}
out=$(mktemp -d)
$TK -q complete "$clip" -o "$out/done.bvh" --every 10 --method slerp --report "$out/report.json"
python3 - "$out/report.json" "$max_slide" <<'PY'
import json, sys
rep = json.load(open(sys.argv[1]))  # docs/report.md: one record per clip under "clips"
problems = []
for clip in rep["clips"]:
    checks = clip["checks"]
    if checks["keyframe_error_deg"] > 1e-6:
        problems.append(f"keys moved by {checks['keyframe_error_deg']:.3g} degrees")
    if checks["foot_sliding"] > float(sys.argv[2]):
        problems.append(f"foot sliding {checks['foot_sliding']:.3g} > {sys.argv[2]}")
print("ok" if not problems else "; ".join(problems))
sys.exit(1 if problems else 0)
PY
