#!/usr/bin/env bash
# Take the bundled key poses through every format: BVH -> USD (.usdz) and glTF (.glb), each
# completed to 30 fps in its own format, then back to BVH. Outputs go to OUT_DIR (default out/).
# Usage: examples/convert_formats.sh [OUT_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-out}
TK=${TWEENKIT:-tweenkit}
mkdir -p "$out"
keys="$here/walk_turn_left_keys.bvh"
for ext in usdz glb; do
  $TK convert "$keys" -o "$out/walk_keys.$ext" --force                    # the 17 keys, as they are
  $TK complete "$out/walk_keys.$ext" -o "$out/walk_dense.$ext" --fps 30 --force --report "$out/walk_dense.$ext.json"
  $TK convert "$out/walk_dense.$ext" -o "$out/walk_dense_from_$ext.bvh" --force
done
