#!/usr/bin/env bash
# Sharp-feature quality on 13 synthetic volumes with known geometry (issue 5):
# for each, `crease extract --truth` (paper defaults plus any extra options given)
# and one line with the paper's degree error (SELECTIVEFINDSHARP, no 3-cycle cut),
# degrees 1 / 3 / >3, the true corners matched one-to-one within 0.5 voxel, the
# graph vertices of degree != 2 left unmatched, the share of the true sharp-edge
# length covered, the share of the graph's length that is spurious (> 0.5 voxel
# from every true edge), the largest surface distance (voxels), folded triangles,
# the non-manifold edges and, last, the degree error with 3-cycles cut (not the
# paper's figure); then the totals. Not run in CI (about 10 s).
#
# Usage: tools/quality.sh [EXTRACT_OPTION ...]   e.g. --no-corner-completion
#   BIN=FILE   use that crease binary (default: build this checkout's release)
#   DIR=DIR    keep the volumes there (default ${TMPDIR:-/tmp}/crease-quality)
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = --help ] || [ "${1:-}" = -h ]; then
  sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'
  exit 0
fi
if [ -z "${BIN:-}" ]; then
  cargo build --release --quiet
  BIN="${CARGO_TARGET_DIR:-target}/release/crease"
fi
DIR=${DIR:-${TMPDIR:-/tmp}/crease-quality}
mkdir -p "$DIR"
gen() {
  local name=$1; shift
  [ -f "$DIR/$name.nhdr" ] || "$BIN" synth "$@" -o "$DIR/$name.nhdr" --truth "$DIR/$name.json" 2>/dev/null
}
for s in 1 2 3 4; do
  gen "block-seed$s" block --dims 96,96,64 --spacing 1,1,1.5 --rotate 45,45,0 --noise 150 --seed $s
done
gen block-30-20-10 block --dims 80,80,80 --rotate 30,20,10 --noise 150
gen block-10-5-3 block --dims 90,90,90 --rotate 10,5,3 --noise 300 --blur 1.0
gen box-0 box --dims 48,48,48
gen box-30-20-10 box --dims 48,48,48 --rotate 30,20,10
gen box-45-45-0 box --dims 48,48,48 --rotate 45,45,0
gen box-aniso box --dims 64,64,48 --spacing 1,1,1.5 --rotate 10,50,25 --noise 300
gen octahedron octahedron --dims 64,64,64 --rotate 20,10,0 --noise 150
gen cylinder cylinder --dims 64,64,64 --rotate 20,30,0 --noise 150
gen flange flange --dims 96,96,64 --rotate 15,25,5 --noise 150
printf '%-16s %5s %4s %4s %4s %7s %5s %7s %6s %6s %4s %3s %4s\n' \
  volume error deg1 deg3 gt3 matched unm covered spur surfmx fold nm cut
total=0; total_cut=0; matched=0; corners=0
for f in "$DIR"/*.nhdr; do
  n=$(basename "$f" .nhdr)
  "$BIN" extract "$f" --iso 15500 -o "$DIR/$n.ply" --truth "$DIR/$n.json" \
    --report "$DIR/$n.report.json" --quiet "$@"
  line=$(python3 - "$DIR/$n.report.json" "$n" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); s = r["sharp_graph"]; t = s["truth"]; d = s["degree"]
c = s.get("cut_triangles", {}).get("degree_error")
m = f'{t["corners_matched"]}/{t["corners_matched"] + t["corners_missed"]}'
sp = t["spurious_edge_share"] or 0.0
print(f'{sys.argv[2]:16s} {s["degree_error"]:5d} {d["1"]:4d} {d["3"]:4d} {d["gt3"]:4d} '
      f'{m:>7s} {t["unmatched_graph_vertices"]:5d} {100 * t["edge_length_share"]:6.1f}% '
      f'{100 * sp:5.1f}% {t["surface"]["distance_max_voxels"]:6.2f} '
      f'{t["surface"]["folded_triangles"]:4d} {r["mesh"]["non_manifold_edges"]:3d} '
      f'{"-" if c is None else c:>4}')
PY
)
  echo "$line"
  set -- $line "$@"
  total=$((total + $2)); m=${6%/*}; k=${6#*/}
  matched=$((matched + m)); corners=$((corners + k))
  [ "${13}" = - ] || total_cut=$((total_cut + ${13}))
  shift 13
done
echo "total degree error (paper's graph): $total; corners matched: $matched of $corners;" \
  "with 3-cycles cut (not the paper's): $total_cut"
