#!/usr/bin/env bash
# Regenerates the README figures docs/demo.png and docs/engine.png with
# `crease render` (headless: no GPU, no display). Run from anywhere:
#   bash tools/render_docs.sh
# Needs ../shared/data/engine_crop beside the repository for the engine.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The demo: the rotated stepped block, its mesh and SELECTIVEFINDSHARP edges.
cargo run --release --quiet -- demo --out "$tmp/demo" --quiet
cargo run --release --quiet -- render "$tmp/demo/block.ply" \
    --edges "$tmp/demo/block-edges.ply" --view 30,20 -o docs/demo.png

# The engine scan at ISO50 (--iso auto, as in the README's worked example).
engine=../shared/data/engine_crop/engine_crop_149x208x110_uint8.nhdr
cargo run --release --quiet -- extract "$engine" --iso auto -o "$tmp/engine.ply" \
    --edges "$tmp/engine-edges.ply" --quiet
cargo run --release --quiet -- render "$tmp/engine.ply" \
    --edges "$tmp/engine-edges.ply" --view 225,35.26 --size 960,720 -o docs/engine.png
ls -l docs/demo.png docs/engine.png
