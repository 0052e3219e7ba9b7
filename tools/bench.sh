#!/usr/bin/env bash
# crease extract benchmarks, like for like with the peer (issue 15); not run in CI.
#
# For each volume, in one run: `crease extract` timed as a whole process (wall
# seconds, median of RUNS, default 5) with 1 and 2 threads, input from a file in
# the page cache, binary PLY to a temp dir, with M voxels/s, active cubes/s,
# peak RSS and the per-stage seconds of its --report; and, when the `vtk` and
# `numpy` wheels are installed (pip install vtk numpy), vtkFlyingEdges3D
# (tools/flying_edges.py) on the same file, same threads: first with the raw
# samples memory-mapped by numpy and wrapped without a copy (the fastest load a
# Python user has), then, labelled "reader", through vtkNrrdReader; both write
# their mesh as binary PLY, interpreter start-up left out. Ratio = crease wall /
# Flying Edges total.
# Volumes: synth box 256^3 (rotated 20,30,40); the same box with uniform noise
# +-433 (sigma 250) on every voxel, so every vertex gets a non-zero gradient as
# in real scans; synth block 512^3 in the 45x45 pose, spacing 1,1,1.5, noise
# +-300; the engine scan from ../shared/data/engine_crop when present.
#
# tools/bench.sh --memory adds the memory table instead: peak RSS per stage for a
# 1024^3 u16 volume from a file and from stdin, a 2048x2048x256 one from stdin,
# and (with --memory-8g) a 2048^3 u8 volume (8 G voxels) streamed from stdin.
#
# Usage: tools/bench.sh [--only NAME] [RUNS] | tools/bench.sh --memory [--memory-8g]
#   --only NAME  only the volumes whose name contains NAME (box, noisy, block, engine)
#   BIN=FILE     benchmark that binary instead of building this checkout's
#                (e.g. a reference build, to compare in the same session)
#   VOLDIR=DIR   keep the synthesized volumes there between runs (default: a
#                temp dir removed at the end)
# The individual wall times of each row go to stderr, to judge the noise.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = --help ] || [ "${1:-}" = -h ]; then
  sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'
  exit 0
fi
ONLY=
if [ "${1:-}" = --only ]; then
  ONLY=${2:?--only needs a volume name}
  shift 2
fi
if [ -z "${BIN:-}" ]; then
  cargo build --release -q
  BIN=$(realpath "${CARGO_TARGET_DIR:-target}/release/crease")
fi
DIR=$(mktemp -d "${TMPDIR:-/tmp}/crease-bench.XXXXXX")
trap 'rm -rf "$DIR"' EXIT

# One report line: name, threads, Flying Edges JSON lines (or -), wall-times
# file, runs' reports -> markdown rows (crease, then one per Flying Edges load).
row() {
  python3 - "$@" <<'PY'
import json, sys, statistics
name, t, fe_numpy, fe_reader, walls_file, *files = sys.argv[1:]
rs = [json.load(open(f)) for f in files]
walls = [float(w) for w in open(walls_file).read().split()]
med = lambda f: statistics.median(f(r) for r in rs)
wall = statistics.median(walls)
print(f"{name} threads {t}: crease wall s " + " ".join(f"{w:.2f}" for w in walls), file=sys.stderr)
dims = rs[0]["input"]["dims"]; vox = dims[0] * dims[1] * dims[2]
cubes = rs[0]["mesh"]["active_cubes"]
rss = max(r["peak_rss_bytes"] for r in rs) / 2**20
st = " / ".join(f'{med(lambda r: r["timings_s"][k]):.2f}' for k in
                ["read", "gradients", "positions", "select", "merge_write"])
print(f"| {name} | crease | {t} | {wall:.2f} | {vox / wall / 1e6:.1f} | {cubes} "
      f"| {cubes / wall / 1e6:.2f} | {rss:.0f} | {st} | |")
for label, fe in (("Flying Edges, numpy memmap", fe_numpy), ("Flying Edges, vtkNrrdReader", fe_reader)):
    if fe == "-":
        continue
    f = json.loads(fe)
    print(f"{name} threads {t}: {label} total s " + " ".join(f"{w:.2f}" for w in f["totals"]),
          file=sys.stderr)
    parts = f'load {f["load_s"]:.2f} / contour {f["contour_s"]:.2f} / write {f["write_s"]:.2f}'
    print(f"| {name} | {label} | {t} | {f['total_s']:.2f} | {vox / f['total_s'] / 1e6:.1f} | "
          f"| | | {parts} | {wall / f['total_s']:.1f}x |")
PY
}

