#!/usr/bin/env bash
# Faults a long mapping run must survive (docs/reliability.md):
#  1. `multimesh run` and `multimesh map` SIGKILLed at FAULT_KILLS moments spread evenly over an
#     uninterrupted run's measured time: after each kill every file in OUT is whole and valid
#     (scripts/check_outputs.py) or absent; then a rerun into the same OUT (`run --resume`, which
#     reuses the stages the killed runs stored) succeeds, leaves no temporary behind and writes the
#     same files, byte for byte, as the uninterrupted run (the meshes, for `map`).
#  2. A full disk (`ulimit -f`) and an unwritable OUT: exit code 3, a message naming the file, no
#     partial file.
#  3. One rank of `mpirun -n 3 multimesh pgo --mpi` SIGKILLed mid-solve: the whole run ends with a
#     non-zero exit, mpirun names the rank, and no output file (nor a temporary) is left.
#  4. One rank of `mpirun -n 3 multimesh run --mpi` SIGKILLed while it tracks its robot: the run
#     ends with a non-zero exit naming the rank, every file left in OUT is whole, and a rerun on 2
#     ranks with --resume writes the files of the uninterrupted run of one process, byte for byte.
# usage: scripts/fault_test.sh [BUILD_DIR]    FAULT_KILLS=20 FAULT_FRAMES=24 by default
set -uo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="$(cd "${1:-$here/build}" && pwd)"
mm="$build/app/multimesh"
check="python3 $here/scripts/check_outputs.py"
kills=${FAULT_KILLS:-20}
frames=${FAULT_FRAMES:-24}
work="$(mktemp -d)"
trap 'chmod -R u+w "$work" 2>/dev/null; rm -rf "$work"' EXIT
chmod 755 "$work"  # readable by the unprivileged user of the unwritable-OUT case
failures=0

fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}

now_ms() { date +%s%3N; }

"$mm" synth "$work/data" --robots 2 --frames "$frames" --width 160 --height 120 >"$work/synth.log" 2>&1 ||
  { cat "$work/synth.log"; exit 1; }

# The command line of `cmd` writing into OUT (from DATA, the small set by default). 4 cm voxels and small overviews keep a run to seconds
# while every writer (meshes, renders, trajectories, g2o, reports) still runs.
command_of() {
  local cmd=$1 out=$2 data=${3:-$work/data}
  case $cmd in
    run)
      echo "$mm run $data -o $out --voxel 0.04 --truncation 0.12" \
        "--set render.overview_width=256 --set render.overview_height=192" \
        "--set evaluation.sample_spacing=0.04"
      ;;
    map) echo "$mm map $work/data -o $out --voxel 0.04 --trunc 0.12" ;;
  esac
}

# The meshes of a finished run, for comparison with the uninterrupted one.
meshes_of() { (cd "$1" && find . -name '*.ply' -o -name '*.obj' | sort); }
# Every file of a finished run but report.json (its timings differ from run to run) and the page
# made from it, report.html (which shows them, and the output folder's path).
files_of() { (cd "$1" && find . -type f ! -name report.json ! -name report.html | sort); }
# Two files the same byte for byte, or, for odometry_stats.json (whose robots carry the seconds
# their tracking took), the same JSON but for those seconds.
same_output() {
  local a=$1 b=$2
  if [[ $(basename "$a") != odometry_stats.json ]]; then
    cmp -s "$a" "$b"
    return
  fi
  python3 - "$a" "$b" <<'PY'
import json, sys
def untimed(path):
    stats = json.load(open(path))
    for robot in stats.get("robots", []):
        robot.pop("seconds", None)
    return stats
sys.exit(0 if untimed(sys.argv[1]) == untimed(sys.argv[2]) else 1)
PY
}

# Starts `cmd` into OUT and SIGKILLs it as soon as its log shows `line` (or fails if it never does).
kill_at_log_line() {
  local cmd=$1 out=$2 line=$3 log="$work/$1-kill-at-line.log"
  $(command_of "$cmd" "$out") >"$log" 2>&1 &
  local pid=$!
  while kill -0 "$pid" 2>/dev/null && ! grep -q "$line" "$log"; do sleep 0.01; done
  kill -KILL "$pid" 2>/dev/null
  { wait "$pid"; } 2>/dev/null
  grep -q "$line" "$log" || fail "$cmd: its log never showed '$line'"
  echo "== $cmd: killed when its log showed '$line'; $(find "$out/stages" -name '*.json' 2>/dev/null | wc -l) stored stage files"
}

