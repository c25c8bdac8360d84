#!/usr/bin/env bash
# Long recordings, bounded memory (docs/reliability.md, "Long recordings"): `multimesh run` at its
# built-in defaults on synthetic sequences of growing length, each under /usr/bin/time for its
# peak resident memory. Prints per run: robots x frames, wall seconds, milliseconds per frame,
# peak RSS, and the stages that took longest (report.json); then whether time grew linearly
# (seconds per frame within 1.5x of the shortest run's) and every peak stayed within 2 GB. On the
# first size it also measures `run --resume` after the run (its stored stages kept): the time a
# resumed run saves. The datasets are made in OUT_DIR and removed after each run.
#
# `synth --frames N` walks one turn of the room over N frames (a longer recording of the same
# path, slower); a size ending in p ("1x10000p") keeps the default pace of 300 frames a turn
# instead (`--laps`), so that the path, its sub-maps and its drift grow with the frames.
#
# usage: scripts/bench_long.sh [BUILD_DIR] [OUT_DIR] [ROBOTSxFRAMES[p] ...]
#        (default sizes: 1x1000 1x3000 1x10000 3x3000)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$here/build}" && pwd)"
out="${2:-$(mktemp -d "${TMPDIR:-/tmp}"/bench_long.XXXXXX)}"
shift $(($# < 2 ? $# : 2))
sizes=("$@")
((${#sizes[@]})) || sizes=(1x1000 1x3000 1x10000 3x3000)
mm="$build/app/multimesh"
[[ -x "$mm" ]] || { echo "multimesh not built in $build" >&2; exit 1; }
[[ -x /usr/bin/time ]] || { echo "needs /usr/bin/time (Debian package time)" >&2; exit 1; }
mkdir -p "$out"

# "seconds peak_kb" of one command, its output in LOG.
measure() {
  local log=$1
  shift
  /usr/bin/time -f "%e %M" -o "$log.time" "$@" >"$log" 2>&1 || { tail -20 "$log"; exit 1; }
  cat "$log.time"
}

# The three slowest stages of a report, "stage s, ...".
slowest_stages() {
  python3 -c '
import json, sys
s = json.load(open(sys.argv[1]))["seconds"]
top = sorted(((v, k) for k, v in s.items() if k != "total"), reverse=True)[:3]
print(", ".join(f"{k} {v:.0f}" for v, k in top))' "$1"
}

echo "== $(date -u '+%F %T UTC'), commit $(git -C "$here" rev-parse --short HEAD), load $(cut -d' ' -f1-3 /proc/loadavg)"
printf '%-9s %8s %9s %10s %12s  %s\n' size seconds "ms/frame" "peak RSS" "synth s" "slowest stages (s)"
first_ms=""
verdict=ok
for size in "${sizes[@]}"; do
  robots=${size%x*}
  frames=${size#*x}
  laps=()
  if [[ $frames == *p ]]; then
    frames=${frames%p}
    laps=(--laps "$(python3 -c "print(1.05 * $frames / 300)")")
  fi
  data="$out/data_$size"
  run="$out/run_$size"
  rm -rf "$data" "$run"
  read -r synth_s _ < <(measure "$out/synth_$size.log" "$mm" synth "$data" --robots "$robots" --frames "$frames" "${laps[@]}")
  keep=()
  [[ -z $first_ms ]] && keep=(--set output.keep_stages=true)
  read -r seconds peak_kb < <(measure "$out/run_$size.log" "$mm" run "$data" -o "$run" "${keep[@]}")
  total_frames=$((robots * frames))
  ms=$(python3 -c "print(f'{1000 * $seconds / $total_frames:.1f}')")
  printf '%-9s %8.1f %9s %7.2f GB %12.1f  %s\n' "$size" "$seconds" "$ms" \
    "$(python3 -c "print($peak_kb / 1048576)")" "$synth_s" "$(slowest_stages "$run/report.json")"
  python3 -c "import sys; sys.exit(0 if $peak_kb <= 2 * 1048576 else 1)" || verdict="over 2 GB at $size"
  if [[ -z $first_ms ]]; then
    first_ms=$ms
    read -r resumed _ < <(measure "$out/resume_$size.log" "$mm" run "$data" -o "$run" --resume)
    echo "          run --resume after it: ${resumed} s against ${seconds} s" \
      "($(grep -c ' reused from ' "$out/resume_$size.log") stored stages reused)"
  else
    python3 -c "import sys; sys.exit(0 if $ms <= 1.5 * $first_ms else 1)" ||
      [[ $verdict != ok ]] || verdict="not linear at $size ($ms against $first_ms ms/frame)"
  fi
  rm -rf "$data" "$run"
done
echo "verdict (peak RSS <= 2 GB, ms/frame within 1.5x of the shortest run's): $verdict"