speed() {
  local runs=$1 vd=${VOLDIR:-$DIR}
  mkdir -p "$vd"
  vd=$(realpath "$vd")
  [ -f "$vd/box.nhdr" ] ||
    "$BIN" synth box --dims 256,256,256 --rotate 20,30,40 -o "$vd/box.nhdr" 2>/dev/null
  [ -f "$vd/noisy.nhdr" ] ||
    "$BIN" synth box --dims 256,256,256 --rotate 20,30,40 --noise 433 -o "$vd/noisy.nhdr" 2>/dev/null
  [ -f "$vd/block.nhdr" ] ||
    "$BIN" synth block --dims 512,512,512 --spacing 1,1,1.5 --rotate 45,45,0 --noise 300 \
      -o "$vd/block.nhdr" 2>/dev/null
  local vols=("$vd/box.nhdr 256^3-box 15500" "$vd/noisy.nhdr 256^3-box-noisy 15500"
              "$vd/block.nhdr 512^3-block-45x45 15500")
  local engine=../shared/data/engine_crop/engine_crop_149x208x110_uint8.nhdr
  if [ -f "$engine" ]; then
    local iso
    iso=$("$BIN" info "$engine" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["iso50"])')
    vols+=("$(realpath "$engine") engine $iso")
  fi
  local have_vtk=0
  python3 -c 'import vtk, numpy' 2>/dev/null && have_vtk=1
  [ $have_vtk = 1 ] || echo "(vtk/numpy wheels not installed: no vtkFlyingEdges3D rows; pip install vtk numpy)" >&2
  echo "| volume | tool | threads | wall s (median of $runs) | M voxels/s | active cubes | M active cubes/s | peak RSS MiB | crease: read / gradients / positions / select / merge+write s | crease / Flying Edges |"
  echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
  for v in "${vols[@]}"; do
    set -- $v
    local f=$1 name=$2 iso=$3
    [[ $name == *"$ONLY"* ]] || continue
    cat "$f" "${f%.nhdr}.raw" > /dev/null 2>&1 || true   # into the page cache
    for t in 1 2; do
      local files=()
      : > "$DIR/walls"
      for r in $(seq "$runs"); do
        local t0 t1
        t0=$(date +%s.%N)
        "$BIN" extract "$f" --iso "$iso" -o "$DIR/m.ply" --threads $t --quiet --report "$DIR/r$r.json"
        t1=$(date +%s.%N)
        python3 -c "print($t1 - $t0)" >> "$DIR/walls"
        files+=("$DIR/r$r.json")
      done
      local fe_numpy="-" fe_reader="-"
      if [ $have_vtk = 1 ]; then
        fe_numpy=$(python3 tools/flying_edges.py "$f" "$iso" $t "$runs" --load numpy)
        fe_reader=$(python3 tools/flying_edges.py "$f" "$iso" $t "$runs" --load reader)
      fi
      row "$name" $t "$fe_numpy" "$fe_reader" "$DIR/walls" "${files[@]}"
    done
  done
}

# Peak RSS per stage: pass 1 / selection / final pass, MiB.
mem_row() {
  python3 - "$@" <<'PY'
import json, sys
name, f, secs = sys.argv[1:]
r = json.load(open(f))
s = r["peak_rss_by_stage_bytes"]
mib = lambda b: f"{b / 2**20:.0f}"
print(f'| {name} | {mib(s["pass1"])} | {mib(s["select"])} | {mib(s["merge_write"])} '
      f'| {mib(r["memory"]["windows_bytes"])} | {r["mesh"]["triangles"]} | {float(secs):.1f} |')
PY
}

timed() { local t0; t0=$(date +%s.%N); "$@"; python3 -c "import sys; print($(date +%s.%N) - $t0)"; }

memory() {
  echo "| volume | pass 1 peak MiB | after selection MiB | after final pass MiB | windows MiB (plan) | triangles | wall s |"
  echo "| --- | --- | --- | --- | --- | --- | --- |"
  "$BIN" synth box --dims 1024,1024,1024 --rotate 10,20,30 -o "$DIR/k.nhdr" 2>/dev/null
  s=$(timed "$BIN" extract "$DIR/k.nhdr" --iso 15500 -o "$DIR/m.ply" --quiet --report "$DIR/r.json" | tail -1)
  mem_row "1024^3 u16 box, file" "$DIR/r.json" "$s"
  rm -f "$DIR/k.raw"
  s=$(timed bash -c "'$BIN' synth box --dims 1024,1024,1024 --rotate 10,20,30 -o - 2>/dev/null |
      '$BIN' extract - --dims 1024,1024,1024 --dtype u16 --iso 15500 -o '$DIR/m.ply' --quiet --report '$DIR/r.json'" | tail -1)
  mem_row "1024^3 u16 box, stdin" "$DIR/r.json" "$s"
  s=$(timed bash -c "'$BIN' synth block --dims 2048,2048,256 --rotate 45,45,0 -o - 2>/dev/null |
      '$BIN' extract - --dims 2048,2048,256 --dtype u16 --iso 15500 -o '$DIR/m.ply' --quiet --report '$DIR/r.json'" | tail -1)
  mem_row "2048x2048x256 u16 block, stdin" "$DIR/r.json" "$s"
  if [ "${1:-}" = --memory-8g ]; then
    s=$(timed bash -c "'$BIN' synth box --dims 2048,2048,2048 --dtype u8 --rotate 10,20,30 -o - 2>/dev/null |
        '$BIN' extract - --dims 2048,2048,2048 --dtype u8 --iso 127.5 -o '$DIR/m.ply' --quiet --report '$DIR/r.json'" | tail -1)
    mem_row "2048^3 u8 box (8 G voxels), stdin" "$DIR/r.json" "$s"
  fi
}

if [ "${1:-}" = --memory ]; then
  memory "${2:-}"
else
  speed "${1:-5}"
fi
