#!/usr/bin/env bash
# Read throughput of every input path for a 1 GiB u16 volume (512x512x2048):
# memory-mapped file, stdin pipe, zstd data file, gzip data file. Decoding only
# (benches/read.rs), median of 3 runs each; the file is in the page cache.
# Usage: tools/bench_read.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
BIN=${CARGO_TARGET_DIR:-target}/release/crease
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT
DIMS=512,512,2048
for c in none zstd gzip; do
  extra=(); [ $c != none ] && extra=(--compress $c)
  $BIN synth box --dims $DIMS --rotate 10,20,30 --noise 200 "${extra[@]}" -o "$DIR/$c.nhdr" 2>/dev/null
done
echo "1 GiB u16 ($DIMS):"
cargo bench -q --bench read -- "$DIR/none.nhdr" "$DIR/zstd.nhdr" "$DIR/none.nhdr" "$DIR/gzip.nhdr"
echo "stdin pipe (cat | crease info -), median of 3:"
for _ in 1 2 3; do
  s=$(date +%s%N); cat "$DIR/none.raw" | $BIN info - --dims $DIMS --dtype u16 >/dev/null; e=$(date +%s%N)
  echo "$(( (e - s) / 1000000 ))"
done | sort -n | sed -n 2p | awk -v b=$((512*512*2048*2)) '{printf "  info from stdin: %.2f s, %.2f GB/s (includes the histogram)\n", $1/1000, b/($1/1000)/1e9}'
