#!/usr/bin/env bash
# The main job from a bundled structure: molecular surface, decomposition, levels, filters
# and detail maps.
#   demo.sh MOLMRA_BINARY OUTPUT_DIR
set -euo pipefail
BIN="${1:-build/bin/molmra}"
OUT="${2:-demo-out}"
PDB="examples/1a0q.pdb"                 # PDB entry 1A0Q, a Fab fragment (see examples/README.md)
PYMOL_MESH="examples/1a0q_pymol_q0.obj.gz" # PyMOL's surface of the same entry, for comparison
mkdir -p "$OUT"
echo "== surface (solvent-excluded, probe 1.4 A, ProtOr radii, FreeSASA's atom selection)"
"$BIN" surface "$PDB" -o "$OUT/1a0q_ses.ply" | tee "$OUT/surface.txt"
"$BIN" info "$OUT/1a0q_ses.ply"
echo "== the PyMOL surface of the same structure, for comparison"
"$BIN" info "$PYMOL_MESH"
echo "== decompose"
"$BIN" decompose "$OUT/1a0q_ses.ply" -o "$OUT/1a0q.mra"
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
