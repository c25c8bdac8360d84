#!/usr/bin/env bash
# Runs every libFuzzer harness of build-fuzz/ (make fuzz) for SECONDS each and prints a table of
# harness / runs / findings. Exits 1 if any harness found a crash, hang, leak, out-of-memory or
# sanitizer report; its input is left in FUZZ_DIR/findings/<harness>/ to be fixed and kept as a
# regression case in fuzz/regressions/<harness>/ (docs/reliability.md).
#
#   scripts/fuzz.sh SECONDS [BUILD_DIR]      FUZZ_JOBS=2 runs two harnesses at a time
#   FUZZ_ONLY="ply g2o" scripts/fuzz.sh 60   only these harnesses
set -uo pipefail
cd "$(dirname "$0")/.."

seconds=${1:?usage: scripts/fuzz.sh SECONDS [BUILD_DIR]}
build=${2:-build-fuzz}
jobs=${FUZZ_JOBS:-1}
# The inputs found are kept between runs (so a long run continues from the last one's coverage)
# in the build tree, never in the source tree: fuzz/corpus/ holds only the hand-made seeds.
work=${FUZZ_DIR:-$build/fuzz-runs}
# A hang is an input that takes longer than this (seconds); on a heavily loaded machine a longer
# limit avoids reporting slowness of the machine as a hang of the reader.
timeout=${FUZZ_TIMEOUT:-1}
rss_limit_mb=${FUZZ_RSS_LIMIT_MB:-2048}
# Leaks inside third-party libraries that we cannot fix (each with its reason in the file).
export LSAN_OPTIONS="suppressions=$PWD/fuzz/lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"

harnesses=()
for binary in "$build"/fuzz/fuzz_*; do
  [[ -x $binary ]] || continue
  name=${binary##*/fuzz_}
  if [[ -n ${FUZZ_ONLY:-} && " $FUZZ_ONLY " != *" $name "* ]]; then continue; fi
  harnesses+=("$name")
done
if ((${#harnesses[@]} == 0)); then
  echo "fuzz.sh: no harnesses in $build/fuzz (run make fuzz first)" >&2
  exit 2
fi

run_one() {
  local name=$1 binary=$build/fuzz/fuzz_$1
  local corpus=$work/corpus/$name findings=$work/findings/$name log=$work/logs/$name.log
  rm -rf "$findings"  # this run's findings only: a fixed one is found again if it is not fixed
  mkdir -p "$corpus" "$findings" "$(dirname "$log")"
  local seeds=(fuzz/corpus/"$name")
  [[ -d fuzz/regressions/$name ]] && seeds+=(fuzz/regressions/"$name")
  "$binary" -max_total_time="$seconds" -timeout="$timeout" -rss_limit_mb="$rss_limit_mb" \
    -print_final_stats=1 -artifact_prefix="$findings/" "$corpus" "${seeds[@]}" >"$log" 2>&1
  echo $? >"$log.rc"
}

start=$(date +%s)
running=0
for name in "${harnesses[@]}"; do
  run_one "$name" &
  running=$((running + 1))
  if ((running >= jobs)); then
    wait -n
    running=$((running - 1))
  fi
done
wait

failed=0
printf '%-16s %12s %10s %8s  %s\n' harness runs exec/s findings "first finding"
for name in "${harnesses[@]}"; do
  log=$work/logs/$name.log
  runs=$(awk '/^stat::number_of_executed_units:/ {n = $2} END {print n}' "$log")
  rate=$(awk '/^stat::average_exec_per_sec:/ {n = $2} END {print n}' "$log")
  found=$(find "$work/findings/$name" -type f | wc -l)
  first=$(find "$work/findings/$name" -type f | head -1)
  rc=$(cat "$log.rc")
  # A non-zero exit without an artifact (the harness could not start) is a failure too.
  if ((found > 0 || rc != 0)); then failed=1; fi
  if ((rc != 0 && found == 0)); then first="exit $rc, see $log"; fi
  printf '%-16s %12s %10s %8s  %s\n' "$name" "${runs:-?}" "${rate:-?}" "$found" "${first:--}"
done
echo "fuzz.sh: ${#harnesses[@]} harnesses, ${seconds} s each, $(($(date +%s) - start)) s in all"
exit $failed
