#!/usr/bin/env bash
# Times the real `dage demo` (render, reconstruct with the classical core, evaluate) in a fresh
# workspace, prints the wall time and each stage's seconds, and fails when it took longer than
# the budget (default 60 s, the first-run promise of the README).
#   bench/demo.sh [budget_seconds] [dage binary]
set -euo pipefail
budget=${1:-60}
root=$(cd "$(dirname "$0")/.." && pwd)
dage=${2:-$root/build/dage}
ws=$(mktemp -d /tmp/dage-demo-bench.XXXXXX)
trap 'rm -rf "$ws"' EXIT
start=$(date +%s%N)
"$dage" demo -o "$ws/demo" > "$ws/out.txt"
end=$(date +%s%N)
cat "$ws/out.txt"
tenths=$(( (end - start) / 100000000 ))
echo "demo wall time: $((tenths / 10)).$((tenths % 10)) s (budget $budget s)"
if (( tenths > budget * 10 )); then
  echo "demo took longer than $budget s" >&2
  exit 1
fi
