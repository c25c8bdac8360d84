#!/usr/bin/env bash
# Every benchmark, one after another, each printing our figures beside its anchor (see bench/).
# usage: scripts/bench.sh [BUILD_DIR]   (`make bench` builds first and calls this)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"

echo "### fusion: multimesh TSDF + marching cubes against Open3D 0.16 ScalableTSDFVolume"
bash "$here/scripts/bench_fusion.sh" "$build"
echo
echo "### pose-graph optimisation: SE-Sync optima, GNC under added outliers"
"$build/bench/bench_pgo"
echo
echo "### rendering: Embree ray casting and OSMesa rasterisation on a ~1M-triangle mesh"
"$build/bench/bench_render"
echo
echo "### deformation: build + optimise (eq. 11) + interpolate (eq. 12-13) on a ~1M-vertex mesh"
"$build/bench/bench_deform"
