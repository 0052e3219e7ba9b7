#!/usr/bin/env bash
# Reads crease's .vtp mesh, .vtp sharp edges and .stl back with VTK's readers
# (vtkXMLPolyDataReader, vtkSTLReader — what ParaView uses) and checks their
# counts against the .ply (tools/check_vtk.py). Needs the vtk Python wheel:
# `pip install vtk`. Exits 0 with a SKIP line when it is not installed.
# Usage: tools/check_vtk.sh [FILES...]   (see tools/check_vtk.py --help)
set -euo pipefail
files=()
for f in "$@"; do files+=("$(realpath "$f")"); done
cd "$(dirname "$0")/.."
if ! python3 -c 'import vtk' 2>/dev/null; then
  echo "SKIP tools/check_vtk.sh: the vtk Python package is not installed (pip install vtk)"
  exit 0
fi
cargo build --release -q
BIN=${CARGO_TARGET_DIR:-target}/release/crease
exec python3 tools/check_vtk.py --crease "$BIN" "${files[@]}"
