#!/usr/bin/env bash
# Fusion benchmark suite: on each of four scenes, our TSDF integration + marching cubes against
# Open3D 0.16's ScalableTSDFVolume (bench/open3d_fusion.py, Debian's python3-open3d, CPU) on the
# same frames and settings, side by side in one run:
#   sevenscenes  real 7-Scenes frames (../shared/data/rgbd/sevenscenes_1000), 2 cm / 8 cm / 4 m
#   synth        `multimesh synth` at its defaults (robot a), 2 cm / 8 cm / 4 m
#   far          `multimesh synth --scene far` (a hall seen from 3-8 m, thin structures, 640x480),
#                2 cm / 8 cm / 9 m
#   close        `multimesh synth --scene close` (a table top seen from 0.3-1 m, 640x480),
#                1 cm / 4 cm / 1.2 m
# (voxel / truncation / maximum depth; minimum depth 0 on both sides, colour on).
#
# Per scene: Open3D (2 OpenMP threads, once spinning and once passive, the faster is the anchor),
# then ours (bench_fusion, TBB pinned to 2 threads) with bound_behind_band on and off, then
# `multimesh map` end to end as a user runs it (2 cores), each after waiting for a quiet machine.
# The synthetic datasets are generated here (OUT_DIR/data), never committed.
# bench/fusion_suite_report.py prints the tables, ratios and verdicts. Run it under
# `flock` on a lock file shared by every benchmark of the machine.
#
# OPEN3D_WAIT_POLICIES=PASSIVE skips the spinning run (on a loaded machine it only measures the
# contention).
#
# usage: [BENCH_MAX_WAIT=S] [SHARED_DIR=DIR] [OPEN3D_WAIT_POLICIES=...] scripts/bench_fusion.sh [BUILD_DIR] [OUT_DIR] [SCENE...]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$here/build}" && pwd)"
out="${2:-$(mktemp -d "${TMPDIR:-/tmp}"/bench_fusion.XXXXXX)}"
shift $(($# < 2 ? $# : 2))
scenes=("$@")
((${#scenes[@]})) || scenes=(sevenscenes synth far close)
driver="$build/bench/bench_fusion"
multimesh="$build/app/multimesh"
for exe in "$driver" "$multimesh"; do
  [[ -x "$exe" ]] || { echo "$exe not built (cmake --build $build --target bench_fusion multimesh)" >&2; exit 1; }
done
mkdir -p "$out/data"

# Before each side, wait (at most BENCH_MAX_WAIT seconds, 180 by default) for the 1-minute load to
# fall below 1: a side's own two threads leave it near 1.5 for a minute afterwards, which says
# nothing about other jobs. The load before each side is recorded; the report flags sides that
# started above 1.
max_wait="${BENCH_MAX_WAIT:-180}"
wait_for_quiet() {
  local waited=0
  while awk "BEGIN { exit !($(cut -d' ' -f1 /proc/loadavg) >= 1.0) }" && ((waited < max_wait)); do
    sleep 5
    waited=$((waited + 5))
  done
  cut -d' ' -f1 /proc/loadavg
}

dataset_of() {
  case "$1" in
    sevenscenes) echo "${SHARED_DIR:-$here/../shared}/data/rgbd/sevenscenes_1000" ;;
    *) echo "$out/data/$1" ;;
  esac
}

settings_of() {  # voxel truncation max_depth
  case "$1" in
    far) echo "0.02 0.08 9.0" ;;
    close) echo "0.01 0.04 1.2" ;;
    *) echo "0.02 0.08 4.0" ;;
  esac
}

make_dataset() {
  local scene=$1 dir
  dir=$(dataset_of "$scene")
  [[ -f "$dir/dataset.yaml" ]] && return 0
  case "$scene" in
    sevenscenes) echo "no dataset at $dir" >&2; exit 1 ;;
    synth) "$multimesh" synth "$dir" --robots 1 ;;  # robot a of the 3-robot default, identical
    far | close) "$multimesh" synth "$dir" --robots 1 --scene "$scene" --width 640 --height 480 ;;
  esac > "$out/data/$scene.log" 2>&1
}

run_scene() {
  local scene=$1 dataset dir voxel trunc depth truth=()
  dataset=$(dataset_of "$scene")
  dir="$out/$scene"
  read -r voxel trunc depth <<< "$(settings_of "$scene")"
  mkdir -p "$dir"
  [[ -f "$dataset/gt_mesh.ply" ]] && truth=(--truth "$dataset/gt_mesh.ply")
  local size=(--voxel "$voxel" --trunc "$trunc" --max-depth "$depth")
  echo "== $scene: $dataset, voxel $voxel m, truncation $trunc m, depth (0, $depth] m"
  echo "load_open3d $(wait_for_quiet)" > "$dir/loads"
  for policy in ${OPEN3D_WAIT_POLICIES:-ACTIVE PASSIVE}; do
    mkdir -p "$dir/open3d_$policy"
    OMP_WAIT_POLICY=$policy OMP_NUM_THREADS=2 /usr/bin/python3 "$here/bench/open3d_fusion.py" \
      "$dataset" "$dir/open3d_$policy" "${size[@]}" > "$dir/open3d_$policy/log"
  done
  for bound in on off; do
    local flags=()
    [[ $bound == off ]] && flags=(--no-behind-bound)
    echo "load_ours_bound_$bound $(wait_for_quiet)" >> "$dir/loads"
    "$driver" "$dataset" "$dir/ours_bound_$bound" "${size[@]}" --threads 2 "${flags[@]}" \
      --compare "$(/usr/bin/python3 "$here/bench/fusion_suite_report.py" --anchor "$dir")" \
      "${truth[@]}" > "$dir/ours_bound_$bound.log"
  done
  echo "load_map $(wait_for_quiet)" >> "$dir/loads"
  # Every dataset here has one robot (the synthetic ones are made with --robots 1).
  /usr/bin/time -f "%e %M %U %S" -o "$dir/map_time" "$multimesh" map "$dataset" -o "$dir/map" \
    "${size[@]}" --min-depth 0 > "$dir/map.log" 2>&1
  echo "load_end $(cut -d' ' -f1 /proc/loadavg)" >> "$dir/loads"
}

echo "== $(date -u '+%F %T UTC'), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), commit $(git -C "$here" rev-parse --short HEAD)"
for scene in "${scenes[@]}"; do
  make_dataset "$scene"
  run_scene "$scene"
done
/usr/bin/python3 "$here/bench/fusion_suite_report.py" "$out" "${scenes[@]}"
echo "outputs in $out"