kill_test() {
  local cmd=$1 ref="$work/$1-ref" out="$work/$1-out"
  local start end duration
  start=$(now_ms)
  $(command_of "$cmd" "$ref") >"$work/$cmd-ref.log" 2>&1 || { fail "$cmd: uninterrupted run failed"; return; }
  end=$(now_ms)
  duration=$((end - start))
  $check "$ref" >"$work/$cmd-ref.check" || { cat "$work/$cmd-ref.check"; fail "$cmd: the uninterrupted run's outputs do not check"; }
  echo "== $cmd: uninterrupted run ${duration} ms; $kills kills spread over it (load: $(cut -d' ' -f1-3 /proc/loadavg))"
  printf '%5s %9s %7s  %s\n' kill "at ms" status "check"
  local k
  for ((k = 1; k <= kills; k++)); do
    local at=$((duration * (2 * k - 1) / (2 * kills)))
    $(command_of "$cmd" "$out") >"$work/$cmd-kill.log" 2>&1 &
    local pid=$!
    sleep "$(printf '%d.%03d' $((at / 1000)) $((at % 1000)))"
    kill -KILL "$pid" 2>/dev/null
    local status=0
    { wait "$pid"; } 2>/dev/null || status=$?
    local result
    if result=$($check "$out" --allow-temporaries 2>&1); then
      printf '%5d %9d %7d  %s\n' "$k" "$at" "$status" "${result##*$'\n'}"
    else
      printf '%5d %9d %7d  %s\n' "$k" "$at" "$status" "BROKEN"
      echo "$result"
      fail "$cmd: kill $k at $at ms left a broken file"
    fi
  done
  local resume="" compared
  if [[ $cmd == run ]]; then
    resume="--resume"
    kill_at_log_line "$cmd" "$out" "stage merge"  # every fusion stored, nothing merged yet
  fi
  start=$(now_ms)
  $(command_of "$cmd" "$out") $resume >"$work/$cmd-rerun.log" 2>&1 || { cat "$work/$cmd-rerun.log"; fail "$cmd: rerun after the kills failed"; }
  end=$(now_ms)
  $check "$out" || fail "$cmd: the rerun's outputs do not check (or a temporary was left)"
  if [[ -n $resume ]]; then
    echo "== $cmd $resume after the kills: $((end - start)) ms against ${duration} ms uninterrupted;" \
      "$(grep -c ' reused from ' "$work/$cmd-rerun.log") stored stages reused"
    compared=$(files_of "$ref")  # everything but report.json's timings and the page of them
  else
    compared=$(meshes_of "$ref")
  fi
  local file
  for file in $compared; do
    same_output "$ref/$file" "$out/$file" || fail "$cmd: rerun's $file differs from the uninterrupted run's"
  done
  [[ $(files_of "$out") == $(files_of "$ref") ]] || fail "$cmd: the rerun wrote other files than the uninterrupted run"
}

# Runs `cmd` into OUT expecting exit 3 and a message naming `expect_in_message`.
expect_output_error() {
  local what=$1 out=$2 expect_in_message=$3
  shift 3
  local status=0
  "$@" >"$work/error.log" 2>&1 || status=$?
  if [[ $status -ne 3 ]]; then
    tail -5 "$work/error.log"
    fail "$what: exit $status, expected 3"
  elif ! grep -q -- "$expect_in_message" "$work/error.log"; then
    tail -5 "$work/error.log"
    fail "$what: the message does not name $expect_in_message"
  else
    echo "$what: exit 3: $(grep -m1 'cannot write' "$work/error.log" | cut -c1-160)"
  fi
  if [[ -d $out ]]; then $check "$out" >/dev/null || { $check "$out"; fail "$what: left a partial file"; }; fi
}

disk_and_permission_tests() {
  local cmd
  for cmd in run map; do
    # 64 KiB per file: the small files fit, the first mesh does not. SIGXFSZ is ignored by
    # multimesh, so the write fails with EFBIG instead of killing the process.
    expect_output_error "$cmd, full disk (ulimit -f 64)" "$work/$cmd-full" "$work/$cmd-full/" \
      bash -c "ulimit -f 64; exec $(command_of "$cmd" "$work/$cmd-full")"
    mkdir -p "$work/$cmd-tmpfs"
    if mount -t tmpfs -o size=256k tmpfs "$work/$cmd-tmpfs" 2>/dev/null; then
      expect_output_error "$cmd, full 256 KiB tmpfs" "$work/$cmd-tmpfs" "$work/$cmd-tmpfs/" \
        $(command_of "$cmd" "$work/$cmd-tmpfs")
      umount "$work/$cmd-tmpfs"
    else
      echo "$cmd, full tmpfs: skipped (mounting is not allowed here)"
    fi
    touch "$work/a-file"
    expect_output_error "$cmd, OUT below a file" "$work/a-file/out" "$work/a-file" \
      $(command_of "$cmd" "$work/a-file/out")
    mkdir -p "$work/$cmd-readonly"
    chmod 555 "$work/$cmd-readonly"
    if [[ $(id -u) -eq 0 ]]; then
      # root writes anywhere: the unwritable folder is tried as the unprivileged user `nobody`.
      expect_output_error "$cmd, read-only OUT" "$work/$cmd-readonly" "$work/$cmd-readonly" \
        setpriv --reuid=65534 --regid=65534 --clear-groups $(command_of "$cmd" "$work/$cmd-readonly")
    else
      expect_output_error "$cmd, read-only OUT" "$work/$cmd-readonly" "$work/$cmd-readonly" \
        $(command_of "$cmd" "$work/$cmd-readonly")
    fi
  done
}

