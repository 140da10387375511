#!/usr/bin/env bash
# The classical core on all 200 frames of 7-Scenes (intrinsics given, sparse only) in chunks of
# 40 with overlap 10, then in one pass, one after the other on this machine: the core stage's
# seconds, camera-centre RMSE after Sim(3) (eval) and frames registered of both, and peak RSS.
#   bench/seven_scenes_chunks.sh [WORK_DIR]   (default /tmp/dage-seven-scenes)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
data="$root/../shared/datasets/7scenes-seq"
work=${1:-/tmp/dage-seven-scenes}
[ -d "$data" ] || { echo "*** $data is missing: nothing to measure" >&2; exit 2; }
common=("$data" --glob '*.color.jpg' --intrinsics 585,585,320,240 --gt "$data" --sparse-only --mesh none --format colmap-bin)
rm -rf "$work" && mkdir -p "$work"
/usr/bin/time -f "%M" -o "$work/chunked.rss" "$root/build/dage" reconstruct "${common[@]}" -o "$work/chunked" --chunk 40 --overlap 10 >"$work/chunked.log" 2>&1
/usr/bin/time -f "%M" -o "$work/one_pass.rss" "$root/build/dage" reconstruct "${common[@]}" -o "$work/one_pass" >"$work/one_pass.log" 2>&1
for run in chunked one_pass; do
  python3 - "$work/$run" "$(cat "$work/$run.rss")" <<'PY'
import json, sys
ws, rss_kib = sys.argv[1], int(sys.argv[2])
core = json.load(open(ws + "/manifest.json"))["stages"]["core"]["seconds"]
poses = json.load(open(ws + "/eval/summary.json"))["poses"]
print(f"{ws.rsplit('/', 1)[1]:9s} core {core:6.1f} s  camera-centre RMSE {100 * poses['ate_rmse']:.2f} cm  registered {poses['registered']}/{poses['total']}  peak RSS {rss_kib / 1048576:.2f} GiB")
PY
done
