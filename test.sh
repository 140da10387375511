#!/usr/bin/env bash
# Builds and runs the whole test suite: the GoogleTest programs (ctest in ./build), then, when
# clang with libFuzzer is present, the fuzz targets for ${DAGE_FUZZ_SECONDS:-30} s each
# (AddressSanitizer + UndefinedBehaviorSanitizer, ctest in ./build-fuzz).
set -euo pipefail
cd "$(dirname "$0")"
./build.sh
status=0
ctest --test-dir build --output-on-failure -j 2 || status=$?
if command -v clang++ >/dev/null && echo 'extern "C" int LLVMFuzzerTestOneInput(const char*, unsigned long){return 0;}' |
     clang++ -x c++ -fsanitize=fuzzer,address,undefined -o /dev/null - 2>/dev/null; then
  gen=(); command -v ninja >/dev/null && gen=(-G Ninja)
  [ -f build-fuzz/CMakeCache.txt ] || CC=clang CXX=clang++ cmake -S . -B build-fuzz "${gen[@]}" -DDAGE_FUZZ=ON \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDAGE_FUZZ_SECONDS="${DAGE_FUZZ_SECONDS:-30}"
  cmake --build build-fuzz -j "$(nproc)"
  ctest --test-dir build-fuzz --output-on-failure -j 2 || status=$?
else
  echo "test.sh: clang with libFuzzer not found; fuzz targets NOT run (./setup.sh installs clang-14 and libclang-rt-14-dev)" >&2
fi
exit $status
