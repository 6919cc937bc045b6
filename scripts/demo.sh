#!/usr/bin/env bash
# The main job on a bundled protein surface: decompose, levels, filters and detail maps.
#   demo.sh MOLMRA_BINARY OUTPUT_DIR
set -euo pipefail
BIN="${1:-build/bin/molmra}"
OUT="${2:-demo-out}"
MESH="examples/1a0q_pymol_q0.obj.gz"   # PyMOL surface of PDB 1A0Q (see examples/README.md)
mkdir -p "$OUT"
echo "== input"
"$BIN" info "$MESH"
echo "== decompose"
"$BIN" decompose "$MESH" -o "$OUT/1a0q.mra"
"$BIN" info "$OUT/1a0q.mra" | tee "$OUT/levels.txt"
"$BIN" info --json "$OUT/1a0q.mra" >"$OUT/levels.json"
echo "== levels (thesis fig. 6.1)"
for k in 1 4 6 9; do "$BIN" reconstruct "$OUT/1a0q.mra" --level "$k" -o "$OUT/level_$k.ply"; done
"$BIN" reconstruct "$OUT/1a0q.mra" -o "$OUT/exact.ply"
echo "== low-pass (thesis fig. 6.3) and high-pass (fig. 6.4)"
for L in 1 2 5 10; do "$BIN" reconstruct "$OUT/1a0q.mra" --lowpass "$L" -o "$OUT/lowpass_$L.ply"; done
for L in 1 3 6 10; do "$BIN" reconstruct "$OUT/1a0q.mra" --highpass "$L" -o "$OUT/highpass_$L.ply"; done
"$BIN" reconstruct "$OUT/1a0q.mra" --denoise auto -o "$OUT/denoised.ply"
echo "== detail maps (thesis fig. 6.2)"
for k in 1 2 4 10; do "$BIN" details "$OUT/1a0q.mra" --level "$k" -o "$OUT/details_$k.ply"; done
echo "demo outputs in $OUT/"
