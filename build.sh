#!/usr/bin/env bash
# Configures and builds dage in ./build (Release, Ninja, ccache when present).
set -euo pipefail
cd "$(dirname "$0")"
gen=(); command -v ninja >/dev/null && gen=(-G Ninja)
launcher=(); command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
# ccache hashes paths under the checkout relative to it, so a fresh clone elsewhere reuses the
# objects of an earlier build of the same code.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-1}"
[ -f build/CMakeCache.txt ] || cmake -S . -B build "${gen[@]}" "${launcher[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
cmake --build build -j "$(nproc)"
