#!/usr/bin/env bash
# The main job on a bundled structure, in one command (molmra analyze): molecular surface,
# curvature, hydrophobicity and electrostatics, decomposition, the levels, filters and
# detail maps of thesis chapter 6, figures and a summary JSON.
#   demo.sh MOLMRA_BINARY OUTPUT_DIR
set -euo pipefail
BIN="${1:-build/bin/molmra}"
OUT="${2:-demo-out}"
PDB="examples/1a0q.pdb"                 # PDB entry 1A0Q, a Fab fragment (see examples/README.md)
PYMOL_MESH="examples/1a0q_pymol_q0.obj.gz" # PyMOL's surface of the same entry, for comparison
mkdir -p "$OUT"
echo "== molmra analyze $PDB -o $OUT/1a0q"
"$BIN" analyze "$PDB" -o "$OUT/1a0q"
"$BIN" info "$OUT/1a0q/hierarchy.mra" | tee "$OUT/levels.txt"
echo "== the PyMOL surface of the same structure, for comparison"
"$BIN" info "$PYMOL_MESH"
echo "== one filter by hand: per-level gains that enhance the mid levels, on geometry and potential"
"$BIN" reconstruct "$OUT/1a0q/hierarchy.mra" --gains 1,1,1,2,2,2 \
  --attributes position,potential_coulomb -o "$OUT/enhanced.ply"
"$BIN" render "$OUT/enhanced.ply" --color potential_coulomb -o "$OUT/enhanced_potential.png" \
  --title "mid levels x2 (geometry and potential)"
echo "== the interactive viewer: one HTML page with the whole hierarchy"
"$BIN" view "$OUT/1a0q/hierarchy.mra" -o "$OUT/1a0q_viewer.html" --title "1A0Q (Fab), SES"
echo
echo "demo outputs in $OUT/:"
echo "  $OUT/1a0q/summary.json           what was done, with every figure"
echo "  $OUT/1a0q/surface.ply            the SES with all vertex properties"
echo "  $OUT/1a0q/figure_levels.png      levels 1, 4, 6, 9 (thesis fig. 6.1)"
echo "  $OUT/1a0q/figure_details.png     detail maps (fig. 6.2)"
echo "  $OUT/1a0q/figure_lowpass.png     low-pass filters (fig. 6.3)"
echo "  $OUT/1a0q/figure_highpass.png    high-pass filters (fig. 6.4)"
echo "  $OUT/1a0q/surface_*.png          the surface coloured by each property"
echo "  $OUT/1a0q/plot_*.svg             vertices, detail energy and detail histogram per level"
echo "  $OUT/enhanced_potential.png      the enhanced surface"
echo "  $OUT/1a0q_viewer.html            open in a browser: levels, live per-level gains, properties"
