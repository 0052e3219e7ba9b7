#!/usr/bin/env bash
# Checks that a crease binary writes the same bytes as a reference binary: the
# guard of every optimisation (issue 6: "output bytes identical").
#
# For each case both binaries run `crease extract ... -o mesh.ply --edges
# edges.ply --report report.json` in directories of the same name, so that paths
# inside the reports agree; the mesh and edge files must be byte-identical
# (`cmp`), and the reports equal except for the fields that measure the run
# (timings_s, peak_rss_bytes, peak_rss_by_stage_bytes). Cases:
#   * the 512^3 block (45x45 pose, spacing 1,1,1.5, noise 300, iso 15500),
#     threads 1 and 2 (BLOCK=FILE.nhdr reuses an existing one);
#   * a 256^3 box (`synth box --dims 256,256,256 --rotate 20,30,40`), threads 1 and 2;
#   * `crease demo` (every file it writes; the report with the same exceptions);
#   * ../shared/data/engine_crop at its iso50 (`crease info --json`), when present.
# Memory-plan fields of the report (memory.windows_bytes, memory.limit_bytes)
# are printed when they differ but do not fail the check: a change of the window
# plan changes them by design; everything else must be equal.
#
# Usage: tools/same_output.sh REFERENCE_BINARY [NEW_BINARY]
#   NEW_BINARY defaults to $CARGO_TARGET_DIR/release/crease (built first).
#   CACHE=DIR keeps the synthesized volumes between runs (default
#   ${TMPDIR:-/tmp}/crease-same-output); QUICK=1 skips the 512^3 block.
# Exit status 0 iff every case matched.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 1 ] || [ "$1" = --help ] || [ "$1" = -h ]; then
  sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'
  exit 0
fi
REF=$(realpath "$1")
if [ $# -ge 2 ]; then
  NEW=$(realpath "$2")
else
  cargo build --release -q
  NEW=$(realpath "${CARGO_TARGET_DIR:-target}/release/crease")
fi
CACHE=${CACHE:-${TMPDIR:-/tmp}/crease-same-output}
mkdir -p "$CACHE"
WORK=$(mktemp -d "${TMPDIR:-/tmp}/crease-same.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
FAIL=0

# Reports equal except for the measured fields; memory-plan changes are shown.
same_report() {
  python3 - "$1" "$2" <<'PY'
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:3])
MEASURED = {"timings_s", "peak_rss_bytes", "peak_rss_by_stage_bytes"}
PLAN = {("memory", "windows_bytes"), ("memory", "limit_bytes")}
bad = []
def walk(x, y, path):
    if isinstance(x, dict) and isinstance(y, dict):
        for k in sorted(set(x) | set(y)):
            p = path + (k,)
            if len(p) == 1 and k in MEASURED:
                continue
            if k not in x or k not in y:
                bad.append(f"{'.'.join(p)} only in one report")
            else:
                walk(x[k], y[k], p)
    elif x != y:
        msg = f"{'.'.join(path)}: {x!r} vs {y!r}"
        if path in PLAN:
            print(f"  note (memory plan): {msg}")
        else:
            bad.append(msg)
walk(a, b, ())
for m in bad:
    print(f"  report differs: {m}")
sys.exit(1 if bad else 0)
PY
}

# One extract case: name, input, iso, threads.
case_extract() {
  local name=$1 input=$2 iso=$3 t=$4 ok=1
  for who in ref new; do
    local bin=$REF
    [ $who = new ] && bin=$NEW
    mkdir -p "$WORK/$who/$name"
    (cd "$WORK/$who" && "$bin" extract "$input" --iso "$iso" --threads "$t" --quiet \
      -o "$name/mesh.ply" --edges "$name/edges.ply" --report "$name/report.json")
  done
  for f in mesh.ply edges.ply; do
    cmp -s "$WORK/ref/$name/$f" "$WORK/new/$name/$f" || { echo "  $f differs"; ok=0; }
  done
  same_report "$WORK/ref/$name/report.json" "$WORK/new/$name/report.json" || ok=0
  verdict "$name" $ok
}

case_demo() {
  local ok=1
  for who in ref new; do
    local bin=$REF
    [ $who = new ] && bin=$NEW
    mkdir -p "$WORK/$who"
    (cd "$WORK/$who" && "$bin" demo --out demo --quiet --threads 2 2>/dev/null)
  done
  for f in "$WORK"/ref/demo/*; do
    local b
    b=$(basename "$f")
    if [[ $b == *.json ]]; then
      same_report "$f" "$WORK/new/demo/$b" || ok=0
    else
      cmp -s "$f" "$WORK/new/demo/$b" || { echo "  demo/$b differs"; ok=0; }
    fi
  done
  verdict demo $ok
}

verdict() {
  if [ "$2" = 1 ]; then echo "same: $1"; else echo "DIFFERENT: $1"; FAIL=1; fi
}

if [ ! -f "$CACHE/box.nhdr" ]; then
  "$REF" synth box --dims 256,256,256 --rotate 20,30,40 -o "$CACHE/box.nhdr" 2>/dev/null
fi
for t in 1 2; do case_extract "box-t$t" "$CACHE/box.nhdr" 15500 $t; done
case_demo
ENGINE=$(realpath -q ../shared/data/engine_crop/engine_crop_149x208x110_uint8.nhdr || true)
if [ -n "$ENGINE" ] && [ -f "$ENGINE" ]; then
  iso=$("$REF" info "$ENGINE" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["iso50"])')
  for t in 1 2; do case_extract "engine-t$t" "$ENGINE" "$iso" $t; done
else
  echo "(no ../shared/data/engine_crop: engine case skipped)"
fi
if [ "${QUICK:-0}" != 1 ]; then
  BLOCK=${BLOCK:-$CACHE/block.nhdr}
  if [ ! -f "$BLOCK" ]; then
    "$REF" synth block --dims 512,512,512 --spacing 1,1,1.5 --rotate 45,45,0 --noise 300 \
      -o "$BLOCK" 2>/dev/null
  fi
  BLOCK=$(realpath "$BLOCK")
  for t in 1 2; do case_extract "block-t$t" "$BLOCK" 15500 $t; done
fi
if [ $FAIL = 0 ]; then echo "all outputs identical"; else echo "OUTPUTS DIFFER"; fi
exit $FAIL
