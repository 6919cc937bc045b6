#!/usr/bin/env python3
"""Agreement of molmra's built-in potential (Coulomb, Debye-Hueckel) with APBS on real proteins.

For each structure: the SES (molmra surface, 1 A spacing), then `molmra properties
--electrostatics coulomb` and `--electrostatics apbs` on the same mesh (both evaluated
--potential-offset out, default 1.4 A; environment OFFSET=D changes it). Prints, per structure,
the Pearson correlation r of the two potentials over the surface vertices and their RMS
difference (kT/e), in these columns:

  bem       the built-in boundary element Poisson-Boltzmann solver (`--electrostatics bem`,
            PARSE charges with polar hydrogens placed for PDB/mmCIF input), against APBS; the
            last columns time the apbs and bem runs (seconds, whole `molmra properties`
            commands) and give their ratio (environment NO_BEM=name,... skips it);
  parse     built-in Coulomb potential with its default charges (PDB/mmCIF: PARSE partial charges,
            `--charges parse`; PQR: the file's charges), against APBS (pdb2pqr PARSE + APBS);
  formal    the same with `--charges formal` (formal charges of ionizable groups only);
  kept      `parse` over the vertices whose nearest atom (of pdb2pqr's PQR, hydrogens left
            out) is one the input file has: vertices next to side-chain atoms that pdb2pqr
            rebuilt (missing from the file, so from molmra's charges and surface) are left out,
            their count in brackets;
  pqr       both potentials on pdb2pqr's own PQR output, i.e. on exactly what APBS saw (the
            surface of its atoms, the built-in potential with its partial charges, hydrogens
            included): the model alone, with identical charges and atoms.

`kept` and `pqr` run pdb2pqr (--ff=PARSE --keep-chain) on the input, which needs PDB input
(pdb2pqr 3.5.2 does not read molmra's mmCIF test files; those columns are "-" then, and for PQR
input, which APBS uses as it is).

    benchmarks/electrostatics_agreement.py build/bin/molmra [OUTDIR] [STRUCTURE ...]
"""
import math
import os
import struct
import subprocess
import sys
import time


