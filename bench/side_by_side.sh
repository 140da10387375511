#!/usr/bin/env bash
# Runs one Google Benchmark filter with this checkout's pipeline_bench and with the one of an
# earlier commit, one after the other in the same run (the machine's load drifts; compare only
# figures from one invocation). The earlier commit is built in a git worktree under
# build/side_by_side/<commit>, with today's bench/pipeline_bench.cc (the benchmarks call the same
# public functions, so both report the same counters).
#   bench/side_by_side.sh <commit> '<benchmark filter>'
# e.g. bench/side_by_side.sh a509848 'PatchMatchPerFrame'
set -euo pipefail
commit=${1:?usage: bench/side_by_side.sh <commit> <filter>}
filter=${2:?usage: bench/side_by_side.sh <commit> <filter>}
root=$(cd "$(dirname "$0")/.." && pwd)
base="$root/build/side_by_side/$commit"
if [ ! -f "$base/build/build.ninja" ]; then
  rm -rf "$base/src"
  mkdir -p "$base"
  git -C "$root" worktree add --force --detach "$base/src" "$commit" >/dev/null
  launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  cmake -S "$base/src" -B "$base/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDAGE_WITH_TORCH=OFF -DDAGE_SHARED_DIR="$(cd "$root/.." && pwd)/shared" "${launcher[@]}" >/dev/null
fi
# Today's benchmark source in both trees (incremental builds).
cp "$root/bench/pipeline_bench.cc" "$root/bench/CMakeLists.txt" "$base/src/bench/"
ninja -C "$base/build" bench/pipeline_bench >/dev/null
ninja -C "$root/build" bench/pipeline_bench >/dev/null
echo "== before: $commit"
"$base/build/bench/pipeline_bench" --benchmark_filter="$filter"
echo "== now: $(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet || echo ' + working tree')"
"$root/build/bench/pipeline_bench" --benchmark_filter="$filter"
