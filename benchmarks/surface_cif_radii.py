#!/usr/bin/env python3
"""Writes the heavy atoms of model 1 of an mmCIF file as PDB ATOM lines with an element radius
(Bondi-like: C 1.70, N 1.55, O 1.52, S 1.80, P 1.80, other 1.80) in the occupancy column, for
benchmarks/surface_bench.sh on structures too large for PDB-based tools.
Usage: surface_cif_radii.py IN.cif OUT.pdb"""
import sys

RADII = {"C": 1.70, "N": 1.55, "O": 1.52, "S": 1.80, "P": 1.80, "SE": 1.90}


def main(src, dst):
    cols, n, inloop = [], 0, False
    with open(src) as f, open(dst, "w") as out:
        for line in f:
            if line.startswith("_atom_site."):
                cols.append(line.strip().split(".", 1)[1])
                inloop = True
                continue
            if inloop and (line.startswith("ATOM") or line.startswith("HETATM")):
                d = dict(zip(cols, line.split()))
                el = d.get("type_symbol", "C").upper()
                if el in ("H", "D") or d.get("label_comp_id") in ("HOH", "WAT"):
                    continue
                if d.get("pdbx_PDB_model_num", "1") != "1":
                    continue
                x, y, z = (float(d[k]) for k in ("Cartn_x", "Cartn_y", "Cartn_z"))
                out.write("ATOM  %5d  C   ALA A   1    %8.3f%8.3f%8.3f%6.2f%6.2f\n"
                          % (n % 100000, x, y, z, RADII.get(el, 1.80), 0.0))
                n += 1
            elif inloop and n and line.startswith("#"):
                break
    print(n, "atoms")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
