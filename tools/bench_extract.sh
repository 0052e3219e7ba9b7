#!/usr/bin/env bash
# Seconds and M voxels/s of `crease extract` (RELIABLEGRAD + MERGESHARP, default
# parameters) next to the paper's timings (Tables 2-3, Honda-flat: 30,030 K cubes,
# RELIABLEGRAD 13.27 s + MERGESHARP 45.17 s = 0.51 M voxels/s on one 3 GHz core).
# Volumes: synth box 256^3; synth block 512^3 in the 45x45 pose, spacing 1,1,1.5,
# noise; the engine scan when ../shared/data is there. Median of RUNS runs (default
# 3), 1 and 2 threads, input from a file in the page cache, mesh to a temp dir.
# Usage: tools/bench_extract.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-3}
cargo build --release -q
BIN=${CARGO_TARGET_DIR:-target}/release/crease
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT
$BIN synth box --dims 256,256,256 --rotate 20,30,40 -o "$DIR/box.nhdr" 2>/dev/null
$BIN synth block --dims 512,512,512 --spacing 1,1,1.5 --rotate 45,45,0 --noise 300 -o "$DIR/block.nhdr" 2>/dev/null
vols=("box.nhdr 256^3-box 15500" "block.nhdr 512^3-block-45x45 15500")
ENGINE=../shared/data/engine_crop/engine_crop_149x208x110_uint8.nhdr
[ -f "$ENGINE" ] && vols+=("$(realpath $ENGINE) engine auto")
echo "| volume | threads | wall s (median of $RUNS) | M voxels/s | active cubes | M active cubes/s | peak RSS MB | vs paper (0.51 M voxels/s) |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
for v in "${vols[@]}"; do
  set -- $v
  f=$1; name=$2; iso=$3
  [ "${f:0:1}" = / ] || f="$DIR/$f"
  for t in 1 2; do
    for r in $(seq "$RUNS"); do
      $BIN extract "$f" --iso "$iso" -o "$DIR/m.ply" --threads $t --quiet --report "$DIR/r$r.json"
    done
    python3 - "$DIR" "$RUNS" "$name" "$t" <<'PY'
import json, sys, statistics
d, runs, name, t = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
rs = [json.load(open(f"{d}/r{i}.json")) for i in range(1, runs + 1)]
wall = statistics.median(r["timings_s"]["total"] for r in rs)
dims = rs[0]["input"]["dims"]; vox = dims[0] * dims[1] * dims[2]
cubes = rs[0]["mesh"]["active_cubes"]
rss = max(r["peak_rss_bytes"] for r in rs) / 1e6
print(f"| {name} | {t} | {wall:.2f} | {vox/wall/1e6:.1f} | {cubes} | {cubes/wall/1e6:.2f} | {rss:.0f} | {vox/wall/1e6/0.51:.0f}x |")
PY
  done
done
