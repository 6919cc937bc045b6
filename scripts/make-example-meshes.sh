#!/bin/sh
# Reproduces the bundled protein surface meshes in examples/ from the bundled PDB files.
#
#   scripts/make-example-meshes.sh [--install]
#
# Not part of the normal build. Needs PyMOL (Debian package `pymol`, 2.5.0+dfsg-1 in
# Debian 12); with --install it runs `apt-get install -y pymol` when PyMOL is missing.
# The PDB files themselves come from the Debian package `freesasa` (see examples/README.md):
#   examples/1ubq.pdb  <- /usr/share/freesasa/test-data/1ubq.pdb
#   examples/1a0q.pdb  <- /usr/share/freesasa/test-data/1a0q.pdb
#
# Output (gzip -9 -n, so the .gz files carry no name or time stamp):
#   examples/1ubq_pymol.obj.gz      1UBQ, surface_quality 0
#   examples/1ubq_pymol_q1.obj.gz   1UBQ, surface_quality 1
#   examples/1a0q_pymol_q0.obj.gz   1A0Q, surface_quality 0
set -eu

here=$(cd "$(dirname "$0")/.." && pwd)
ex="$here/examples"
# PyMOL is installed for the system interpreter; do not pick up a pyenv/virtualenv python3.
py=/usr/bin/python3

if ! "$py" -c 'import pymol' 2>/dev/null; then
  if [ "${1:-}" = "--install" ]; then
    apt-get install -y pymol
  else
    echo "PyMOL not found for $py; install the Debian package pymol or rerun with --install" >&2
    exit 1
  fi
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# name pdb quality output
cat > "$tmp/jobs.txt" <<JOBS
1ubq 0 1ubq_pymol.obj
1ubq 1 1ubq_pymol_q1.obj
1a0q 0 1a0q_pymol_q0.obj
JOBS

"$py" - "$ex" "$tmp" <<'PYEOF'
import sys
import pymol
pymol.finish_launching(["pymol", "-cq"])  # headless, quiet
from pymol import cmd

ex, tmp = sys.argv[1], sys.argv[2]
print("PyMOL", cmd.get_version()[0])
for line in open(tmp + "/jobs.txt"):
    pdb, quality, out = line.split()
    cmd.reinitialize()
    cmd.load("%s/%s.pdb" % (ex, pdb), "prot")
    cmd.remove("hydro")
    cmd.remove("solvent")
    cmd.set("surface_quality", int(quality))
    cmd.show_as("surface", "prot")
    cmd.save("%s/%s" % (tmp, out))
    nv = nf = 0
    with open("%s/%s" % (tmp, out)) as fh:
        for l in fh:
            if l.startswith("v "):
                nv += 1
            elif l.startswith("f "):
                nf += 1
    print("%s: %d atoms, surface_quality %s -> %d vertices (corners), %d triangles"
          % (out, cmd.count_atoms("prot"), quality, nv, nf))
PYEOF

while read -r pdb quality out; do
  gzip -9 -n -c "$tmp/$out" > "$ex/$out.gz"
  ls -l "$ex/$out.gz"
done < "$tmp/jobs.txt"
