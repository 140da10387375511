#!/usr/bin/env bash
# Builds and runs the whole test suite, tier by tier, printing each tier's time:
#   unit, integration, real-data   GoogleTest programs through ctest (labels of tests/CMakeLists.txt)
#   slurm                          the Slurm executor's tests on a one-node cluster that
#                                  tests/slurm/one_node_cluster.sh starts and stops (needs root and
#                                  slurm-wlm; without them the tests skip, saying so)
#   fuzz                           libFuzzer targets for ${DAGE_FUZZ_SECONDS:-30} s each
#                                  (AddressSanitizer + UndefinedBehaviorSanitizer, ./build-fuzz)
# DAGE_TEST_TIERS chooses tiers (default "unit integration real-data slurm fuzz"); the slow tier
# (DISABLED_ cases, tens of minutes) runs only when named there.
set -euo pipefail
cd "$(dirname "$0")"
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-1}"  # as build.sh (the fuzz build too)
./build.sh
tiers=${DAGE_TEST_TIERS:-unit integration real-data slurm fuzz}
status=0
summary=()
passed=0
failed=0
log=$(mktemp)
trap 'rm -f "$log"' EXIT
# Adds the counts of ctest's closing line ("N% tests passed, F tests failed out of T").
count() {
  local line f t
  line=$(grep -E 'tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -1 || true)
  [ -n "$line" ] || return 0
  f=$(sed -E 's/.* ([0-9]+) tests? failed out of ([0-9]+).*/\1/' <<<"$line")
  t=$(sed -E 's/.* ([0-9]+) tests? failed out of ([0-9]+).*/\2/' <<<"$line")
  passed=$((passed + t - f))
  failed=$((failed + f))
}
for tier in $tiers; do
  start=$(date +%s)
  result=passed
  if [ "$tier" = fuzz ]; then
    if command -v clang++ >/dev/null && echo 'extern "C" int LLVMFuzzerTestOneInput(const char*, unsigned long){return 0;}' |
         clang++ -x c++ -fsanitize=fuzzer,address,undefined -o /dev/null - 2>/dev/null; then
      gen=(); command -v ninja >/dev/null && gen=(-G Ninja)
      launcher=(); command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
      [ -f build-fuzz/CMakeCache.txt ] || CC=clang CXX=clang++ cmake -S . -B build-fuzz "${gen[@]}" "${launcher[@]}" -DDAGE_FUZZ=ON \
        -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDAGE_FUZZ_SECONDS="${DAGE_FUZZ_SECONDS:-30}"
      cmake --build build-fuzz -j "$(nproc)"
      ctest --test-dir build-fuzz --output-on-failure -j 2 2>&1 | tee "$log" || { status=1; result=FAILED; }
      count
    else
      echo "test.sh: clang with libFuzzer not found; fuzz tier NOT run (./setup.sh installs clang-14 and libclang-rt-14-dev)" >&2
      result="not run"
    fi
  elif [ "$tier" = slurm ]; then
    echo "== tier slurm"
    cluster=()
    if [ "$(id -u)" -eq 0 ] && PATH=$PATH:/usr/sbin command -v slurmctld >/dev/null; then
      cluster=(tests/slurm/one_node_cluster.sh run)
    else
      echo "test.sh: no one-node Slurm cluster (needs root and slurm-wlm, which ./setup.sh installs); the slurm tests will skip" >&2
    fi
    "${cluster[@]}" ctest --test-dir build --output-on-failure -L '^slurm$' 2>&1 | tee "$log" || { status=1; result=FAILED; }
    count
  else
    echo "== tier $tier"
    ctest --test-dir build --output-on-failure -j 2 -L "^${tier}\$" 2>&1 | tee "$log" || { status=1; result=FAILED; }
    count
  fi
  summary+=("tier $tier: $result in $(( $(date +%s) - start )) s")
done
printf '%s\n' "${summary[@]}"
echo "total: $passed passed, $failed failed"
exit $status
