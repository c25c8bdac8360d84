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
mkdir -p "$work/apt/lists/partial" "$work/apt/sources.list.d"
# The machine's own archives, as source archives: every `deb` line of its one-line lists becomes a
# `deb-src` line, every deb822 stanza of type `deb` a stanza of type `deb-src`, options and keys kept.
# Only this copy is read (the machine's apt configuration is left as it is), and it names no host
# of its own: CI machines reach Debian only as their apt is configured.
eval "$(apt-config shell source_list Dir::Etc::sourcelist/f source_parts Dir::Etc::sourceparts/d)"
one_line_lists=("$source_list" "$source_parts"*.list)
deb822_lists=("$source_parts"*.sources)
for list in "${one_line_lists[@]}"; do
  if [[ -f $list ]]; then sed -n 's/^[[:space:]]*deb[[:space:]]/deb-src /p' "$list"; fi
done >"$work/apt/sources.list.d/machine.list"
for list in "${deb822_lists[@]}"; do
  if [[ -f $list ]]; then awk '
    function flush() { if (is_deb) printf "%s\n", stanza; stanza = ""; is_deb = 0 }
    /^[[:space:]]*$/ { flush(); next }
    tolower($1) == "types:" {
      for (i = 2; i <= NF; ++i) if ($i == "deb") is_deb = 1
      stanza = stanza "Types: deb-src\n"; next
    }
    { stanza = stanza $0 "\n" }
    END { flush() }' "$list"; fi
done >"$work/apt/sources.list.d/machine.sources"
if [[ ! -s $work/apt/sources.list.d/machine.list && ! -s $work/apt/sources.list.d/machine.sources ]]; then
  echo "tsan_tbb: no deb archive in this machine's apt sources ($source_list, $source_parts)" >&2
  exit 1
fi
: >"$work/apt/sources.list"
apt_options=(-o "Dir::Etc::SourceList=$work/apt/sources.list"
  -o "Dir::Etc::SourceParts=$work/apt/sources.list.d"
  -o "Dir::State::Lists=$work/apt/lists" -o APT::Sandbox::User=root)
echo "tsan_tbb: fetching onetbb $version source" >&2
# An archive of the machine's that publishes no sources fails here; the others are enough if
# one of them has onetbb, and `apt-get source` says so if none has.
apt-get "${apt_options[@]}" update -qq >&2 ||
  echo "tsan_tbb: some of the machine's archives have no sources; trying the others" >&2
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
