#!/usr/bin/env bash
# Complete the bundled key poses (17 keys at 3 fps, a Bandai-Namco walk turning left) into a
# 30 fps clip with the packaged TWTR model, then the same with SLERP for comparison.
set -euo pipefail
cd "$(dirname "$0")/.."
TK=${TWEENKIT:-.venv/bin/tweenkit}
mkdir -p out
$TK complete examples/walk_turn_left_keys.bvh -o out/walk_turn_left_twtr.bvh --fps 30 --method twtr --report out/walk_turn_left_twtr.json --force
$TK -q complete examples/walk_turn_left_keys.bvh -o out/walk_turn_left_slerp.bvh --fps 30 --method slerp --force
echo "wrote out/walk_turn_left_twtr.bvh and out/walk_turn_left_slerp.bvh"
