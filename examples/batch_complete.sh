#!/usr/bin/env bash
# Batch conversion: complete every BVH in a folder (keys every N frames), one report per clip.
# A failed file is reported and the run goes on; the exit code is 1 if any file failed.
# Usage: examples/batch_complete.sh IN_DIR OUT_DIR [EVERY] [METHOD]
set -uo pipefail
in=${1:?input folder}; out=${2:?output folder}; every=${3:-10}; method=${4:-slerp}
TK=${TWEENKIT:-tweenkit}
mkdir -p "$out"
ok=0; failed=0
for f in "$in"/*.bvh; do
  name=$(basename "$f" .bvh)
  if $TK -q complete "$f" -o "$out/$name.bvh" --every "$every" --method "$method" --report "$out/$name.json" --force; then
    ok=$((ok + 1))
  else
    failed=$((failed + 1))
  fi
done
echo "$ok files completed, $failed failed"
[ "$failed" -eq 0 ]
