#!/usr/bin/env bash
# Odometry benchmark: our RGB-D odometry (bench_odometry, TBB on 2 cores) against Open3D 0.16's
# hybrid RGB-D odometry (bench/open3d_odometry.py, frame to frame, default OdometryOption, 2 OpenMP
# threads) on the same frames, in one run, ours both at its tracking width (320) and at the recorded
# resolution, which Open3D tracks, each with its resolution: ms/frame, ATE RMSE and RPE (1 s) against the
# ground truth (our one metric implementation scores both trajectories), and the ratios. Datasets:
# the 1000 real 7-Scenes frames, and robot a of the synthetic default (generated here). Then the
# depth yardstick (bench/depth_yardstick.py): the same trajectories' 1 s motions against what the
# depth images register to, beside their error against the ground truth.
# Run it under `flock` on a lock file shared by every benchmark of the machine.
#
# usage: scripts/bench_odometry.sh [BUILD_DIR] [OUT_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
out="${2:-$(mktemp -d "${TMPDIR:-/tmp}"/bench_odometry.XXXXXX)}"
driver="$build/bench/bench_odometry"
cli="$build/app/multimesh"
[[ -x "$driver" ]] || { echo "bench_odometry not built in $build (cmake --build $build --target bench_odometry)" >&2; exit 1; }
[[ -x "$cli" ]] || { echo "multimesh not built in $build" >&2; exit 1; }
mkdir -p "$out"

sevenscenes="$here/../shared/data/rgbd/sevenscenes_1000"
synthetic="$out/synthetic_default"
echo "== generating the synthetic default in $synthetic"
"$cli" synth "$synthetic" > "$out/synth.log" 2>&1

bench_one() {  # name dataset robot
  local name=$1 dataset=$2 robot=$3 dir="$out/$1"
  mkdir -p "$dir"
  echo "### $name ($dataset, robot $robot)"
  echo "== $(date -u '+%F %T UTC'), load before Open3D: $(cut -d' ' -f1-3 /proc/loadavg)"
  OMP_NUM_THREADS=2 taskset -c 0,1 /usr/bin/python3 "$here/bench/open3d_odometry.py" \
    "$dataset" "$dir" --robot "$robot" > "$dir/open3d.log"
  echo "== load before ours: $(cut -d' ' -f1-3 /proc/loadavg)"
  taskset -c 0,1 "$driver" "$dataset" "$dir" --robot "$robot" \
    --compare "$dir/open3d.txt" --open3d-json "$dir/open3d.json"
  echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
  (cd "$here/bench" && OMP_NUM_THREADS=2 /usr/bin/python3 depth_yardstick.py "$dataset" \
    --robot "$robot" ours="$dir/ours.txt" Open3D="$dir/open3d.txt")
}

bench_one sevenscenes_1000 "$sevenscenes" 0
bench_one synthetic_default_a "$synthetic" a
echo "targets: ATE and RPE ours/O3D <= 0.5, ours >= 30 frames/s on 2 cores;"
echo "a 1-minute load above 2 means other jobs shared the cores: the timings are then no evidence"
echo "outputs in $out"