def read_ply(path, names):
    """Reads vertex properties of a binary little-endian or ASCII PLY (molmra's own output)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    fmt = header[1].split()[1]
    sizes = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I",
             "float": "f", "double": "d", "int8": "b", "uint8": "B", "int16": "h",
             "uint16": "H", "int32": "i", "uint32": "I", "float32": "f", "float64": "d"}
    nv, props, in_vertex = 0, [], False
    for line in header:
        w = line.split()
        if w[0] == "element":
            in_vertex = w[1] == "vertex"
            if in_vertex:
                nv = int(w[2])
        elif w[0] == "property" and in_vertex:
            props.append((w[-1], sizes[w[1]]))
    cols = [[p[0] for p in props].index(n) for n in names]
    if fmt == "ascii":
        lines = data[end:].decode().splitlines()
        rows = [lines[i].split() for i in range(nv)]
        return [[float(r[c]) for r in rows] for c in cols]
    rec = "<" + "".join(p[1] for p in props)
    size = struct.calcsize(rec)
    rows = [struct.unpack_from(rec, data, end + i * size) for i in range(nv)]
    return [[r[c] for r in rows] for c in cols]


def read_ply_property(path, name):
    return read_ply(path, [name])[0]


def pearson(a, b):
    n = len(a)
    ma, mb = sum(a) / n, sum(b) / n
    sab = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    saa = sum((x - ma) ** 2 for x in a)
    sbb = sum((y - mb) ** 2 for y in b)
    return sab / math.sqrt(saa * sbb)


def rms(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)) / len(a))


def pdb_atoms(path, with_charge=False):
    """Heavy atoms of the first model of a PDB or PQR file: (chain, resnum+icode, name, xyz)."""
    atoms = []
    opener = open
    if path.endswith(".gz"):
        import gzip
        opener = gzip.open
    with opener(path, "rt") as f:
        for line in f:
            if line.startswith("ENDMDL"):
                break
            if not line.startswith(("ATOM", "HETATM")):
                continue
            name = line[12:16].strip()
            if with_charge:  # pdb2pqr's PQR: whitespace-separated after the residue number
                w = line[30:].split()
                xyz = tuple(float(v) for v in w[:3])
            else:
                xyz = (float(line[30:38]), float(line[38:46]), float(line[46:54]))
            element = line[76:78].strip() if len(line) > 77 and not with_charge else ""
            if (element or name.lstrip("0123456789")[:1]) in ("H", "D"):
                continue
            atoms.append((line[21], line[22:27].strip(), name, xyz))
    return atoms


def nearest(points, atoms, cell=4.0):
    """Index of the nearest atom of each point (grid hash)."""
    grid = {}
    for i, a in enumerate(atoms):
        key = tuple(int(math.floor(c / cell)) for c in a[3])
        grid.setdefault(key, []).append(i)
    out = []
    for p in points:
        k = [int(math.floor(c / cell)) for c in p]
        best, bi, reach = float("inf"), -1, 1
        while bi < 0 or reach <= 2:
            for dx in range(-reach, reach + 1):
                for dy in range(-reach, reach + 1):
                    for dz in range(-reach, reach + 1):
                        for i in grid.get((k[0] + dx, k[1] + dy, k[2] + dz), ()):
                            a = atoms[i][3]
                            d = (a[0] - p[0]) ** 2 + (a[1] - p[1]) ** 2 + (a[2] - p[2]) ** 2
                            if d < best:
                                best, bi = d, i
            if bi >= 0:
                break
            reach += 1
        out.append(bi)
    return out


OFFSET = os.environ.get("OFFSET") and ["--potential-offset", os.environ["OFFSET"]] or []


def run(cmd):
    subprocess.run(cmd, check=True)


SECONDS = {}


def timed(key, cmd):
    t0 = time.monotonic()
    run(cmd)
    SECONDS[key] = time.monotonic() - t0


def potentials(binary, structure, base, extra_coulomb=(), bem=False):
    """SES of @p structure, the built-in and the APBS potential on it (PLY files); with
    @p bem also the boundary element potential. Times the apbs and bem runs (SECONDS)."""
    if not os.path.exists(base + "_ses.ply"):
        run([binary, "surface", structure, "-o", base + "_ses.ply", "--spacing", "1.0",
             "--quiet"])
    timed(base + " apbs", [binary, "properties", base + "_ses.ply", "--structure", structure,
                           "-o", base + "_apbs.ply", "--electrostatics", "apbs", "--quiet"]
          + OFFSET)
    out = {}
    for charges in (["parse"] + list(extra_coulomb)):
        path = base + "_coulomb_" + charges + ".ply"
        run([binary, "properties", base + "_ses.ply", "--structure", structure, "-o", path,
             "--electrostatics", "coulomb", "--charges", charges, "--quiet"] + OFFSET)
        out[charges] = read_ply_property(path, "potential_coulomb")
    if bem:
        path = base + "_bem.ply"
        timed(base + " bem", [binary, "properties", base + "_ses.ply", "--structure",
                              structure, "-o", path, "--electrostatics", "bem", "--quiet"]
              + OFFSET)
        out["bem"] = read_ply_property(path, "potential_bem")
    x, y, z, a = read_ply(base + "_apbs.ply", ["x", "y", "z", "potential_apbs"])
    return out, a, list(zip(x, y, z))


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else "build/bin/molmra"
    out = sys.argv[2] if len(sys.argv) > 2 else "bench-out/electrostatics"
    structures = sys.argv[3:] or [
        "tests/data/structures/1ubq.cif", "examples/1ubq.pdb", "examples/1a0q.pdb",
        "/usr/share/freesasa/test-data/1d3z.pdb",
        "/usr/share/pymol/data/demo/il2.pdb",
        "tests/data/structures/1ubq.pqr.gz", "tests/data/structures/1bbl.pqr"]
    no_bem = set(os.environ.get("NO_BEM", "").split(","))
    os.makedirs(out, exist_ok=True)
    print("| structure | vertices | r bem | RMS bem | r parse | RMS parse | r formal | RMS formal "
          "| r kept (vertices left out) | r pqr | RMS pqr | APBS range | s apbs | s bem | "
          "apbs / bem |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in structures:
        name = os.path.basename(s)
        base = os.path.join(out, name.replace(".", "_"))
        is_pqr = ".pqr" in name
        is_pdb = not is_pqr and (".pdb" in name or ".ent" in name)
        bem = name not in no_bem
        pots, a, pts = potentials(binary, s, base, () if is_pqr else ("formal",), bem)
        c = pots["parse"]
        row = [name, "%d" % len(a)]
        row += ["%.3f" % pearson(pots["bem"], a), "%.2f" % rms(pots["bem"], a)] if bem \
            else ["-", "-"]
        row += ["%.3f" % pearson(c, a), "%.2f" % rms(c, a)]
        if "formal" in pots:
            row += ["%.3f" % pearson(pots["formal"], a), "%.2f" % rms(pots["formal"], a)]
        else:
            row += ["-", "-"]
        if is_pdb:
            pqr = base + "_pdb2pqr.pqr"
            if not os.path.exists(pqr):
                run(["pdb2pqr", "--ff=PARSE", "--keep-chain", "--log-level", "ERROR", s, pqr])
            mine = {(ch, r, n) for ch, r, n, _ in pdb_atoms(s)}
            theirs = pdb_atoms(pqr, with_charge=True)
            chains = {k[0] for k in mine}  # pdb2pqr names a blank chain A
            added = [(ch if ch in chains else " ", r, n) not in mine for ch, r, n, _ in theirs]
            near = nearest(pts, theirs)
            keep = [i for i, k in enumerate(near) if not added[k]]
            row.append("%.3f (%d)" % (pearson([c[i] for i in keep], [a[i] for i in keep]),
                                      len(a) - len(keep)))
            p_pots, p_a, _ = potentials(binary, pqr, base + "_pqr")
            row += ["%.3f" % pearson(p_pots["parse"], p_a), "%.2f" % rms(p_pots["parse"], p_a)]
        else:
            row += ["-", "-", "-"]
        row.append("%.1f .. %.1f" % (min(a), max(a)))
        ta = SECONDS[base + " apbs"]
        tb = SECONDS.get(base + " bem")
        row += ["%.1f" % ta, "%.1f" % tb if tb else "-", "%.2f" % (ta / tb) if tb else "-"]
        print("| " + " | ".join(row) + " |", flush=True)

if __name__ == "__main__":
    main()
