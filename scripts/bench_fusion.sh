#!/usr/bin/env bash
# Fusion benchmark: our TSDF integration + marching cubes (bench_fusion) against Open3D 0.16's
# ScalableTSDFVolume (bench/open3d_fusion.py, Debian's python3-open3d, CPU) on the same frames and
# settings: 2 cm voxels, 8 cm truncation, 4 m max depth, colour on. Prints both sides and the ratios,
# and checks that the two meshes are within half a voxel (symmetric mean surface distance).
#
# Both sides use two threads. Open3D runs twice, with OpenMP's default (spinning) wait and with
# OMP_WAIT_POLICY=PASSIVE, and its faster run is the anchor: spinning is Open3D's best on an idle
# machine (8.4 against 14.3 ms/frame here), passive waiting its best under load, where spinning
# threads steal cores. Run it under `flock /work/team/bench.lock` on the shared machine.
#
# usage: scripts/bench_fusion.sh [BUILD_DIR] [DATASET_DIR] [OUT_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
dataset="${2:-$here/../shared/data/rgbd/sevenscenes_1000}"
out="${3:-$(mktemp -d /tmp/bench_fusion.XXXXXX)}"
driver="$build/bench/bench_fusion"
[[ -x "$driver" ]] || { echo "bench_fusion not built in $build (cmake --build $build --target bench_fusion)" >&2; exit 1; }
[[ -f "$dataset/dataset.yaml" ]] || { echo "no dataset at $dataset" >&2; exit 1; }
mkdir -p "$out"

# Before each side, wait (at most 3 minutes) for the 1-minute load to fall below 1: a side's own
# two threads leave it near 1.5 for a minute afterwards (Open3D's two runs take about a minute),
# which says nothing about other jobs. A load that stays above 1 is other jobs: it is recorded
# below and the report says NOT AN IDLE RUN.
wait_for_quiet() {
  local waited=0
  while awk "BEGIN { exit !($(cut -d' ' -f1 /proc/loadavg) >= 1.0) }" && ((waited < 180)); do
    sleep 5
    waited=$((waited + 5))
  done
  echo "== waited ${waited} s for a 1-minute load below 1"
}

wait_for_quiet
echo "== $(date -u '+%F %T UTC'), load: $(cut -d' ' -f1-3 /proc/loadavg)"
load_open3d=$(cut -d' ' -f1 /proc/loadavg)
for policy in ACTIVE PASSIVE; do
  echo "== Open3D 0.16 ScalableTSDFVolume (CPU, 2 OpenMP threads, $policy wait) on $dataset"
  mkdir -p "$out/open3d_$policy"
  OMP_WAIT_POLICY=$policy OMP_NUM_THREADS=2 /usr/bin/python3 "$here/bench/open3d_fusion.py" \
    "$dataset" "$out/open3d_$policy" > "$out/open3d_$policy/log"
  echo "   integration $(sed -n 's/.*"integrate_ms_per_frame": \([0-9.]*\).*/\1/p' \
    "$out/open3d_$policy/open3d.json") ms/frame"
done
best=$(/usr/bin/python3 -c 'import json,sys; print(min(sys.argv[1:], key=lambda d: json.load(open(d+"/open3d.json"))["integrate_ms_per_frame"]))' \
  "$out/open3d_ACTIVE" "$out/open3d_PASSIVE")
echo "== anchor: the faster Open3D run, $best"
cp "$best/open3d.json" "$out/open3d.json"
cp "$best/open3d.ply" "$out/open3d.ply"
wait_for_quiet
echo "== load: $(cut -d' ' -f1-3 /proc/loadavg)"
load_ours=$(cut -d' ' -f1 /proc/loadavg)
echo "== multimesh (TBB, 2 threads) on $dataset"
"$driver" "$dataset" "$out" --compare "$out/open3d.ply" > "$out/ours.log"
echo "== load: $(cut -d' ' -f1-3 /proc/loadavg)"

/usr/bin/python3 - "$out/ours.json" "$out/open3d.json" "$load_open3d" "$load_ours" <<'PY'
import json, sys
ours, o3d = (json.load(open(p)) for p in sys.argv[1:3])
rows = [("frames", "frames", None),
        ("integration, ms/frame (mean)", "integrate_ms_per_frame", "lower"),
        ("integration, ms/frame (median)", "integrate_ms_median", "lower"),
        ("integration, CPU ms/frame (all threads)", "integrate_cpu_ms_per_frame", "lower"),
        ("marching cubes, s", "mesh_seconds", "lower"),
        ("marching cubes, CPU s (all threads)", "mesh_cpu_seconds", "lower"),
        ("peak memory (RSS), MB", "peak_rss_mb", "lower"),
        ("mesh vertices", "vertices", None),
        ("mesh triangles", "triangles", None)]
import os
load = os.getloadavg()[0]
print(f"load average during the report: {load:.1f} on {os.cpu_count()} cores "
      "(wall-clock ratios are only meaningful on an idle machine)")
print(f"{'':42s}{'multimesh':>12s}{'Open3D':>12s}{'Open3D/ours':>14s}")
for label, key, _ in rows:
    a, b = ours[key], o3d[key]
    ratio = b / a if a else float("nan")
    print(f"{label:42s}{a:12.3f}{b:12.3f}{ratio:14.2f}" if isinstance(a, float) else
          f"{label:42s}{a:12d}{b:12d}{ratio:14.2f}")
d = ours["symmetric_mean_distance"]
print(f"symmetric mean surface distance ours<->Open3D: {1000*d:.2f} mm "
      f"(ours->O3D {1000*ours['distance_to_other_mean']:.2f} mm, "
      f"O3D->ours {1000*ours['distance_from_other_mean']:.2f} mm; half a voxel = 10 mm)")
speed = o3d["integrate_ms_per_frame"] / ours["integrate_ms_per_frame"]
median_speed = o3d["integrate_ms_median"] / ours["integrate_ms_median"]
print(f"integration speed-up: mean {speed:.2f}x, median {median_speed:.2f}x")
mc = o3d["mesh_seconds"] / ours["mesh_seconds"]
mem = ours["peak_rss_mb"] <= o3d["peak_rss_mb"]
ok = speed >= 3 and mc >= 2 and mem and d <= 0.01
print(f"targets: integration >= 3x ({speed:.2f}x), marching cubes >= 2x ({mc:.2f}x), "
      f"peak memory no higher ({'yes' if mem else 'no'}), distance <= 10 mm ({1000*d:.2f} mm): "
      f"{'MET' if ok else 'NOT MET'}")
loads = [float(v) for v in sys.argv[3:5]]
if max(loads) > 1.0:
    # Either side may have shared the cores with other jobs: the ratio then measures the machine.
    print(f"NOT AN IDLE RUN: 1-minute load {loads[0]:.2f} before Open3D, {loads[1]:.2f} before ours "
          "(above 1 on 2 cores): the ratios and the verdict are no evidence for the targets")
PY
echo "outputs in $out"
