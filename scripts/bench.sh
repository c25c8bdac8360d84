#!/usr/bin/env bash
# Every benchmark, one after another, each printing our figures beside its anchor (see bench/).
# usage: scripts/bench.sh [BUILD_DIR]   (`make bench` builds first and calls this)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"

echo "### fusion: multimesh TSDF + marching cubes against Open3D 0.16 ScalableTSDFVolume"
bash "$here/scripts/bench_fusion.sh" "$build"
echo
echo "### pose-graph optimisation: multimesh beside a plain Ceres solve (pose_graph_3d) and Open3D 0.16, same graphs, one cost"
# One thread on every side: the pgo stage's Ceres is single-threaded, and these pin Open3D's
# OpenMP and the BLAS under CHOLMOD to one as well (read when the libraries load, hence here).
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 "$build/bench/bench_pgo"
echo
echo "### rendering: Embree packet ray caster beside a one-ray rtcIntersect1 loop and OSMesa, same mesh and poses"
"$build/bench/bench_render" --threads 2
echo
echo "### deformation beside re-integration of the same frames at the same poses (synthetic default robot)"
"$build/bench/bench_deform" --threads 2
echo
echo "### odometry: RGB-D odometry against Open3D 0.16's hybrid odometry (ATE, RPE 1 s, ms/frame)"
bash "$here/scripts/bench_odometry.sh" "$build"
echo "### loop detection: precision and recall against ground truth beside ORB + PnP RANSAC"
bash "$here/scripts/bench_loops.sh" "$build"
