#!/usr/bin/env bash
# The demo on the built-in synthetic default: generate a 3-robot dataset (30% outlier loop
# closures), run the whole pipeline on it (`multimesh run`: per-robot fusion in the odometry frame,
# robust pose-graph optimisation, deformation, merge, renders, ground-truth figures), and print
# what was written and the key figures of report.json. Usage: scripts/demo.sh path/to/multimesh
# [OUT_DIR] (`make demo` builds first and calls this). Nothing is downloaded.
set -euo pipefail

BIN=${1:?usage: scripts/demo.sh path/to/multimesh [OUT_DIR]}
OUT=${2:-demo_out}
start=$(date +%s)

step() { printf '\n== %s\n' "$*"; }

step "1/3 synthetic dataset: 3 robots x 300 frames, 320x240, seed 1, 30% outlier loop closures"
"$BIN" synth "$OUT/dataset" --robots 3 --frames 300 --seed 1 --outlier-ratio 0.3

# 2 cm voxels keep the demo within its few minutes on 2 cores (the built-in default is 1 cm).
step "2/3 multimesh run (2 cm voxels): every stage shows its progress"
"$BIN" run "$OUT/dataset" -o "$OUT/run" --voxel 0.02 --truncation 0.08

step "summary (from $OUT/run/report.json)"
# figure KEY: the first number after "KEY": in report.json (keys below are unique in it).
figure() { sed -n "s/.*\"$1\": \([-0-9.e]*\).*/\1/p" "$OUT/run/report.json" | head -n 1; }
awk -v closures="$(figure loop_closures_used)" -v kept="$(figure inliers)" \
  -v rejected="$(figure outliers)" -v fake_kept="$(figure outliers_kept)" \
  -v ate0="$(figure ate_before_rmse_m)" -v ate1="$(figure ate_after_rmse_m)" \
  -v acc0="$(sed -n '/"mesh_before_first_true_pose"/,/}/p' "$OUT/run/report.json" |
    sed -n 's/.*"accuracy_mean_m": \([-0-9.e]*\).*/\1/p')" \
  -v acc1="$(sed -n '/"mesh_after"/,/}/p' "$OUT/run/report.json" |
    sed -n 's/.*"accuracy_mean_m": \([-0-9.e]*\).*/\1/p')" \
  -v comp="$(figure completeness_after_over_groundtruth_fusion)" \
  -v res0="$(sed -n '/"consistency_before"/,/}/p' "$OUT/run/report.json" |
    sed -n 's/.*"median_abs_depth_residual_m": \([-0-9.e]*\).*/\1/p')" \
  -v res1="$(sed -n '/"consistency_after"/,/}/p' "$OUT/run/report.json" |
    sed -n 's/.*"median_abs_depth_residual_m": \([-0-9.e]*\).*/\1/p')" \
  -v total="$(figure total)" 'BEGIN {
    printf "%-44s %10s %10s\n", "", "before", "after"
    printf "%-44s %10.1f %10.1f\n", "ATE RMSE, mm", ate0 * 1000, ate1 * 1000
    printf "%-44s %10.1f %10.1f\n", "map accuracy (mean distance to truth), mm", acc0 * 1000, acc1 * 1000
    printf "%-44s %10.1f %10.1f\n", "median |depth residual| of the renders, mm", res0 * 1000, res1 * 1000
    printf "loop closures: %d used, %d kept, %d rejected (%d outliers kept)\n", closures, kept,
      rejected, fake_kept
    printf "completeness against fusion with true poses: %.3f\n", comp
    printf "pipeline time: %.1f s\n", total
  }'
step "3/3 the same recording run raw: odometry and loop closures from its own images"
# What a user with only depth and colour images gets: RGB-D odometry per robot and loop closures
# detected across robots; the dataset's odometry and closures are not used (ground truth never is).
"$BIN" run "$OUT/dataset" -o "$OUT/run_raw" --voxel 0.02 --truncation 0.08 --odometry rgbd \
  --closures detect --no-render

cat <<TXT

Wrote:
  $OUT/dataset/                 synthetic dataset (dataset.yaml, robot_{a,b,c}/, gt_mesh.ply,
                                loop_closures.txt, loop_closures_truth.txt)
  $OUT/run/merged.ply           the corrected map, one surface per surface (--format obj|both
                                for OBJ; output.robot_meshes=true for each robot's own meshes)
  $OUT/run/trajectories/<id>.txt  optimised trajectories (TUM), pose_graph.g2o, inlier closures
  $OUT/run/consistency/*.png    recorded colour | map seen from the pose, before above after
  $OUT/run/overviews/*.png      the map before and after, coloured by robot
  $OUT/run/report.json          every figure; config.yaml the effective configuration
  $OUT/run_raw/                 the same from the images alone: odometry/<id>.txt,
                                loop_closures_detected.txt, merged.ply, report.json
Done in $(($(date +%s) - start)) s.
TXT
