#!/usr/bin/env bash
# Loop-detection benchmark (bench/bench_loops.cpp) on the two datasets of issue 11: the synthetic
# default (`multimesh synth`) and 7-Scenes split into 3 robots with odometry and closures left out
# (`multimesh split --no-odometry --no-closures`). Both are made in a temporary folder and removed.
# usage: scripts/bench_loops.sh [BUILD_DIR] [SEVENSCENES_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
sevenscenes="${2:-$here/../shared/data/rgbd/sevenscenes_1000}"
for tool in app/multimesh bench/bench_loops; do
  [[ -x "$build/$tool" ]] || { echo "$tool not built in $build" >&2; exit 1; }
done
work="$(mktemp -d /tmp/bench_loops.XXXXXX)"
trap 'rm -rf "$work"' EXIT

echo "== $(date -u '+%F %T UTC'), commit $(git -C "$here" rev-parse --short HEAD)"
"$build/app/multimesh" synth "$work/synth" >/dev/null
echo "== synthetic default (its odometry spaces the keyframes; its closures are not read)"
"$build/bench/bench_loops" "$work/synth"
if [[ -f "$sevenscenes/dataset.yaml" ]]; then
  "$build/app/multimesh" split "$sevenscenes" "$work/7scenes" --robots 3 --no-odometry \
    --no-closures >/dev/null
  echo "== 7-Scenes split into 3 robots, images and ground truth only"
  "$build/bench/bench_loops" "$work/7scenes"
else
  echo "== no 7-Scenes at $sevenscenes: skipped"
fi
