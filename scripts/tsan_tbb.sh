#!/usr/bin/env bash
# Builds libtbb.so.12 with ThreadSanitizer for `make test-tsan` and prints the folder that holds it
# (for LD_LIBRARY_PATH). Debian's libtbb is not instrumented: TSan cannot see the ordering that
# TBB's task hand-over and its small-object pool provide, and reports races inside libtbb between
# tasks that TBB itself orders (docs/reliability.md, "ThreadSanitizer"). TSan's rule is that every
# piece of code in the process be instrumented, so the test binaries load this build instead of
# Debian's: the same source (Debian's onetbb package, with its patches, of the installed version)
# and the same soname, so OpenVDB and Embree, linked against Debian's, load it too.
#
#   scripts/tsan_tbb.sh WORK_DIR      (the result is kept there; a second call only prints it)
set -euo pipefail
work=$(mkdir -p "${1:?usage: scripts/tsan_tbb.sh WORK_DIR}" && cd "$1" && pwd)
lib_dir=$work/lib
if [[ -e $lib_dir/libtbb.so.12 ]]; then
  echo "$lib_dir"
  exit 0
fi
version=$(dpkg-query -W -f='${Version}' libtbb-dev)
mkdir -p "$work/apt/lists/partial"
# A source list of our own: the machine's apt configuration is left as it is.
cat >"$work/apt/sources.list" <<SOURCES
deb-src http://deb.debian.org/debian bookworm main
deb-src http://deb.debian.org/debian bookworm-updates main
deb-src http://deb.debian.org/debian-security bookworm-security main
SOURCES
apt_options=(-o "Dir::Etc::SourceList=$work/apt/sources.list" -o Dir::Etc::SourceParts=/dev/null
  -o "Dir::State::Lists=$work/apt/lists" -o APT::Sandbox::User=root)
echo "tsan_tbb: fetching onetbb $version source" >&2
apt-get "${apt_options[@]}" update -qq >&2
(cd "$work" && apt-get "${apt_options[@]}" source --download-only -qq "onetbb=$version" >&2)
rm -rf "$work/src"
dpkg-source --no-check -x "$work"/onetbb_*.dsc "$work/src" >&2
echo "tsan_tbb: building libtbb with -fsanitize=thread" >&2
# TBB_STRICT off: GCC warns that TSan does not model atomic_thread_fence, and TBB's -Werror would
# stop the build there.
cmake -S "$work/src" -B "$work/build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DTBB_TEST=OFF -DTBB4PY_BUILD=OFF -DTBBMALLOC_BUILD=OFF -DTBB_STRICT=OFF \
  -DTBB_SANITIZE=thread >&2
cmake --build "$work/build" --target tbb >&2
mkdir -p "$lib_dir"
cp -P "$work"/build/*/libtbb.so.12* "$lib_dir/"
echo "$lib_dir"
