#!/usr/bin/env bash
# The demo on the built-in synthetic default: generate a 3-robot dataset, fuse each robot with its
# ground-truth poses and with its drifting odometry, render consistency images of both, and print
# what was written and the key figures. Usage: scripts/demo.sh path/to/multimesh [OUT_DIR]
# (`make demo` builds first and calls this). Nothing is downloaded.
set -euo pipefail

BIN=${1:?usage: scripts/demo.sh path/to/multimesh [OUT_DIR]}
OUT=${2:-demo_out}
ROBOTS=(a b c)
start=$(date +%s)

step() { printf '\n== %s\n' "$*"; }

step "1/4 synthetic dataset: 3 robots x 300 frames, 320x240, seed 1, 30% outlier loop closures"
"$BIN" synth "$OUT/dataset" --robots 3 --frames 300 --seed 1 --outlier-ratio 0.3

for poses in groundtruth odometry; do
  step "2/4 fuse every robot with its $poses poses (1 cm voxels, 4 cm truncation)"
  "$BIN" map "$OUT/dataset" -o "$OUT/map_$poses" --poses "$poses" --voxel 0.01 --trunc 0.04
done

for poses in groundtruth odometry; do
  for r in "${ROBOTS[@]}"; do
    step "3/4 consistency of robot $r's $poses map, seen from its $poses poses"
    "$BIN" render "$OUT/map_$poses/$r/mesh.ply" "$OUT/dataset" -o "$OUT/render_$poses/$r" \
      --robot "$r" --poses "$poses" --every 10
  done
done

step "4/4 summary"
figure() {  # figure FILE KEY: the value of KEY in the "overall" block of a consistency.json
  sed -n '/"overall"/,/}/p' "$1" | sed -n "s/.*\"$2\": \([-0-9.e]*\).*/\1/p"
}
printf '%-6s %-12s %28s %20s\n' robot poses "median |depth residual| mm" "within 3 cm %"
for poses in groundtruth odometry; do
  for r in "${ROBOTS[@]}"; do
    json="$OUT/render_$poses/$r/consistency.json"
    median=$(figure "$json" median_abs_depth_residual_m)
    inliers=$(figure "$json" inlier_ratio_3cm)
    awk -v r="$r" -v p="$poses" -v m="$median" -v i="$inliers" \
      'BEGIN { printf "%-6s %-12s %28.1f %20.1f\n", r, p, m * 1000, i * 100 }'
  done
done
cat <<TXT

Wrote:
  $OUT/dataset/                      synthetic dataset (dataset.yaml, robot_{a,b,c}/, gt_mesh.ply,
                                     loop_closures.txt, loop_closures_truth.txt)
  $OUT/map_{groundtruth,odometry}/   one fused mesh per robot (<id>/mesh.ply) and stats.json
  $OUT/render_{groundtruth,odometry}/<id>/frames/frame_*.png
                                     recorded colour | map rendered from the pose | depth residual
  $OUT/render_*/<id>/overview_orbit_*.png, overview_top.png   pictures of each map
  $OUT/render_*/<id>/consistency.json                          per-frame and overall figures
Done in $(($(date +%s) - start)) s.
TXT
