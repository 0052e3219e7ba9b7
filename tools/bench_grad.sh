#!/usr/bin/env bash
# RELIABLEGRAD throughput of `crease gradients` (every vertex) on 256^3 and
# 512^3 u16 synth volumes: a block rotated 45,45,0 with uniform noise ±200
# (contrast 29000), so the background is noisy and every vertex has a nonzero
# gradient that AngleTest must judge (the counts are printed to stderr). 1 and
# 2 threads, median of 3 runs of the whole process (wall clock).
#
# The input is a memory-mapped .nhdr in the page cache (written once before
# timing, so synth time does not count); the output goes to `-o -`, raw float
# triples on stdout, redirected to /dev/null, so disk speed does not count
# (conversion and the write calls do).
#
# Reference: the paper's Table 2, Honda-flat, 30,030 K cubes in 13.27 s
# = 2.26 M voxels/s (3 GHz Intel, single thread).
# Usage: tools/bench_grad.sh [SIZES...]   (default: 256 512)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
BIN=${CARGO_TARGET_DIR:-target}/release/crease
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT
SIZES=("$@"); [ ${#SIZES[@]} -eq 0 ] && SIZES=(256 512)

echo "| volume | threads | median s | M voxels/s | vs paper (2.26 M/s) |"
echo "| --- | --- | --- | --- | --- |"
for n in "${SIZES[@]}"; do
  dims=$n,$n,$n
  vol="$DIR/block$n.nhdr"
  $BIN synth block --dims "$dims" --rotate 45,45,0 --noise 200 --seed 3 -o "$vol" 2>/dev/null
  voxels=$((n * n * n))
  # The counts once, to show that every vertex has a nonzero gradient.
  $BIN gradients "$vol" -o - --quiet --report "$DIR/r$n.json" >/dev/null
  field() { grep -o "\"$1\": [0-9]*" "$DIR/r$n.json" | grep -o '[0-9]*$'; }
  for t in 1 2; do
    for _ in 1 2 3; do
      s=$(date +%s%N)
      $BIN gradients "$vol" -o - --threads $t --quiet >/dev/null
      e=$(date +%s%N)
      echo $(( (e - s) / 1000000 ))
    done | sort -n | sed -n 2p | awk -v v=$voxels -v n=$n -v t=$t \
      '{s=$1/1000; printf "| %d³ u16 | %d | %.2f | %.1f | %.1f× |\n", n, t, s, v/s/1e6, v/s/2.26e6}'
  done
  echo "  ($n³: $voxels vertices: $(field zero_magnitude) zero, $(field failed_angle_test) failed AngleTest," \
    "$(field failed_scalar_test) failed ScalarTest, $(field reliable) reliable)" >&2
done