# The 49-robot grid of ../shared/data (about 20-60 s on 3 ranks): rank 2 is killed 3 s in.
# The pid of rank `rank` among the processes whose command line holds `pattern`; empty if it does
# not start within 10 s.
pid_of_rank() {
  local pattern=$1 rank=$2 pid
  for _ in $(seq 1 100); do
    for pid in $(pgrep -f "$pattern" || true); do
      if tr '\0' '\n' <"/proc/$pid/environ" 2>/dev/null | grep -qx "OMPI_COMM_WORLD_RANK=$rank"; then
        echo "$pid"
        return
      fi
    done
    sleep 0.1
  done
}

rank_kill_test() {
  local set="$here/../shared/data/pose_graphs/multi_robot/blocks_world/49robots"
  if [[ ! -d $set ]] || ! command -v mpirun >/dev/null; then
    [[ ${CI:-} == true ]] && fail "rank kill: needs ../shared/data and mpirun under CI"
    echo "fault_test: rank kill skipped (no ../shared/data or no mpirun)"
    return
  fi
  local out="$work/ranks"
  mkdir -p "$out"
  mpirun --allow-run-as-root --oversubscribe -n 3 "$mm" pgo $(ls "$set"/[0-9]*.g2o) \
    -o "$out/optimised.g2o" --stats "$out/stats.json" --mpi >"$work/ranks.log" 2>&1 &
  local launcher=$! victim
  victim=$(pid_of_rank "$mm pgo" 2)
  [[ -n $victim ]] || { fail "rank kill: rank 2 never started"; wait "$launcher"; return; }
  sleep 3
  kill -9 "$victim"
  wait "$launcher"
  local code=$?
  ((code != 0)) || fail "rank kill: mpirun exited 0 after rank 2 was killed"
  grep -q "rank 2" "$work/ranks.log" || fail "rank kill: the message does not name rank 2"
  [[ -z $(ls -A "$out") ]] || fail "rank kill: files left in OUT: $(ls -A "$out")"
}

run_rank_kill_test() {
  if ! command -v mpirun >/dev/null; then
    [[ ${CI:-} == true ]] && fail "run rank kill: needs mpirun under CI"
    echo "fault_test: run rank kill skipped (no mpirun)"
    return
  fi
  # Three robots, one a rank, long enough (90 frames) that rank 2 is still tracking when killed.
  local data="$work/data-ranks" ref="$work/run-ranks-ref" out="$work/run-ranks"
  local log="$work/run-ranks.log" mpirun_n="mpirun --allow-run-as-root --oversubscribe -n"
  "$mm" synth "$data" --robots 3 --frames 90 --width 160 --height 120 >"$work/synth-ranks.log" 2>&1 ||
    { fail "run rank kill: synth failed"; return; }
  $(command_of run "$ref" "$data") >"$work/run-ranks-ref.log" 2>&1 ||
    { fail "run rank kill: the uninterrupted run failed"; return; }
  $mpirun_n 3 $(command_of run "$out" "$data") --mpi >"$log" 2>&1 &
  local launcher=$!
  local victim
  victim=$(pid_of_rank "$mm run $data -o $out" 2)
  [[ -n $victim ]] || { fail "run rank kill: rank 2 never started"; wait "$launcher"; return; }
  while kill -0 "$victim" 2>/dev/null && ! grep -q "\[rank 2\] stage odometry" "$log"; do sleep 0.01; done
  kill -9 "$victim" || fail "run rank kill: rank 2 ended before it could be killed"
  wait "$launcher"
  local code=$?
  ((code != 0)) || fail "run rank kill: mpirun exited 0 after rank 2 was killed"
  grep -q "rank 2" "$log" || fail "run rank kill: the message does not name rank 2"
  $check "$out" --allow-temporaries >"$work/run-ranks.check" 2>&1 ||
    { cat "$work/run-ranks.check"; fail "run rank kill: a broken file was left in OUT"; }
  echo "== run --mpi: rank 2 killed while tracking (exit $code); rerun on 2 ranks with --resume"
  $mpirun_n 2 $(command_of run "$out" "$data") --mpi --resume >"$work/run-ranks-rerun.log" 2>&1 ||
    { tail -20 "$work/run-ranks-rerun.log"; fail "run rank kill: the rerun on 2 ranks failed"; return; }
  $check "$out" || fail "run rank kill: the rerun's outputs do not check (or a temporary was left)"
  echo "   the rerun reused $(grep -c ' reused from ' "$work/run-ranks-rerun.log") stored stages"
  local file
  for file in $(files_of "$ref"); do
    same_output "$ref/$file" "$out/$file" ||
      fail "run rank kill: the rerun's $file differs from the uninterrupted run's"
  done
  [[ $(files_of "$out") == $(files_of "$ref") ]] ||
    fail "run rank kill: the rerun wrote other files than the uninterrupted run"
}

kill_test run
run_rank_kill_test
kill_test map
disk_and_permission_tests
rank_kill_test
if ((failures > 0)); then
  echo "fault_test: $failures failure(s)"
  exit 1
fi
echo "fault_test: all kills left whole files, reruns succeeded, full disk and unwritable OUT gave" \
  "exit 3, a killed rank ended its run"
