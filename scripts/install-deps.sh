#!/usr/bin/env bash
# Installs the Debian 12 packages multimesh builds, tests and benchmarks with. Idempotent: installs only what is
# missing, so `make test` on a ready machine costs a few dpkg queries and no network.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  libopenvdb-dev libboost-iostreams-dev libboost-dev zlib1g-dev libtbb-dev
  libceres-dev libeigen3-dev
  libassimp-dev libembree-dev libosmesa6-dev libopencv-dev
  libnanoflann-dev libyaml-cpp-dev libcli11-dev libspdlog-dev
  libgtest-dev libgmock-dev libbenchmark-dev nlohmann-json3-dev libdeflate-dev libxxhash-dev
  libpng-dev libjpeg62-turbo-dev  # data/: PNG writing and odd layouts, JPEG colour frames
  python3 python3-yaml  # scripts/check_outputs.py (make test-faults)
  chromium  # tests/test_report.cpp only: the run's page read by a headless browser
  # bag/ (multimesh import-bag): ROS 1 bags read without ROS, and the messages they hold.
  librosbag-storage-dev libsensor-msgs-dev libnav-msgs-dev libtf2-msgs-dev libgeometry-msgs-dev
  libopenmpi-dev openmpi-bin  # mpi/: a fleet over several processes (mpirun)
)
# Benchmark anchors only (Open3D, the reference we measure against); not needed to build or test.
# time: /usr/bin/time's peak memory for scripts/bench_long.sh.
bench_packages=(python3-open3d python3-numpy time)
# The readers' fuzzing (make fuzz): clang with libFuzzer and the sanitizer runtimes.
fuzz_packages=(clang libclang-rt-14-dev)
# make test-tsan: dpkg-source unpacks Debian's oneTBB source, ninja builds it (scripts/tsan_tbb.sh).
tsan_packages=(dpkg-dev ninja-build xz-utils)

want=("${packages[@]}")
case "${1:-}" in
  --bench) want+=("${bench_packages[@]}") ;;
  --fuzz) want+=("${fuzz_packages[@]}") ;;
  --tsan) want+=("${tsan_packages[@]}") ;;
esac

missing=()
for p in "${want[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO=sudo; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
