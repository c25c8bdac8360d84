#!/usr/bin/env bash
# Loop-detection benchmark (bench/bench_loops.cpp) on two datasets: the synthetic
# default (`multimesh synth`) and 7-Scenes split into 3 robots with odometry and closures left out
# (`multimesh split --no-odometry --no-closures`). Both are made in a temporary folder and removed.
# On 7-Scenes, whose poses are KinectFusion's, bench/closure_yardstick.py then judges the closures
# `multimesh loops` writes both by those poses and by the depth images' own registration.
# usage: scripts/bench_loops.sh [BUILD_DIR] [SEVENSCENES_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
sevenscenes="${2:-$here/../shared/data/rgbd/sevenscenes_1000}"
for tool in app/multimesh bench/bench_loops; do
  [[ -x "$build/$tool" ]] || { echo "$tool not built in $build" >&2; exit 1; }
done
work="$(mktemp -d "${TMPDIR:-/tmp}"/bench_loops.XXXXXX)"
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
  echo "== the same split through multimesh odometry and loops, its closures against the depth"
  "$build/app/multimesh" odometry "$work/7scenes" -o "$work/7scenes_odometry" >/dev/null 2>&1
  "$build/app/multimesh" loops "$work/7scenes" -o "$work/7scenes_closures.txt" \
    --odometry "$work/7scenes_odometry" >/dev/null 2>&1
  (cd "$here/bench" && OMP_NUM_THREADS=2 /usr/bin/python3 closure_yardstick.py "$work/7scenes" \
    "$work/7scenes_closures.txt")
else
  echo "== no 7-Scenes at $sevenscenes: skipped"
fi
