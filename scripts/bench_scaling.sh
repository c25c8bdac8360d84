#!/usr/bin/env bash
# What a robot costs when the fleet is spread over processes (docs/scaling.md): `multimesh run` on
# synthetic rooms of 1, 3 and 9 robots (FRAMES frames each at 320 x 240, a seed no setting was
# chosen on), once in one process (the anchor) and once over one MPI rank per robot
# (`mpirun -n N run --mpi --threads 1`). Prints per fleet size: the wall seconds of both and their
# ratio, the ranks' outputs against the one process's (every file byte for byte but the two with
# seconds in them), and per rank its peak resident memory, its processor seconds and the bytes it
# sent and received per stage (report.json's "ranks" section).
#
# The datasets and runs go into OUT_DIR (never committed). Run it on a quiet machine: over fewer
# cores than ranks the wall times measure the sharing of cores; the memory, processor seconds and
# bytes do not depend on it.
#
# usage: [FRAMES=150] [SEED=6301] scripts/bench_scaling.sh [BUILD_DIR] [OUT_DIR] [ROBOTS ...]
#        (default fleet sizes: 1 3 9)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$here/build}" && pwd)"
out="${2:-$(mktemp -d "${TMPDIR:-/tmp}"/bench_scaling.XXXXXX)}"
shift $(($# < 2 ? $# : 2))
fleets=("$@")
((${#fleets[@]})) || fleets=(1 3 9)
frames="${FRAMES:-150}"
seed="${SEED:-6301}"
mm="$build/app/multimesh"
[[ -x "$mm" ]] || { echo "multimesh not built in $build" >&2; exit 1; }
[[ -x /usr/bin/time ]] || { echo "needs /usr/bin/time (Debian package time)" >&2; exit 1; }
command -v mpirun >/dev/null || { echo "needs mpirun (Debian package openmpi-bin)" >&2; exit 1; }
mkdir -p "$out"
# The room's pace of the default 300-frame loop, whatever FRAMES is.
laps=$(python3 -c "print(1.05 * $frames / 300)")

# Every file of two runs the same, but report.json and odometry_stats.json, equal once their
# seconds (and the report's "ranks" section) are left out. Prints "same" or what differs.
compare_runs() {
  python3 - "$1" "$2" <<'PY'
import json, os, sys
a, b = sys.argv[1], sys.argv[2]
def untimed(path):
    j = json.load(open(path))
    if os.path.basename(path) == "report.json":
        for key in ("seconds", "output", "ranks"):
            j.pop(key, None)
        for r in j.get("robots", []):
            r.pop("seconds", None)
        for key in ("seconds_vocabulary", "seconds_retrieval", "seconds_verification"):
            j.get("pose_graph", {}).get("loop_detection", {}).pop(key, None)
    else:
        for r in j.get("robots", []):
            r.pop("seconds", None)
    return j
differ = []
for root, _, files in os.walk(a):
    for name in files:
        rel = os.path.relpath(os.path.join(root, name), a)
        if name == "report.html":
            continue
        other = os.path.join(b, rel)
        if not os.path.exists(other):
            differ.append(rel + " (missing)")
        elif name in ("report.json", "odometry_stats.json"):
            if untimed(os.path.join(a, rel)) != untimed(other):
                differ.append(rel)
        elif open(os.path.join(a, rel), "rb").read() != open(other, "rb").read():
            differ.append(rel)
print("same" if not differ else "DIFFER: " + ", ".join(sorted(differ)))
PY
}

# Per rank: peak RSS (MB), processor seconds, and the bytes sent and received per stage.
rank_lines() {
  local run=$1 ranks=$2
  python3 - "$run" "$ranks" <<'PY'
import json, sys
run, ranks = sys.argv[1], int(sys.argv[2])
traffic = json.load(open(run + "/report.json"))["ranks"]["traffic"] if ranks > 1 else [{}]
for r in range(ranks):
    wall, peak_kb, user, system = open(f"{run}.rank{r}.time").read().split()
    stages = ", ".join(f"{s} {t['bytes_sent'] / 1e6:.1f}/{t['bytes_received'] / 1e6:.1f}"
                       for s, t in sorted(traffic[r].items())
                       if t["bytes_sent"] or t["bytes_received"])
    print(f"    rank {r}: {int(peak_kb) / 1024:7.0f} MB, {float(user) + float(system):7.1f} s of "
          f"processor; MB sent/received: {stages or 'none'}")
PY
}

echo "== $(date -u '+%F %T UTC'), $(nproc) cores, commit $(git -C "$here" rev-parse --short HEAD)," \
  "load $(cut -d' ' -f1-3 /proc/loadavg), robots of $frames frames at 320 x 240, seed $seed"
for robots in "${fleets[@]}"; do
  data="$out/data_${robots}robots_$seed"
  if [[ ! -f $data/dataset.yaml ]]; then
    "$mm" synth "$data" --robots "$robots" --frames "$frames" --laps "$laps" --seed "$seed" \
      >"$out/synth_$robots.log" 2>&1 || { tail -5 "$out/synth_$robots.log" >&2; exit 1; }
  fi
  one="$out/one_$robots" ranks="$out/ranks_$robots"
  rm -rf "$one" "$ranks"
  /usr/bin/time -f "%e %M %U %S" -o "$one.time" "$mm" run "$data" -o "$one" --threads 1 \
    >"$one.log" 2>&1 || { tail -20 "$one.log" >&2; exit 1; }
  # Each rank under its own /usr/bin/time, so that its memory and processor time are its own.
  mpirun --allow-run-as-root --oversubscribe -n "$robots" sh -c \
    "exec /usr/bin/time -f '%e %M %U %S' -o '$ranks.rank'\$OMPI_COMM_WORLD_RANK'.time' \
     '$mm' run '$data' -o '$ranks' --mpi --threads 1" >"$ranks.log" 2>&1 ||
    { tail -20 "$ranks.log" >&2; exit 1; }
  read -r one_wall one_kb one_user one_sys <"$one.time"
  read -r ranks_wall _ <"$ranks.rank0.time"
  echo "$robots robots: one process $one_wall s, $((one_kb / 1024)) MB," \
    "$(python3 -c "print(f'{$one_user + $one_sys:.1f}')") s of processor; $robots ranks" \
    "$ranks_wall s (x$(python3 -c "print(f'{$ranks_wall / $one_wall:.2f}')")); outputs:" \
    "$(compare_runs "$one" "$ranks")"
  rank_lines "$ranks" "$robots"
done
