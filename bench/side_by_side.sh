#!/usr/bin/env bash
# Runs one Google Benchmark filter with this checkout's benchmark program and with the one of an
# earlier commit, one after the other in the same run (the machine's load drifts; compare only
# figures from one invocation). The earlier commit is built in a git worktree under
# build/side_by_side/<commit>[-<program>].
#   bench/side_by_side.sh <commit> '<benchmark filter>' [program] ['<filter for the earlier commit>']
# program: pipeline_bench (default; today's bench/pipeline_bench.cc is built in both trees, since
# the benchmarks call the same public functions and so report the same counters) or
# dage_net_bench (each tree's own source and libtorch; its variants are numbered per commit, so
# the earlier commit may take its own filter).
# e.g. bench/side_by_side.sh a509848 'PatchMatchPerFrame'
#      bench/side_by_side.sh 1880cd7 'Forward/4/1200/2' dage_net_bench 'Forward/4/1200/1'
set -euo pipefail
commit=${1:?usage: bench/side_by_side.sh <commit> <filter> [program] [earlier filter]}
filter=${2:?usage: bench/side_by_side.sh <commit> <filter> [program] [earlier filter]}
program=${3:-pipeline_bench}
earlier_filter=${4:-$filter}
root=$(cd "$(dirname "$0")/.." && pwd)
torch=OFF
base="$root/build/side_by_side/$commit"
if [ "$program" != pipeline_bench ]; then
  torch=ON
  base="$base-$program"
fi
# The earlier tree builds in its own build/ with ccache's base directory at its root, as build.sh
# does, so objects that an earlier build of that commit left in the cache are reused.
export CCACHE_BASEDIR="$base/src" CCACHE_NOHASHDIR=1
if [ ! -f "$base/src/build/build.ninja" ]; then
  rm -rf "$base/src"
  mkdir -p "$base"
  git -C "$root" worktree add --force --detach "$base/src" "$commit" >/dev/null
  launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  cmake -S "$base/src" -B "$base/src/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDAGE_WITH_TORCH=$torch -DDAGE_SHARED_DIR="$(cd "$root/.." && pwd)/shared" "${launcher[@]}" >/dev/null
fi
# Today's benchmark source in both trees (incremental builds).
if [ "$program" = pipeline_bench ]; then cp "$root/bench/pipeline_bench.cc" "$root/bench/CMakeLists.txt" "$base/src/bench/"; fi
ninja -C "$base/src/build" "bench/$program" >/dev/null
CCACHE_BASEDIR="$root" ninja -C "$root/build" "bench/$program" >/dev/null
echo "== before: $commit"
"$base/src/build/bench/$program" --benchmark_filter="$earlier_filter"
echo "== now: $(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet || echo ' + working tree')"
"$root/build/bench/$program" --benchmark_filter="$filter"
